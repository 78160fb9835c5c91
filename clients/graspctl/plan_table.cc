#include "plan_table.h"

#include <cmath>
#include <cstdio>
#include <string>

#include "plan_options.h"
#include "grasp/text_escape.h"

namespace graspctl {

std::string FormatEpsilon(double epsilon) {
  char buffer[32];
  const bool small = epsilon != 0.0 && std::abs(epsilon) < kSmallEpsilon;
  std::snprintf(buffer, sizeof(buffer), small ? "%.3e" : "%.6f", epsilon);
  return buffer;
}

std::string SearchStoppedNote(const grasp::PlanRequest& request, const grasp::PlanStats& stats) {
  // A deadline may cut the ranking after a complete search: say that too.
  const std::string ranking_cut =
      stats.limit_cut ? "note: the deadline cut the ranking: grasps may be missing, and min_mu is nan where no "
                        "time was left"
                      : "";
  if (!stats.search_cut) return ranking_cut;
  const std::string drawn = grasp::FormatSetsDrawn(stats, request.max_sets);
  if (!ranking_cut.empty()) {
    return "note: the deadline stopped the search after " + drawn +
           " and cut the ranking: grasps may be missing, and min_mu is nan where no time was left";
  }
  if (stats.cancelled) {
    return "note: the search was cancelled after " + drawn + "; counts and grasps may be partial";
  }
  return "note: the time budget or deadline stopped the search after " + drawn +
         "; grasps depend on the machine's speed";
}

std::string FormatPoint(const Eigen::Vector3d& v) {
  char buffer[96];
  std::snprintf(buffer, sizeof(buffer), "[%9.5f, %9.5f, %9.5f]", v.x(), v.y(), v.z());
  return buffer;
}

void PrintPlanTable(const grasp::ObjectReport& report, const grasp::PlanRequest& request,
                    const grasp::PlanResult& result, const PlanTableContext& context) {
  // Texts escaped: online, the report and the finger names come from graspd.
  using grasp::EscapeControls;
  std::printf("object %s (%s", EscapeControls(report.name).c_str(),
              report.kind.empty() ? "?" : EscapeControls(report.kind).c_str());
  if (report.kind == "mesh") std::printf(", %lld triangles", static_cast<long long>(report.triangles));
  std::printf("): centroid %s m, L %.5g m\n", FormatPoint(report.p_OCentroid).c_str(),
              report.characteristic_length);
  for (const std::string& warning : report.warnings) std::printf("warning: %s\n", EscapeControls(warning).c_str());
  std::printf("mu %.4g, %zu fingers, method %s, seed %llu, %s\n", request.mu, request.fingers.size(),
              grasp::MethodName(request.method), static_cast<unsigned long long>(request.seed),
              context.where.c_str());
  if (result.grasps.empty()) {
    std::printf("no force-closure grasp found\n");
  } else {
    std::printf("%4s  %-10s %-10s %-5s  %-8s %-33s %s\n", "rank", "epsilon", "min_mu", "paper",
                "finger", "point (planning frame, m)", "inward normal");
  }
  // A min_mu at the search's floor is no measurement: the grasp closes with any
  // friction down to there, and the table says "<=" (--json keeps the number).
  const double floor_mu = grasp::MinFrictionFloor(request.mu);
  for (const grasp::PlannedGrasp& g : result.grasps) {
    char min_mu[32];
    std::snprintf(min_mu, sizeof(min_mu), "%s%.4g", g.min_mu <= floor_mu ? "<=" : "", g.min_mu);
    for (std::size_t c = 0; c < g.contacts.size(); ++c) {
      const grasp::PlannedContact& contact = g.contacts[c];
      if (c == 0) {
        std::printf("%4d  %-10s %-10s %-5s  ", g.rank, FormatEpsilon(g.epsilon).c_str(), min_mu,
                    g.geometric ? "yes" : "no");
      } else {
        std::printf("%4s  %-10s %-10s %-5s  ", "", "", "", "");
      }
      std::printf("%-8s %-33s %s\n", EscapeControls(contact.finger).c_str(), FormatPoint(contact.p_PC).c_str(),
                  FormatPoint(contact.n_P).c_str());
    }
  }
  const grasp::PlanStats& s = result.stats;
  const std::string unique = s.unique < 0 ? "not counted (no time left, or cancelled)" : std::to_string(s.unique);
  std::printf("sets %lld: coplanar %lld, antipodal %lld, geometric yes %lld, cheap-rejected %lld, "
              "unverified %lld, exact yes %lld, force closure %lld, unique %s\n",
              static_cast<long long>(s.sets), static_cast<long long>(s.coplanar), static_cast<long long>(s.antipodal),
              static_cast<long long>(s.geometric), static_cast<long long>(s.cheap_rejected),
              static_cast<long long>(s.unverified), static_cast<long long>(s.exact),
              static_cast<long long>(s.force_closure), unique.c_str());
  if (s.exhaustive) {
    std::printf("the regions allow %lld distinct sets (at most the %lld asked for): each is drawn once, not at "
                "random\n",
                static_cast<long long>(s.distinct_sets), static_cast<long long>(request.max_sets));
  }
  std::printf("time ms: sample %.2f, classify %.2f, rank %.2f, total %.2f%s\n", s.sample_ms,
              s.classify_ms, s.rank_ms, s.total_ms, context.time_suffix.c_str());
  if (const std::string note = SearchStoppedNote(request, s); !note.empty()) std::printf("%s\n", note.c_str());
}

nlohmann::json PlanRequestToJson(const grasp::PlanRequest& request) {
  return {{"mu", request.mu},
          {"fingers", request.fingers.size()},
          {"method", grasp::MethodName(request.method)},
          {"seed", request.seed},
          {"max_sets", request.max_sets},
          {"time_budget_ms", request.time_budget_ms},
          {"top_k", request.top_k},
          {"cone_edges", request.exact.cone_edges},
          {"classify_all", request.classify_all}};
}

}  // namespace graspctl
