#pragma once
// A body profile learned online from the fused frames, for a server started without one: a running
// robust estimate per bone (the median of its recent lengths), frozen once every bone it sees is
// steady.
#include <deque>
#include <vector>

#include "mvmocap/profile.hpp"
#include "mvmocap/skeleton.hpp"

namespace mvmocap::detail {

class ProfileLearner {
 public:
  /// window: lengths kept per bone; a bone is steady when it has a full window and the medians of
  /// its older and newer halves differ by less than steady_m or than twice the standard error of
  /// that difference (from the bone's own spread); the profile is ready once that holds for every
  /// bone with a full window and those are at least 90 % of the model's bones.
  explicit ProfileLearner(const SkeletonModel& model, int window = 90, double steady_m = 0.003);
  /// One fused body: N x 3 positions, N states; bones whose two joints are Tracked count.
  void add(const double* positions, const std::uint8_t* states);
  int steady_bones() const;
  bool ready() const;
  /// The medians of the windows (bones without a full window: unknown).
  BodyProfile profile() const;
  std::uint64_t frames() const { return frames_; }

 private:
  bool steady(int joint) const;
  SkeletonModel model_;
  std::size_t window_;
  double steady_m_;
  std::vector<std::deque<double>> lengths_;  // per joint: the bone from its parent
  std::uint64_t frames_ = 0;
};

}  // namespace mvmocap::detail
