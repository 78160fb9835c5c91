#include "grasp/workspace_json.h"
#include "grasp/internal/error_format.h"
#include "grasp/text_escape.h"

#include <cmath>
#include <initializer_list>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>

namespace grasp {

std::string internal::DumpJson(const nlohmann::json& value, int indent) {
  return value.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string internal::DescribeJson(const nlohmann::json& value) {
  if (value.is_array()) return "an array of " + std::to_string(value.size());
  if (value.is_object()) return "an object of " + std::to_string(value.size()) + " keys";
  constexpr std::size_t kMaxShown = 64;
  std::string text = DumpJson(value);
  if (text.size() > kMaxShown) text = text.substr(0, kMaxShown) + "...";
  return text;
}

namespace {

using nlohmann::json;

using internal::FormatNumber;

[[noreturn]] void Fail(const std::string& where, const std::string& message) {
  throw std::invalid_argument("workspace: " + where + message);
}

void CheckObject(const json& value, const std::string& where, const std::string& field) {
  if (!value.is_object()) Fail(where, field + " must be a JSON object, got " + internal::DescribeJson(value));
}

void CheckKeys(const json& object, const std::string& where, const std::string& field,
               std::initializer_list<const char*> allowed) {
  for (auto it = object.begin(); it != object.end(); ++it) {
    bool known = false;
    for (const char* key : allowed) known = known || it.key() == key;
    if (!known) {
      std::string list;
      for (const char* key : allowed) list += std::string(list.empty() ? "" : ", ") + key;
      Fail(where, (field.empty() ? "" : field + ": ") + "unknown key '" + it.key() +
                      "' (expected " + list + ")");
    }
  }
}

const json& Require(const json& object, const char* key, const std::string& where,
                    const std::string& field) {
  const auto it = object.find(key);
  if (it == object.end()) Fail(where, field + " is missing");
  return *it;
}

double Number(const json& value, const std::string& where, const std::string& field) {
  if (!value.is_number()) Fail(where, field + " must be a number, got " + internal::DescribeJson(value));
  const double x = value.get<double>();
  if (!std::isfinite(x)) Fail(where, field + " must be finite, got " + FormatNumber(x));
  return x;
}

template <int N>
Eigen::Matrix<double, N, 1> Numbers(const json& value, const std::string& where,
                                    const std::string& field) {
  if (!value.is_array() || value.size() != static_cast<std::size_t>(N)) {
    Fail(where, field + " must be an array of " + std::to_string(N) + " numbers, got " +
                    internal::DescribeJson(value));
  }
  Eigen::Matrix<double, N, 1> out;
  for (int i = 0; i < N; ++i) {
    out[i] = Number(value[static_cast<std::size_t>(i)], where, field + "[" + std::to_string(i) + "]");
  }
  return out;
}

Eigen::Isometry3d ParsePose(const json& pose) {
  const std::string where;
  CheckObject(pose, where, "pose");
  CheckKeys(pose, where, "pose", {"position", "orientation"});
  Eigen::Isometry3d X_PO = Eigen::Isometry3d::Identity();
  if (pose.contains("position")) {
    X_PO.translation() = Numbers<3>(pose["position"], where, "pose.position");
  }
  if (pose.contains("orientation")) {
    const Eigen::Vector4d q = Numbers<4>(pose["orientation"], where, "pose.orientation");
    const double norm = q.norm();
    if (!(std::abs(norm - 1.0) <= kUnitQuaternionTolerance)) {
      Fail(where, "pose.orientation [w, x, y, z] = [" + FormatNumber(q[0]) + ", " + FormatNumber(q[1]) +
                      ", " + FormatNumber(q[2]) + ", " + FormatNumber(q[3]) + "] has norm " + FormatNumber(norm) +
                      "; a unit quaternion is required (|q| within 1e-3 of 1)");
    }
    // Within the tolerance, normalising removes the residual (rounding, or
    // decimals cut short) so that the rotation matrix is orthonormal.
    const Eigen::Quaterniond quaternion(q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm);
    X_PO.linear() = quaternion.toRotationMatrix();
  }
  return X_PO;
}

FingerRegion ParseFinger(const json& finger, std::size_t index) {
  std::string where = "fingers[" + std::to_string(index) + "]: ";
  CheckObject(finger, where, "finger");
  FingerRegion region;
  const json& name = Require(finger, "name", where, "name");
  if (!name.is_string() || name.get<std::string>().empty()) {
    Fail(where, "name must be a non-empty string, got " + internal::DescribeJson(name));
  }
  region.finger = name.get<std::string>();
  where = "fingers[" + std::to_string(index) + "] '" + EscapeName(region.finger) + "': ";
  CheckKeys(finger, where, "", {"name", "box", "sphere", "approach"});
  if (finger.contains("box") && finger.contains("sphere")) {
    Fail(where, "has both box and sphere; give at most one region shape");
  }
  if (finger.contains("box")) {
    const json& box = finger["box"];
    CheckObject(box, where, "box");
    CheckKeys(box, where, "box", {"min", "max"});
    region.shape = FingerRegion::Shape::kBox;
    region.box_min_P = Numbers<3>(Require(box, "min", where, "box.min"), where, "box.min");
    region.box_max_P = Numbers<3>(Require(box, "max", where, "box.max"), where, "box.max");
    for (int i = 0; i < 3; ++i) {
      if (region.box_min_P[i] > region.box_max_P[i]) {
        Fail(where, "box.min[" + std::to_string(i) + "] " + FormatNumber(region.box_min_P[i]) +
                        " exceeds box.max[" + std::to_string(i) + "] " +
                        FormatNumber(region.box_max_P[i]));
      }
    }
  }
  if (finger.contains("sphere")) {
    const json& sphere = finger["sphere"];
    CheckObject(sphere, where, "sphere");
    CheckKeys(sphere, where, "sphere", {"center", "radius"});
    region.shape = FingerRegion::Shape::kSphere;
    region.center_P =
        Numbers<3>(Require(sphere, "center", where, "sphere.center"), where, "sphere.center");
    region.radius = Number(Require(sphere, "radius", where, "sphere.radius"), where, "sphere.radius");
    if (!(region.radius > 0.0)) {
      Fail(where, "sphere.radius " + FormatNumber(region.radius) + " must be finite and > 0");
    }
  }
  if (finger.contains("approach")) {
    const json& approach = finger["approach"];
    CheckObject(approach, where, "approach");
    CheckKeys(approach, where, "approach", {"direction", "angle_deg"});
    region.has_approach = true;
    region.approach_P = Numbers<3>(Require(approach, "direction", where, "approach.direction"),
                                   where, "approach.direction");
    if (!(region.approach_P.cwiseAbs().maxCoeff() > 0.0)) {
      Fail(where, "approach.direction must be a non-zero vector");
    }
    region.approach_P = internal::UnitDirection(region.approach_P);
    const double degrees = Number(Require(approach, "angle_deg", where, "approach.angle_deg"),
                                  where, "approach.angle_deg");
    if (degrees < 0.0 || degrees > 180.0) {
      Fail(where, "approach.angle_deg " + FormatNumber(degrees) + " is not in [0, 180]");
    }
    region.approach_angle = degrees * std::numbers::pi / 180.0;
  }
  return region;
}

json Vector(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json NumberOrNull(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

}  // namespace

Workspace ParseWorkspace(const json& document) {
  CheckObject(document, "", "the document");
  CheckKeys(document, "", "", {"pose", "fingers"});
  Workspace workspace;
  if (document.contains("pose")) workspace.X_PO = ParsePose(document["pose"]);
  if (!document.contains("fingers")) {
    workspace.fingers = MakeUnconstrainedFingers(4);
    return workspace;
  }
  const json& fingers = document["fingers"];
  if (!fingers.is_array()) Fail("", "fingers must be an array, got " + internal::DescribeJson(fingers));
  if (fingers.size() < static_cast<std::size_t>(kMinFingers) ||
      fingers.size() > static_cast<std::size_t>(kMaxFingers)) {
    Fail("", "fingers has " + std::to_string(fingers.size()) + (fingers.size() == 1 ? " entry; " : " entries; ") +
                 std::to_string(kMinFingers) + " to " + std::to_string(kMaxFingers) +
                 " are supported (thumb first)");
  }
  for (std::size_t i = 0; i < fingers.size(); ++i) {
    FingerRegion region = ParseFinger(fingers[i], i);
    for (std::size_t j = 0; j < workspace.fingers.size(); ++j) {
      if (workspace.fingers[j].finger == region.finger) {
        Fail("fingers[" + std::to_string(i) + "] '" + EscapeName(region.finger) + "': ",
             "name is also used by fingers[" + std::to_string(j) + "]");
      }
    }
    workspace.fingers.push_back(std::move(region));
  }
  return workspace;
}

nlohmann::json internal::ParseJsonWithoutDuplicateKeys(const std::string& text, const std::string& what) {
  json document;
  // JSON leaves duplicate keys to the reader and nlohmann keeps the last: a
  // workspace with two "pose" entries would silently lose one, so refuse it.
  std::vector<std::set<std::string>> keys;  // of each object being parsed
  std::string duplicate;
  const json::parser_callback_t check_keys = [&](int, json::parse_event_t event, json& parsed) {
    if (event == json::parse_event_t::object_start) keys.emplace_back();
    if (event == json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    if (event == json::parse_event_t::key && !keys.empty() && !keys.back().insert(parsed.get<std::string>()).second &&
        duplicate.empty()) {
      duplicate = parsed.get<std::string>();
    }
    return true;
  };
  try {
    document = json::parse(text, check_keys);
  } catch (const json::exception& e) {  // syntax errors and number overflow (1e400)
    throw std::invalid_argument(what + " is not valid JSON: " + e.what());
  }
  if (!duplicate.empty()) {
    throw std::invalid_argument(what + " has the key '" + duplicate + "' twice in one object");
  }
  return document;
}

Workspace ParseWorkspaceText(const std::string& text, const std::string& source) {
  return ParseWorkspace(internal::ParseJsonWithoutDuplicateKeys(text, "workspace: " + source));
}

json WorkspaceToJson(const Workspace& workspace) {
  const Eigen::Quaterniond q(workspace.X_PO.linear());
  json document;
  document["pose"] = {{"position", Vector(workspace.X_PO.translation())},
                      {"orientation", json::array({q.w(), q.x(), q.y(), q.z()})}};
  json fingers = json::array();
  for (const FingerRegion& region : workspace.fingers) {
    json finger = {{"name", region.finger}};
    if (region.shape == FingerRegion::Shape::kBox) {
      finger["box"] = {{"min", Vector(region.box_min_P)}, {"max", Vector(region.box_max_P)}};
    } else if (region.shape == FingerRegion::Shape::kSphere) {
      finger["sphere"] = {{"center", Vector(region.center_P)}, {"radius", region.radius}};
    }
    if (region.has_approach) {
      finger["approach"] = {{"direction", Vector(region.approach_P)},
                            {"angle_deg", region.approach_angle * 180.0 / std::numbers::pi}};
    }
    fingers.push_back(std::move(finger));
  }
  document["fingers"] = std::move(fingers);
  return document;
}

json ObjectReportToJson(const ObjectReport& report) {
  return {{"name", report.name},
          {"source", report.source},
          {"kind", report.kind},
          {"triangles", report.triangles},
          {"degenerate_triangles_dropped", report.degenerate_triangles_dropped},
          {"area", report.area},
          {"volume", report.volume},
          {"watertight", report.watertight},
          {"manifold", report.manifold},
          {"centroid_kind", report.centroid_kind},
          {"centroid", Vector(report.p_OCentroid)},
          {"bbox_min", Vector(report.bbox_min_O)},
          {"bbox_max", Vector(report.bbox_max_O)},
          {"characteristic_length", report.characteristic_length},
          {"warnings", report.warnings}};
}

json PlannedGraspToJson(const PlannedGrasp& grasp) {
  json contacts = json::array();
  for (const PlannedContact& c : grasp.contacts) {
    contacts.push_back({{"finger", c.finger},
                        {"point", Vector(c.p_OC)},
                        {"normal", Vector(c.n_O)},
                        {"point_planning", Vector(c.p_PC)},
                        {"normal_planning", Vector(c.n_P)},
                        {"triangle", c.triangle},
                        {"sample", c.sample}});
  }
  return {{"rank", grasp.rank},
          {"epsilon", NumberOrNull(grasp.epsilon)},
          {"min_mu", NumberOrNull(grasp.min_mu)},
          {"geometric", grasp.geometric},
          {"set", grasp.set},
          {"contacts", std::move(contacts)}};
}

json PlanStatsToJson(const PlanStats& stats) {
  return {{"sets", stats.sets},
          {"cheap_rejected", stats.cheap_rejected},
          {"coplanar", stats.coplanar},
          {"antipodal", stats.antipodal},
          {"geometric", stats.geometric},
          {"exact", stats.exact},
          {"unverified", stats.unverified},
          {"force_closure", stats.force_closure},
          {"unique", stats.unique},
          {"epsilons", stats.epsilons},
          {"exhaustive", stats.exhaustive},
          {"distinct_sets", stats.distinct_sets},
          {"search_cut", stats.search_cut},
          {"limit_cut", stats.limit_cut},
          {"sample_ms", stats.sample_ms},
          {"classify_ms", stats.classify_ms},
          {"rank_ms", stats.rank_ms},
          {"total_ms", stats.total_ms}};
}

json PlanResultToJson(const PlanResult& result, const ObjectReport& report) {
  json grasps = json::array();
  for (const PlannedGrasp& grasp : result.grasps) grasps.push_back(PlannedGraspToJson(grasp));
  return {{"object", ObjectReportToJson(report)},
          {"grasps", std::move(grasps)},
          {"stats", PlanStatsToJson(result.stats)}};
}

}  // namespace grasp
