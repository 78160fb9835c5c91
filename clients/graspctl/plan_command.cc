// graspctl plan: the closure search. With --local it runs in-process on an object
// given by SPEC (a mesh file or a primitive); without it the request goes to graspd
// (RunPlanOnline, dds_commands.cc).
//
// Output: a table (rank, epsilon, min_mu, paper's verdict, contacts in the
// planning frame) and the per-stage statistics; with --json one object
// {"object": {...}, "grasps": [...], "stats": {...}, "request": {...}} (see
// grasp/workspace_json.h for the fields). Exit 0 also when no grasp is found.
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <limits>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "args.h"
#include "commands.h"
#include "input_files.h"
#include "plan_options.h"
#include "plan_table.h"
#include "grasp/internal/error_format.h"
#include "grasp/object_model.h"
#include "grasp/planner.h"
#include "grasp/workspace_json.h"

namespace graspctl {
namespace {

constexpr const char* kPlanLocalHelp =
    "usage: graspctl plan --local --object SPEC --mu X [--scale mm|cm|m] [--candidates N]\n"
    "                     [--time-ms T] [--top K] [--seed S] [--method geometric|exact]\n"
    "                     [--workspace FILE.json] [--fingers N] [--threads N] [--cone-edges N]\n"
    "                     [--samples N] [--sample-seed S] [--classify-all] [--json]\n"
    "  SPEC            PATH[:scale=mm|cm|m] (any format assimp reads), sphere:radius=R,\n"
    "                  cylinder:radius=R,height=H or box:x=X,y=Y,z=Z (metres)\n"
    "  --scale U       unit of the mesh file (same as :scale=U)\n"
    "  --mu X          friction coefficient (required)\n"
    "  --candidates N  contact sets drawn, at most 100000000 (default 10000; 1000000 when\n"
    "                  only --time-ms)\n"
    "  --time-ms T     wall-time budget of the search and ranking together, ms, > 0\n"
    "                  (results then depend on speed)\n"
    "  --top K         grasps reported (default 10; graspd takes at most its max_top_k, 64\n"
    "                  by default, --local any)\n"
    "  --seed S        same seed, same grasps, whatever --threads (default 1)\n"
    "  --method M      geometric: the paper's test alone (4-5 fingers, circular cones);\n"
    "                  exact (default): the paper's test, cheap rejections, then the exact test\n"
    "  --workspace F   object pose and finger regions (see README); default: object frame =\n"
    "                  planning frame, --fingers fingers (default 4) anywhere on the surface\n"
    "  --threads N     worker threads (default: all cores)\n"
    "  --cone-edges N  0 exact circular cones (default), N >= 3 inscribed N-edge pyramids\n"
    "  --samples N     surface samples of the object (default 20000; any >= 1, where graspd's\n"
    "                  loads take 16..200000), --sample-seed S their seed (default 1; 0 means 1,\n"
    "                  as on graspd)\n"
    "  --classify-all  exact test on every set, for complete statistics (default: only on the\n"
    "                  sets that could rank; the same grasps)\n"
    "  --json          one JSON object; a contact's point and normal are in the object frame O\n"
    "                  (the mesh file's coordinates), point_planning and normal_planning in the\n"
    "                  planning frame P; NaN (e.g. a min_mu a deadline cut) is null (table: nan)\n";

constexpr std::int64_t kDefaultSets = 10000;

bool HasFlag(Args args, const char* flag) {
  for (const std::string& a : args) {
    if (a == flag) return true;
  }
  return false;
}

std::int64_t PositiveInt(const ArgParser& parser, const char* name, std::int64_t fallback,
                         std::int64_t max = std::numeric_limits<std::int32_t>::max(), std::int64_t min = 1) {
  const std::optional<std::int64_t> value = parser.Int(name);
  if (!value) return fallback;
  // Without a limit of the option's own, 2147483647 is only the int's: not
  // named as the option's range (as plan on graspd says).
  const bool own_max = max != std::numeric_limits<std::int32_t>::max();
  if (*value > max && !own_max) {
    throw UsageError{"option --" + std::string(name) + " " + std::to_string(*value) + " does not fit 32 bits"};
  }
  if (*value < min || *value > max) {
    const std::string range = own_max ? "in " + std::to_string(min) + ".." + std::to_string(max)
                                      : ">= " + std::to_string(min);
    throw UsageError{"option --" + std::string(name) + " must be " + range + ", got " + std::to_string(*value)};
  }
  return *value;
}

int RunPlanLocal(Args args) {
  const ArgParser parser(args,
                         {"object", "scale", "mu", "candidates", "time-ms", "top", "seed", "method",
                          "workspace", "fingers", "threads", "cone-edges", "samples", "sample-seed"},
                         {"local", "json", "classify-all"}, OnlineOnlyPlanOptions());
  std::optional<std::string> spec = parser.String("object");
  if (!spec || spec->empty()) throw UsageError{"option --object SPEC is required"};
  const std::optional<double> mu = parser.Double("mu");
  if (!mu) throw UsageError{"option --mu X is required"};
  if (const std::optional<std::string> scale = parser.String("scale")) {
    if (grasp::IsPrimitiveSpec(*spec)) {
      throw UsageError{"option --scale applies to mesh files; primitive dimensions are metres"};
    }
    if (spec->find(":scale=") != std::string::npos) {
      throw UsageError{"give the mesh unit once: --object " + *spec + " already has :scale="};
    }
    ParseOption(parser, "scale", grasp::ParseLengthUnit);  // names a bad unit before any file is read
    *spec += ":scale=" + *scale;
  }

  grasp::PlanRequest request;
  request.mu = *mu;
  const bool has_sets = parser.Has("candidates");
  request.max_sets = PositiveInt(parser, "candidates", kDefaultSets, kMaxLocalSets);
  if (const std::optional<double> time_ms = parser.Double("time-ms")) {
    if (!(*time_ms > 0.0)) {
      throw UsageError{"option --time-ms must be > 0, got " + grasp::internal::FormatNumber(*time_ms)};
    }
    request.time_budget_ms = *time_ms;
    if (!has_sets) request.max_sets = kTimeOnlySets;
  }
  request.top_k = static_cast<int>(PositiveInt(parser, "top", request.top_k));
  request.classify_all = parser.Has("classify-all");
  if (const std::optional<std::int64_t> seed = parser.Int("seed")) {
    if (*seed < 0) throw UsageError{"option --seed must be >= 0, got " + std::to_string(*seed)};
    request.seed = static_cast<std::uint64_t>(*seed);
  }
  request.method = ParseOption(parser, "method", grasp::ParseMethod).value_or(request.method);
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  request.threads = ThreadsOption(parser, cores);
  request.exact.cone_edges = ConeEdgesOption(parser);
  if (const std::optional<std::string> path = parser.String("workspace")) {
    if (parser.Has("fingers")) {
      throw UsageError{"options --workspace and --fingers exclude each other (the workspace lists "
                       "the fingers)"};
    }
    const grasp::Workspace workspace =
        grasp::ParseWorkspaceText(ReadFile(*path, "workspace file"), *path);
    request.X_PO = workspace.X_PO;
    request.fingers = workspace.fingers;
  } else {
    request.fingers = grasp::MakeUnconstrainedFingers(
        static_cast<int>(PositiveInt(parser, "fingers", 4, grasp::kMaxFingers, grasp::kMinFingers)));
  }
  grasp::SamplingOptions sampling;
  sampling.count = static_cast<int>(PositiveInt(parser, "samples", sampling.count));
  if (const std::optional<std::int64_t> seed = parser.Int("sample-seed")) {
    if (*seed < 0) throw UsageError{"option --sample-seed must be >= 0, got " + std::to_string(*seed)};
    // As graspd reads it (the wire's 0 is "the default"), so that --local and
    // load give one object the same samples.
    sampling.seed = *seed == 0 ? grasp::SamplingOptions{}.seed : static_cast<std::uint64_t>(*seed);
  }

  // Locally an unreadable or broken mesh is bad input (exit 2), like a bad spec.
  std::shared_ptr<const grasp::ObjectModel> object;
  try {
    object = grasp::ObjectModel::FromSpec(*spec, sampling);
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(e.what());
  }
  const grasp::PlanResult result = grasp::Plan(*object, request);

  if (parser.Has("json")) {
    nlohmann::json out = grasp::PlanResultToJson(result, object->report());
    out["request"] = PlanRequestToJson(request);
    out["request"]["threads"] = request.threads;
    out["request"]["samples"] = sampling.count;
    std::cout << grasp::internal::DumpJson(out, 2) << "\n";
  } else {
    PrintPlanTable(object->report(), request, result, {"threads " + std::to_string(request.threads), ""});
  }
  return 0;
}

}  // namespace

int RunPlan(Args args) {
  if (!HasFlag(args, "--local")) {
    if (HasFlag(args, "--help") || HasFlag(args, "-h")) std::cout << kPlanLocalHelp << "\n";
    return RunPlanOnline(args);
  }
  if (HasFlag(args, "--help") || HasFlag(args, "-h")) {
    std::cout << kPlanLocalHelp;
    return 0;
  }
  return RunPlanLocal(args);
}

}  // namespace graspctl
