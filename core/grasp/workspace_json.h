#pragma once
// JSON forms of the planner's inputs and outputs, shared by graspctl and graspd.
//
// Workspace document (lengths in metres, in the planning frame P):
//   {
//     "pose": {"position": [x, y, z], "orientation": [w, x, y, z]},
//     "fingers": [
//       {"name": "thumb", "box": {"min": [x, y, z], "max": [x, y, z]},
//        "approach": {"direction": [x, y, z], "angle_deg": 60}},
//       {"name": "index", "sphere": {"center": [x, y, z], "radius": 0.05}},
//       {"name": "middle"}
//     ]
//   }
//  - "pose" (optional, default identity) is X_PO, the object's pose in P: the
//    position of O's origin and a UNIT quaternion w, x, y, z (|q| must be within
//    1e-3 of 1, see kUnitQuaternionTolerance; it is then normalised).
//  - "fingers" (optional, default thumb/index/middle/ring anywhere): 2..5 fingers,
//    thumb first; names unique and non-empty. Each has at most one of "box"
//    (closed, min <= max) or "sphere" (closed ball, radius > 0); with neither the
//    finger may touch anywhere. "approach" (optional) keeps the contacts whose
//    inward normal, in P, is within angle_deg (0..180) of direction (non-zero, any
//    length).
//  - Unknown keys are errors (a misspelt key would otherwise be silently ignored).
// Errors are std::invalid_argument naming the finger and the field, e.g.
// "workspace: fingers[1] 'index': sphere.radius -0.1 must be finite and > 0".

#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "grasp/object_model.h"
#include "grasp/planner.h"

namespace grasp {

struct Workspace {
  Eigen::Isometry3d X_PO{Eigen::Isometry3d::Identity()};
  std::vector<FingerRegion> fingers;
};

/// Quaternion norms further than this from 1 are rejected; closer ones are
/// normalised. Wide enough for quaternions written with four decimals
/// ([0.7071, 0.7071, 0, 0] has norm 0.99999), narrow enough to catch a wrong one.
inline constexpr double kUnitQuaternionTolerance = 1e-3;

/// Parses a workspace document (see above). @throws std::invalid_argument.
Workspace ParseWorkspace(const nlohmann::json& document);
/// Same from text; malformed JSON is an std::invalid_argument naming `source`.
Workspace ParseWorkspaceText(const std::string& text, const std::string& source = "workspace");
/// The document ParseWorkspace reads back to the same workspace (to rounding of
/// the angle's degrees <-> radians conversion).
nlohmann::json WorkspaceToJson(const Workspace& workspace);

/// {"name", "source", "kind", "triangles", "degenerate_triangles_dropped", "area",
///  "volume", "watertight", "manifold", "centroid_kind", "centroid", "bbox_min",
///  "bbox_max", "characteristic_length", "warnings"}; lengths in metres, frame O.
nlohmann::json ObjectReportToJson(const ObjectReport& report);

/// {"rank", "epsilon", "min_mu", "geometric", "set", "contacts": [{"finger",
///  "point", "normal", "point_planning", "normal_planning", "triangle", "sample"}]}.
/// A NaN min_mu is written as null.
nlohmann::json PlannedGraspToJson(const PlannedGrasp& grasp);

/// {"sets", "cheap_rejected", "coplanar", "antipodal", "geometric", "exact",
///  "unverified", "force_closure", "unique", "epsilons", "exhaustive", "distinct_sets", "search_cut",
///  "limit_cut",
///  "sample_ms", "classify_ms", "rank_ms", "total_ms"}
/// ("unique" -1: not counted, see PlanStats::unique).
nlohmann::json PlanStatsToJson(const PlanStats& stats);

/// {"object": ObjectReportToJson, "grasps": [...], "stats": PlanStatsToJson}.
nlohmann::json PlanResultToJson(const PlanResult& result, const ObjectReport& report);

namespace internal {
/// A JSON value for an error message: a scalar as JSON (cut to 64 characters),
/// an array or object by its kind and size. Never recursive, so that deeply
/// nested input (100,000 levels) cannot exhaust the stack while being reported.
std::string DescribeJson(const nlohmann::json& value);
/// `value` as JSON text (`indent` as nlohmann's dump), bytes that are not UTF-8
/// replaced rather than thrown on: messages may carry a request's raw bytes.
std::string DumpJson(const nlohmann::json& value, int indent = -1);
/// `text` parsed as JSON. @throws std::invalid_argument "WHAT is not valid JSON:
/// ..." (syntax, numbers beyond a double) or "WHAT has the key 'K' twice in one
/// object" (which JSON readers otherwise resolve silently, keeping one).
nlohmann::json ParseJsonWithoutDuplicateKeys(const std::string& text, const std::string& what);
}  // namespace internal

}  // namespace grasp
