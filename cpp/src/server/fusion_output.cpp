#include "server/fusion_output.hpp"

#include <algorithm>

namespace mvmocap::detail {

std::unique_ptr<Fuser> make_person_fuser(const ServerOptions& options, const SkeletonModel& model,
                                         const std::vector<int>& known) {
  FuserOptions f = options.fuser;
  f.sensor_positions.clear();
  for (int id : known) {
    const Transform* pose = options.rig ? options.rig->pose(id) : nullptr;
    f.sensor_positions.push_back(pose ? pose->translation() : Eigen::Vector3d::Zero());
  }
  return std::make_unique<Fuser>(model, options.profile, options.method, f);
}

void FusedFrameBuilder::start(Frame& out, std::uint32_t sequence, std::int64_t timestamp_us) const {
  out = Frame();
  out.sensor_id = protocol::kFusedSensorId;
  out.sequence = sequence;
  out.timestamp_us = timestamp_us;
  out.joints = n_;
}

bool FusedFrameBuilder::add(Track& track, const std::vector<int>& members, const std::vector<Body>& bodies, int k,
                            Frame& out) {
  const std::size_t kn = static_cast<std::size_t>(k) * n_;
  positions_.assign(kn * 3, 0.0);
  states_.assign(kn, 0);
  confidence_.assign(kn, 1.0);
  fused_p_.resize(static_cast<std::size_t>(n_) * 3);
  fused_s_.resize(n_);
  fused_c_.resize(n_);
  bool any_confidence = false;
  track.members.clear();
  for (int i : members) {
    const Body& b = bodies[i];
    std::copy(b.positions, b.positions + 3 * n_, positions_.begin() + static_cast<std::size_t>(b.sensor) * n_ * 3);
    std::copy(b.states, b.states + n_, states_.begin() + static_cast<std::size_t>(b.sensor) * n_);
    if (b.confidence) {
      any_confidence = true;
      std::copy(b.confidence, b.confidence + n_, confidence_.begin() + static_cast<std::size_t>(b.sensor) * n_);
    }
    track.members.emplace_back(b.sensor_id, b.body_id);
  }
  for (std::size_t i = 0; i < states_.size(); ++i)
    if (!states_[i]) positions_[3 * i] = positions_[3 * i + 1] = positions_[3 * i + 2] = 0.0;
  track.fuser->fuse({positions_.data(), states_.data(), any_confidence ? confidence_.data() : nullptr, k},
                    {fused_p_.data(), fused_s_.data(), nullptr, fused_c_.data()});
  out.body_ids.push_back(track.id);
  out.positions.insert(out.positions.end(), fused_p_.begin(), fused_p_.end());
  out.states.insert(out.states.end(), fused_s_.begin(), fused_s_.end());
  out.confidence.insert(out.confidence.end(), fused_c_.begin(), fused_c_.end());
  // The fused datagram is full at 16 bodies (of 25 joints: 16 fit).
  return out.bodies() < protocol::kMaxBodies &&
         protocol::datagram_size(out.bodies() + 1, n_, true) <= protocol::kMaxDatagram;
}

}  // namespace mvmocap::detail
