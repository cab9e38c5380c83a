#pragma once
// Fusion and output: each person is fused with its track's own fuser over the known sensors, and
// the people of a group become one fused frame (as many as one datagram holds), encoded.
#include <cstdint>
#include <memory>
#include <vector>

#include "mvmocap/fusion.hpp"
#include "mvmocap/protocol.hpp"
#include "mvmocap/server_options.hpp"
#include "server/association.hpp"

namespace mvmocap::detail {

/// A person's fuser over the `known` sensors (their positions from the rig, for best_view).
std::unique_ptr<Fuser> make_person_fuser(const ServerOptions& options, const SkeletonModel& model,
                                         const std::vector<int>& known);

class FusedFrameBuilder {
 public:
  explicit FusedFrameBuilder(int joints) : n_(joints) {}
  /// Begins a fused frame.
  void start(Frame& out, std::uint32_t sequence, std::int64_t timestamp_us) const;
  /// Fuses one person (bodies[members], one per sensor, `sensors` known) with its track's fuser,
  /// notes the bodies in the track and appends the result to `out`. False when `out` has no room
  /// for another person.
  bool add(Track& track, const std::vector<int>& members, const std::vector<Body>& bodies, int sensors, Frame& out);

 private:
  int n_;
  std::vector<double> positions_, confidence_, fused_p_, fused_c_;
  std::vector<std::uint8_t> states_, fused_s_;
};

}  // namespace mvmocap::detail
