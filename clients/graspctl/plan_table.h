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

/// Below this, the table prints epsilon as "%.3e" rather than "%.6f", which
/// would show 0.000000 for the tiny epsilons of low friction.
inline constexpr double kSmallEpsilon = 1e-4;

/// The epsilon column: "0.123457", or "2.131e-07" for |epsilon| < kSmallEpsilon
/// (not 0). --json prints full precision instead.
std::string FormatEpsilon(double epsilon);

/// The note that a time budget, a deadline or a cancel stopped the search
/// (PlanStats::search_cut; the grasps then depend on the machine's speed): "note:
/// the time budget or deadline stopped the search after N of M sets; grasps
/// depend on the machine's speed" ("N of D distinct sets" when exhaustive); or that a deadline cut the ranking (PlanStats::limit_cut), with or
/// without the search. Empty when the search drew every set and the ranking was
/// not cut.
std::string SearchStoppedNote(const grasp::PlanRequest& request, const grasp::PlanStats& stats);

struct PlanTableContext {
  std::string where;        ///< e.g. "threads 2" or "on graspd"
  std::string time_suffix;  ///< appended to the time line (e.g. graspd's times)
};

/// The "request" member of `plan --json`: the fields both forms share (each adds
/// its own, e.g. threads locally, deadline_ms online).
nlohmann::json PlanRequestToJson(const grasp::PlanRequest& request);

/// Prints the object line, the request line, one row per contact of each grasp,
/// the statistics, and SearchStoppedNote when there is one.
void PrintPlanTable(const grasp::ObjectReport& report, const grasp::PlanRequest& request,
                    const grasp::PlanResult& result, const PlanTableContext& context);

}  // namespace graspctl
