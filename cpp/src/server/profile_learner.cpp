#include "server/profile_learner.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mvmocap::detail {
namespace {

double median_of(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

ProfileLearner::ProfileLearner(const SkeletonModel& model, int window, double steady_m)
    : model_(model), window_(static_cast<std::size_t>(std::max(window, 2))), steady_m_(steady_m),
      lengths_(model.num_joints()) {}

void ProfileLearner::add(const double* p, const std::uint8_t* s) {
  const auto tracked = static_cast<std::uint8_t>(TrackingState::Tracked);
  for (const auto& [parent, child] : model_.bones()) {
    if (s[parent] != tracked || s[child] != tracked) continue;
    const double l = std::hypot(p[3 * child] - p[3 * parent], p[3 * child + 1] - p[3 * parent + 1],
                                p[3 * child + 2] - p[3 * parent + 2]);
    if (!(std::isfinite(l) && l > 0.0)) continue;
    auto& w = lengths_[child];
    w.push_back(l);
    if (w.size() > window_) w.pop_front();
  }
  ++frames_;
}

bool ProfileLearner::steady(int joint) const {
  // The medians of the window's older and newer halves agree: within steady_m, or within what the
  // bone's own noise lets two medians of that many lengths differ by (2 standard errors).
  const auto& w = lengths_[joint];
  if (w.size() < window_) return false;
  const auto half = static_cast<std::ptrdiff_t>(w.size() / 2);
  const std::vector<double> all(w.begin(), w.end());
  const double med = median_of(all);
  std::vector<double> dev(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) dev[i] = std::abs(all[i] - med);
  const double sigma = 1.4826 * median_of(dev);
  const double se_difference = 1.2533 * sigma / std::sqrt(static_cast<double>(half)) * std::sqrt(2.0);
  const double diff = std::abs(median_of({w.begin(), w.begin() + half}) - median_of({w.begin() + half, w.end()}));
  return diff < std::max(steady_m_, 2.0 * se_difference);
}

int ProfileLearner::steady_bones() const {
  int n = 0;
  for (const auto& [parent, child] : model_.bones()) n += steady(child) ? 1 : 0;
  return n;
}

bool ProfileLearner::ready() const {
  int full = 0;
  for (const auto& [parent, child] : model_.bones()) {
    if (lengths_[child].size() < window_) continue;
    if (!steady(child)) return false;
    ++full;
  }
  return full > 0 && 10 * full >= 9 * static_cast<int>(model_.bones().size());
}

BodyProfile ProfileLearner::profile() const {
  std::vector<double> lengths(model_.num_joints(), std::numeric_limits<double>::quiet_NaN());
  for (const auto& [parent, child] : model_.bones())
    if (lengths_[child].size() >= window_) lengths[child] = median_of({lengths_[child].begin(), lengths_[child].end()});
  return BodyProfile(model_, lengths);
}

}  // namespace mvmocap::detail
