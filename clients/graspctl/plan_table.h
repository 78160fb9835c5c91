#pragma once
// The ranked table that `graspctl plan` prints, in-process or over DDS.

#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "grasp/object_model.h"
#include "grasp/planner.h"

namespace graspctl {

/// "[  0.12345,  -0.50000,   1.00000]": fixed width, so table columns line up.
std::string FormatPoint(const Eigen::Vector3d& v);

struct PlanTableContext {
  std::string where;        ///< e.g. "threads 2" or "on graspd"
  std::string time_suffix;  ///< appended to the time line (e.g. graspd's times)
};

/// The "request" member of `plan --json`: the fields both forms share (each adds
/// its own, e.g. threads locally, deadline_ms online).
nlohmann::json PlanRequestToJson(const grasp::PlanRequest& request);

/// Prints the object line, the request line, one row per contact of each grasp,
/// and the statistics.
void PrintPlanTable(const grasp::ObjectReport& report, const grasp::PlanRequest& request,
                    const grasp::PlanResult& result, const PlanTableContext& context);

}  // namespace graspctl
