#pragma once
// The closure search: draws contact sets from each finger's candidate samples,
// classifies them (cheap rejections, the paper's test, the exact test) and ranks
// the force-closure ones by quality.
//
// Frames: O is the object frame (see object_model.h); P is the planning frame,
// in which the request gives the object's pose X_PO and the fingers' regions.

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "grasp/force_closure.h"
#include "grasp/object_model.h"

namespace grasp {

enum class Method {
  kGeometric,  ///< the paper's sufficient test alone (four fingers)
  kExact,      ///< cheap rejections, the paper's test, then the exact test
};

/// Where one finger may touch, in the planning frame P.
struct FingerRegion {
  enum class Shape { kAnywhere, kBox, kSphere };
  std::string finger;                 ///< name, e.g. "thumb", "index"
  Shape shape{Shape::kAnywhere};
  Eigen::Vector3d box_min_P{Eigen::Vector3d::Zero()};  ///< kBox corners, metres
  Eigen::Vector3d box_max_P{Eigen::Vector3d::Zero()};
  Eigen::Vector3d center_P{Eigen::Vector3d::Zero()};   ///< kSphere centre, metres
  double radius{0.0};                                  ///< kSphere radius, metres
  /// Optional approach cone, used iff has_approach: the contact's inward normal
  /// (in P) must lie within approach_angle (radians) of the unit vector approach_P.
  bool has_approach{false};
  Eigen::Vector3d approach_P{Eigen::Vector3d::UnitZ()};
  double approach_angle{0.0};
};

struct PlanRequest {
  Eigen::Isometry3d X_PO{Eigen::Isometry3d::Identity()};  ///< pose of O in P
  std::vector<FingerRegion> fingers;  ///< thumb first, 2..5 fingers
  double mu{0.5};                     ///< friction coefficient, finite, > 0
  std::int64_t max_sets{10000};       ///< budget of contact sets drawn (> 0)
  double time_budget_ms{0.0};         ///< wall-time budget; <= 0 means none
  int top_k{10};                      ///< grasps returned (>= 1)
  std::uint64_t seed{1};              ///< same seed, same grasps, any thread count
  Method method{Method::kExact};
  int threads{1};                     ///< worker threads (>= 1)
  ForceClosureOptions exact;          ///< cone model; L defaults to the object's
};

struct PlannedContact {
  std::string finger;
  Eigen::Vector3d p_OC, n_O;  ///< in the object frame (n inward, unit)
  Eigen::Vector3d p_PC, n_P;  ///< in the planning frame
  std::int32_t triangle{-1};
};

struct PlannedGrasp {
  int rank{0};            ///< 1-based
  double epsilon{0.0};    ///< Ferrari-Canny, see force_closure.h
  double min_mu{0.0};     ///< smallest closing friction
  bool geometric{false};  ///< accepted by the paper's test
  std::vector<PlannedContact> contacts;
};

struct PlanStats {
  std::int64_t sets{0}, coplanar{0}, antipodal{0}, geometric{0}, exact{0};
  std::int64_t unique{0};  ///< force-closure grasps left after merging near-duplicates
  double sample_ms{0}, classify_ms{0}, rank_ms{0}, total_ms{0};
};

struct PlanResult {
  std::vector<PlannedGrasp> grasps;
  PlanStats stats;
};

/// Checks a request against an object. @throws std::invalid_argument naming the
/// field: friction, finger count, region shape, empty region ("finger 'index'
/// region contains no surface sample"), budgets, quaternion of X_PO, threads.
void ValidatePlanRequest(const ObjectModel& object, const PlanRequest& request);

/// Plans. @throws std::invalid_argument as ValidatePlanRequest.
PlanResult Plan(const ObjectModel& object, const PlanRequest& request);

}  // namespace grasp
