#include "server/association.hpp"

#include <algorithm>
#include <tuple>

namespace mvmocap::detail {
namespace {

// Centre of a body for association: mean of its Tracked joints (else of the Inferred ones).
bool body_centre(const double* p, const std::uint8_t* s, int n, Eigen::Vector3d& c) {
  for (int want = 2; want >= 1; --want) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (int j = 0; j < n; ++j)
      if (s[j] == want) {
        sum += Eigen::Vector3d(p[3 * j], p[3 * j + 1], p[3 * j + 2]);
        ++count;
      }
    if (count > 0) {
      c = sum / count;
      return true;
    }
  }
  return false;
}

}  // namespace

std::vector<Body> world_bodies(Slot& slot, const std::optional<Rig>& rig, const std::vector<int>& known, int n) {
  std::vector<Body> bodies;
  for (auto& [id, f] : slot.frames) {
    const Transform* pose = rig ? rig->pose(id) : nullptr;
    const int index = static_cast<int>(std::lower_bound(known.begin(), known.end(), id) - known.begin());
    for (int b = 0; b < f.bodies(); ++b) {
      double* p = f.positions.data() + static_cast<std::size_t>(b) * n * 3;
      const std::uint8_t* st = f.states.data() + static_cast<std::size_t>(b) * n;
      if (pose)
        for (int j = 0; j < n; ++j)
          if (st[j]) {
            const Eigen::Vector3d w = pose->apply(Eigen::Vector3d(p[3 * j], p[3 * j + 1], p[3 * j + 2]));
            p[3 * j] = w.x(), p[3 * j + 1] = w.y(), p[3 * j + 2] = w.z();
          }
      Body body{index, id, f.body_ids[b], p, st, f.confidence.empty() ? nullptr : f.confidence.data() + b * n, {}};
      if (body_centre(p, st, n, body.centre)) bodies.push_back(body);
    }
  }
  return bodies;
}

std::map<int, std::vector<int>> associate(const std::vector<Body>& bodies, double distance) {
  std::vector<int> cluster(bodies.size());
  for (std::size_t i = 0; i < bodies.size(); ++i) cluster[i] = static_cast<int>(i);
  std::vector<std::tuple<double, int, int>> pairs;
  for (std::size_t i = 0; i < bodies.size(); ++i)
    for (std::size_t j = i + 1; j < bodies.size(); ++j)
      if (bodies[i].sensor != bodies[j].sensor) {
        const double d = (bodies[i].centre - bodies[j].centre).norm();
        if (d <= distance) pairs.emplace_back(d, static_cast<int>(i), static_cast<int>(j));
      }
  std::sort(pairs.begin(), pairs.end());
  auto root = [&](int i) {
    while (cluster[i] != i) i = cluster[i] = cluster[cluster[i]];
    return i;
  };
  for (const auto& [d, i, j] : pairs) {
    const int a = root(i), b = root(j);
    if (a == b) continue;
    bool clash = false;  // would the merged group hold two bodies of one sensor?
    for (std::size_t x = 0; x < bodies.size() && !clash; ++x)
      if (root(static_cast<int>(x)) == a)
        for (std::size_t y = 0; y < bodies.size() && !clash; ++y)
          clash = root(static_cast<int>(y)) == b && bodies[x].sensor == bodies[y].sensor;
    if (!clash) cluster[b] = a;
  }
  std::map<int, std::vector<int>> groups;
  for (std::size_t i = 0; i < bodies.size(); ++i) groups[root(static_cast<int>(i))].push_back(static_cast<int>(i));
  return groups;
}

int Tracks::find(const std::vector<int>& members, const std::vector<Body>& bodies, const Eigen::Vector3d& centre,
                 const std::vector<bool>& taken) const {
  int best = -1, best_votes = 0;
  for (std::size_t t = 0; t < tracks_.size(); ++t) {
    if (taken[t]) continue;
    int votes = 0;
    for (int i : members)
      for (const auto& m : tracks_[t].members) votes += m.first == bodies[i].sensor_id && m.second == bodies[i].body_id;
    if (votes > best_votes) best = static_cast<int>(t), best_votes = votes;
  }
  if (best < 0) {
    double best_d = distance_;
    for (std::size_t t = 0; t < tracks_.size(); ++t) {
      const double d = (tracks_[t].centre - centre).norm();
      if (!taken[t] && d <= best_d) best = static_cast<int>(t), best_d = d;
    }
  }
  return best;
}

void Tracks::forget_older(std::int64_t now, std::int64_t timeout) {
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(), [&](const Track& t) { return now - t.last_seen > timeout; }),
                tracks_.end());
}

}  // namespace mvmocap::detail
