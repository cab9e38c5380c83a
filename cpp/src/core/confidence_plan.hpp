#pragma once
// Private: a skeleton model, its profile and the confidence options flattened for the hot loops
// (confidence_kernels.hpp).
#include <vector>

#include "mvmocap/confidence.hpp"

namespace mvmocap {
namespace detail {
/// Not an API: the model, profile and options flattened for the hot loops (src/confidence_kernels.hpp).
struct ConfidencePlan {
  /// Angles whose range is not the full circle, grouped by the geometry they measure (a joint's
  /// flexion and abduction share one segment: it is computed once).
  struct AngleGroup {
    int kind = 0, a = -1, b = -1, c = -1, frame = -1;
    int first = 0, last = 0;  ///< its angles: angles[first, last)
  };
  struct Angle {  ///< the axis and sign it is read with, its range [lo, hi] in radians and the bounds' directions
    int index = -1, joint = -1, axis = 0;
    double sign = 1.0;
    double lo = 0.0, hi = 0.0, lo_x = 1.0, lo_y = 0.0, hi_x = 1.0, hi_y = 0.0;
    bool short_arc = true;
  };
  struct Link {  ///< a bone, parent -> joint, with its measured length (0: none)
    int joint = -1, parent = -1;
    double expected = 0.0;
  };
  int num_joints = 0;
  std::vector<BodyFrameDef> frames;
  std::vector<AngleGroup> groups;
  std::vector<Angle> angles;
  std::vector<Link> links;  ///< topological order
  ConfidenceOptions options;
};
}  // namespace detail
}  // namespace mvmocap
