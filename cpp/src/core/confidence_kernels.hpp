#pragma once
// Private: the confidence terms' hot loops, written once over V (lanes.hpp): double for one
// skeleton, Pack for several at once. Everything here has internal linkage, so that a
// translation unit compiled for another instruction set (confidence_avx2.cpp) gets its own copy
// and never lends it to the rest of the library.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "body_frame.hpp"
#include "confidence_plan.hpp"
#include "mvmocap/confidence.hpp"

namespace mvmocap::detail {

/// The bone-length (x range-of-motion when `rom`) terms of `count` skeletons, 4 at a time with
/// AVX2 (confidence_avx2.cpp; call only where the CPU has it). Layout as ConfidenceModel's.
void batch_terms_avx2(const ConfidencePlan& plan, bool rom, int count, std::size_t stride, const double* positions,
                      const std::uint8_t* states, double* out);

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;
constexpr double kTwoPi = 2.0 * kPi;
constexpr int kMaxFrames = 16;
constexpr int kMaxJoints = 256;  // SkeletonModel's limit

// Fraction of a segment that must lie in an angle's measuring plane (or of a bend that must be
// about the measuring axis) for the angle to be defined; below it the angle is left undefined.
constexpr double kMinInPlane = 0.5;

template <Kernel K, class V>
inline V kernel_t(V x) {
  if constexpr (K == Kernel::Inverse) return 1.0 / (1.0 + x);
  else if constexpr (K == Kernel::Cauchy) return 1.0 / (1.0 + x * x);
  else return Lanes<V>::exp(-x * x);
}

template <class V>
void make_frames(const std::vector<BodyFrameDef>& defs, const V* p, const MaskOf<V>* tracked, BodyFrameOf<V>* frames) {
  for (std::size_t i = 0; i < defs.size() && i < kMaxFrames; ++i) {
    const BodyFrameDef& d = defs[i];
    frames[i] = make_body_frame<V>(d, p, tracked[d.up_from] & tracked[d.up_to] & tracked[d.right_from] & tracked[d.right_to]);
  }
}

// Where each joint is not NotTracked (one skeleton).
inline void tracked_mask(int n, const std::uint8_t* states, bool* tracked) {
  for (int j = 0; j < n; ++j) tracked[j] = states[j] != 0;
}

// Calls emit(angle, defined, x, y) for every planned angle: the angle is atan2(y, x) of the two
// cheap components where `defined`. Undefined: a joint NotTracked, its frame invalid, degenerate
// segments, or a segment (a bend) mostly out of the measuring plane (not about the measuring axis).
// p: joint n's coordinate c at p[3n + c]; tracked: joint n not NotTracked.
template <class V, class Emit>
inline void for_each_angle(const ConfidencePlan& plan, const V* p, const MaskOf<V>* tracked,
                           const BodyFrameOf<V>* frames, Emit&& emit) {
  using M = MaskOf<V>;
  for (const ConfidencePlan::AngleGroup& g : plan.groups) {
    M ok = tracked[g.a] & tracked[g.b];
    const V* pa = p + 3 * g.a;
    const V* pb = p + 3 * g.b;
    if (g.kind == static_cast<int>(AngleKind::Elevation) || g.kind == static_cast<int>(AngleKind::Inclination)) {
      const BodyFrameOf<V>& f = frames[g.frame];
      ok = ok & f.valid;
      if (!Lanes<V>::any(ok)) continue;
      const V d[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
      const V dd = dot3(d, d);
      ok = ok & (dd > 0.0);
      if (g.kind == static_cast<int>(AngleKind::Inclination)) {  // defined for any segment: x >= 0 is the rest of it
        for (int i = g.first; i < g.last; ++i) {
          const ConfidencePlan::Angle& a = plan.angles[i];
          const V y = a.sign * dot3(d, f.axis[a.axis]);
          const V rest = dd - y * y;
          emit(a, ok, Lanes<V>::sqrt(select<V>(rest > 0.0, rest, splat<V>(0.0))), y);
        }
        continue;
      }
      const V x = -dot3(d, f.axis[0]);
      const V in_plane = kMinInPlane * kMinInPlane * dd - x * x;  // y^2 must reach it
      for (int i = g.first; i < g.last; ++i) {
        const ConfidencePlan::Angle& a = plan.angles[i];
        const V y = a.sign * dot3(d, f.axis[a.axis]);
        emit(a, ok & (y * y >= in_plane), x, y);
      }
      continue;
    }
    ok = ok & tracked[g.c];
    const BodyFrameOf<V>* f = nullptr;
    if (g.kind == static_cast<int>(AngleKind::SignedHinge)) {
      f = &frames[g.frame];
      ok = ok & f->valid;
    }
    if (!Lanes<V>::any(ok)) continue;
    const V* pc = p + 3 * g.c;
    const V u[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
    const V v[3] = {pc[0] - pb[0], pc[1] - pb[1], pc[2] - pb[2]};
    const V uu_vv = dot3(u, u) * dot3(v, v);
    ok = ok & (uu_vv > 0.0);
    const V cr[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const V sin_part = Lanes<V>::sqrt(dot3(cr, cr));
    const V x = dot3(u, v);
    if (f == nullptr) {  // a plain hinge
      for (int i = g.first; i < g.last; ++i) emit(plan.angles[i], ok, x, sin_part);
      continue;
    }
    const M straight = sin_part * sin_part <= 1e-24 * uu_vv;  // (or folded): the sign does not matter
    for (int i = g.first; i < g.last; ++i) {
      const ConfidencePlan::Angle& a = plan.angles[i];
      const V along = dot3(cr, f->axis[a.axis]);  // sin_part x cos(bend axis, frame axis)
      const M negative = along < 0.0;
      const V abs_along = select<V>(negative, -along, along);
      const V y = select<V>(straight, sin_part, select<V>(negative, -a.sign * sin_part, a.sign * sin_part));
      emit(a, ok & (straight | (abs_along >= kMinInPlane * sin_part)), x, y);  // else bent mostly about another axis
    }
  }
}

// Eq. 4 down the chain: each joint's term = its own bone's term x its own terms so far (the
// range of motion's, when given) x its parent's term.
template <Kernel K, bool Bones, class V>
void chain(const ConfidencePlan& plan, const V* __restrict p, const MaskOf<V>* __restrict tracked, V* __restrict out) {
  const double inv_scale = 1.0 / plan.options.bone_scale;
  for (const ConfidencePlan::Link& link : plan.links) {
    const int j = link.joint, parent = link.parent;
    if (Bones && link.expected > 0.0) {
      const V dx = p[3 * j] - p[3 * parent], dy = p[3 * j + 1] - p[3 * parent + 1], dz = p[3 * j + 2] - p[3 * parent + 2];
      V error = link.expected - Lanes<V>::sqrt(dx * dx + dy * dy + dz * dz);
      error = select<V>(error < 0.0, -error, error);
      const V own = select<V>(tracked[j] & tracked[parent], kernel_t<K>(error * inv_scale), splat<V>(1.0));
      out[j] = own * out[j] * out[parent];
    } else {
      out[j] = out[j] * out[parent];
    }
  }
}

// Outside an angle's range: the kernel of the distance to the nearer bound, the shorter way round.
inline double past_bound(const ConfidencePlan& plan, const ConfidencePlan::Angle& a, double x, double y) {
  double wrapped = std::atan2(y, x);
  while (wrapped < a.lo) wrapped += kTwoPi;
  while (wrapped >= a.lo + kTwoPi) wrapped -= kTwoPi;
  const double above = wrapped - a.hi, below = a.lo + kTwoPi - wrapped;
  if (above <= 0.0) return 1.0;  // on the boundary to rounding
  const ConfidenceOptions& o = plan.options;
  return above <= below ? kernel_value(o.rom_kernel, above * kDeg, o.rom_scale_above_deg)
                        : kernel_value(o.rom_kernel, below * kDeg, o.rom_scale_below_deg);
}

template <class V>
void multiply_rom_terms(const ConfidencePlan& plan, const V* __restrict p, const MaskOf<V>* __restrict tracked,
                        V* __restrict out) {
  using M = MaskOf<V>;
  if (plan.groups.empty()) return;
  BodyFrameOf<V> frames[kMaxFrames];
  make_frames(plan.frames, p, tracked, frames);
  for_each_angle(plan, p, tracked, frames, [&](const ConfidencePlan::Angle& a, M defined, V x, V y) {
    // Inside test without trigonometry: the direction (x, y) against the bounds' directions.
    const V after_lo = a.lo_x * y - a.lo_y * x, before_hi = x * a.hi_y - y * a.hi_x;
    const M inside = a.short_arc ? ((after_lo >= 0.0) & (before_hi >= 0.0)) : ((after_lo >= 0.0) | (before_hi >= 0.0));
    const M outside = Lanes<V>::and_not(defined, inside);
    if (!Lanes<V>::any(outside)) return;
    V factor = splat<V>(1.0);
    for (int i = 0; i < Lanes<V>::count; ++i)
      if (Lanes<V>::get(outside, i)) Lanes<V>::set(factor, i, past_bound(plan, a, Lanes<V>::get(x, i), Lanes<V>::get(y, i)));
    out[a.joint] *= factor;
  });
}

// The bone-length term, the range-of-motion term or their product (both propagate
// multiplicatively down the same chain, so their product propagates as one).
template <class V>
void terms(const ConfidencePlan& plan, bool bones, bool rom, const V* p, const MaskOf<V>* tracked, V* out) {
  for (int j = 0; j < plan.num_joints; ++j) out[j] = splat<V>(1.0);
  if (rom) multiply_rom_terms(plan, p, tracked, out);
  if (!bones) return chain<Kernel::Inverse, false>(plan, p, tracked, out);
  switch (plan.options.bone_kernel) {
    case Kernel::Inverse: return chain<Kernel::Inverse, true>(plan, p, tracked, out);
    case Kernel::Cauchy: return chain<Kernel::Cauchy, true>(plan, p, tracked, out);
    case Kernel::Gaussian: return chain<Kernel::Gaussian, true>(plan, p, tracked, out);
  }
}

inline void one_skeleton_terms(const ConfidencePlan& plan, bool bones, bool rom, const double* p,
                               const std::uint8_t* s, double* out) {
  bool tracked[kMaxJoints];
  tracked_mask(plan.num_joints, s, tracked);
  terms(plan, bones, rom, p, tracked, out);
}

// Bone-length (x range-of-motion) terms of `count` skeletons (see ConfidenceModel::physical_terms),
// Lanes<P>::count at a time, transposed so that lane i holds one skeleton; the rest one by one.
template <class P>
void batch_terms_over(const ConfidencePlan& plan, bool rom, int count, std::size_t stride, const double* p,
                      const std::uint8_t* s, double* out) {
  constexpr int lanes = Lanes<P>::count;
  const int n = plan.num_joints;
  int first = 0;
  if (count >= lanes) {
    P xyz[3 * kMaxJoints], terms_out[kMaxJoints];
    MaskOf<P> tracked[kMaxJoints];
    for (; first + lanes <= count; first += lanes) {
      const double* pi[lanes];
      const std::uint8_t* si[lanes];
      for (int i = 0; i < lanes; ++i) {
        pi[i] = p + 3 * stride * (first + i);
        si[i] = s + stride * (first + i);
      }
      for (int c = 0; c < 3 * n; ++c)
        for (int i = 0; i < lanes; ++i) xyz[c][i] = pi[i][c];
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < lanes; ++i) tracked[j][i] = -static_cast<long>(si[i][j] != 0);
      terms(plan, true, rom, xyz, tracked, terms_out);
      for (int i = 0; i < lanes; ++i) {
        double* oi = out + stride * (first + i);
        for (int j = 0; j < n; ++j) oi[j] = terms_out[j][i];
      }
    }
  }
  for (; first < count; ++first)
    one_skeleton_terms(plan, true, rom, p + 3 * stride * first, s + stride * first, out + stride * first);
}

}  // namespace
}  // namespace mvmocap::detail
