#pragma once
// Body association and tracking: a group's bodies are moved into the world frame with the rig,
// joined across sensors into people (closest pairs of different sensors first, never two bodies
// of one sensor in a person), and each person is matched to a track that keeps its id from frame
// to frame (by the sensors' own body ids, then by distance).
#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "mvmocap/fusion.hpp"
#include "mvmocap/rig.hpp"
#include "server/grouping.hpp"

namespace mvmocap::detail {

/// One sensor's body in a group, in the world frame (its positions moved in place in the slot).
struct Body {
  int sensor = 0;  // index into the known sensors
  int sensor_id = 0;
  std::uint64_t body_id = 0;
  const double* positions = nullptr;     // N x 3, world frame
  const std::uint8_t* states = nullptr;  // N tracking states
  const double* confidence = nullptr;    // N, or nullptr when the sensor sent none
  Eigen::Vector3d centre;
};

/// The slot's bodies that track a joint at all, moved into the world frame (positions of Tracked
/// and Inferred joints transformed in place). `known`: the sensor ids in fusion order (sorted).
std::vector<Body> world_bodies(Slot& slot, const std::optional<Rig>& rig, const std::vector<int>& known, int joints);

/// People: groups of body indices, each with at most one body per sensor, bodies of one person
/// closer than `distance` (metres); in the order of their smallest index's root.
std::map<int, std::vector<int>> associate(const std::vector<Body>& bodies, double distance);

struct Track {
  std::uint64_t id = 0;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  std::int64_t last_seen = 0;
  std::vector<std::pair<int, std::uint64_t>> members;  // (sensor, sensor's body id) in its last frame
  std::unique_ptr<Fuser> fuser;  // one per person: 'motion' and 'robust' remember its last frame
};

class Tracks {
 public:
  explicit Tracks(double distance) : distance_(distance) {}
  /// The track of a person (its bodies `members` of `bodies`, centred at `centre`) not yet `taken`
  /// in this frame: first by the sensors' own body ids, then by distance, else a new one whose
  /// fuser `make_fuser` makes. Marks it taken.
  template <class MakeFuser>
  Track& match(const std::vector<int>& members, const std::vector<Body>& bodies, const Eigen::Vector3d& centre,
               std::vector<bool>& taken, MakeFuser&& make_fuser);
  /// Forgets the people not seen for `timeout` microseconds.
  void forget_older(std::int64_t now, std::int64_t timeout);
  std::vector<Track>& all() { return tracks_; }

 private:
  double distance_;
  std::vector<Track> tracks_;
  std::uint64_t next_id_ = 1;
  int find(const std::vector<int>& members, const std::vector<Body>& bodies, const Eigen::Vector3d& centre,
           const std::vector<bool>& taken) const;
};

template <class MakeFuser>
Track& Tracks::match(const std::vector<int>& members, const std::vector<Body>& bodies, const Eigen::Vector3d& centre,
                     std::vector<bool>& taken, MakeFuser&& make_fuser) {
  int best = find(members, bodies, centre, taken);
  if (best < 0) {
    Track t;
    t.id = next_id_++;
    t.fuser = make_fuser();
    tracks_.push_back(std::move(t));
    taken.push_back(false);
    best = static_cast<int>(tracks_.size()) - 1;
  }
  taken[best] = true;
  return tracks_[best];
}

}  // namespace mvmocap::detail
