#pragma once
// Private: one code path for one skeleton (V = double) and for several at once (V = Pack, a
// GCC/Clang vector of doubles, one skeleton per lane), so that a batch is vectorised across its
// skeletons and still computes exactly what the one-skeleton path does. The code written over V
// uses only +, -, *, / and comparisons, and combines masks with & and | (a vector mask is all ones
// or all zeros per lane, so these are exact and cheap; && and ! would compare each lane with zero
// first, which SSE2 cannot do for 64-bit lanes in one instruction); the rest is here.
#include <cmath>

// Pack never crosses a library boundary; GCC's note that its ABI would differ under AVX is moot.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace mvmocap::detail {
namespace {  // internal linkage: see confidence_kernels.hpp

#if defined(__AVX__)
constexpr int kLanes = 4;
#else
constexpr int kLanes = 2;
#endif
typedef double Pack __attribute__((vector_size(kLanes * sizeof(double))));

template <class V>
struct Lanes;

template <>
struct Lanes<double> {
  static constexpr int count = 1;
  using Mask = bool;
  static double splat(double x) { return x; }
  static double sqrt(double x) { return std::sqrt(x); }
  static double exp(double x) { return std::exp(x); }
  static bool any(bool m) { return m; }
  static bool and_not(bool a, bool b) { return a && !b; }
  static double select(bool m, double a, double b) { return m ? a : b; }
  static bool get(bool m, int) { return m; }
  static double get(double v, int) { return v; }
  static void set(double& v, int, double x) { v = x; }
};

template <>
struct Lanes<Pack> {
  static constexpr int count = kLanes;
  using Mask = decltype(Pack{} < Pack{});
  static Pack splat(double x) { return Pack{} + x; }
  static Pack sqrt(Pack v) {
#if defined(__AVX__)
    return __builtin_ia32_sqrtpd256(v);
#elif defined(__SSE2__)
    return __builtin_ia32_sqrtpd(v);
#else
    for (int i = 0; i < kLanes; ++i) v[i] = std::sqrt(v[i]);
    return v;
#endif
  }
  static Pack exp(Pack v) {
    for (int i = 0; i < kLanes; ++i) v[i] = std::exp(v[i]);
    return v;
  }
  static bool any(Mask m) {
#if defined(__AVX__)
    return __builtin_ia32_movmskpd256(reinterpret_cast<Pack>(m)) != 0;
#elif defined(__SSE2__)
    return __builtin_ia32_movmskpd(reinterpret_cast<Pack>(m)) != 0;
#else
    bool r = false;
    for (int i = 0; i < kLanes; ++i) r |= m[i] != 0;
    return r;
#endif
  }
  static Mask and_not(Mask a, Mask b) { return a & ~b; }
  static Pack select(Mask m, Pack a, Pack b) {
    return reinterpret_cast<Pack>((reinterpret_cast<Mask>(a) & m) | (reinterpret_cast<Mask>(b) & ~m));
  }
  static bool get(Mask m, int i) { return m[i] != 0; }
  static double get(Pack v, int i) { return v[i]; }
  static void set(Pack& v, int i, double x) { v[i] = x; }
};

template <class V>
using MaskOf = typename Lanes<V>::Mask;

template <class V>
inline V splat(double x) {
  return Lanes<V>::splat(x);
}

template <class V>
inline V select(MaskOf<V> m, V a, V b) {
  return Lanes<V>::select(m, a, b);
}

template <class V>
inline V dot3(const V* u, const V* v) {
  return u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
}

}  // namespace
}  // namespace mvmocap::detail
