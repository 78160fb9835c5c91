// graspctl evaluate: verdicts and quality of grasps read from JSON.
//
// Input:  {"mu": 0.6, "grasps": [[{"point":[x,y,z], "normal":[x,y,z], "mu":0.5}, ...], ...]}
//   points in metres relative to the torque reference (the object's centroid),
//   normals pointing into the object (any length), a per-contact "mu" overrides the
//   top-level one and --mu overrides both. Other keys are errors.
// Output: one JSON object on stdout (see README.md, "graspctl evaluate").
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "args.h"
#include "commands.h"
#include "input_files.h"
#include "grasp/evaluation.h"
#include "grasp/force_closure.h"
#include "grasp/internal/error_format.h"
#include "grasp/planner.h"
#include "grasp/workspace_json.h"

namespace graspctl {
namespace {

using nlohmann::json;

constexpr const char* kEvaluateHelp =
    "usage: graspctl evaluate --input FILE|- [--mu X] [--method geometric|exact|all]\n"
    "                         [--cone-edges N] [--length L] [--threads N] [--no-quality]\n"
    "  --mu X          friction coefficient of every contact, over the file's\n"
    "  --method M      geometric (the paper's test; circular cones only), exact,\n"
    "                  or all (default): both\n"
    "  --cone-edges N  0 = exact circular cones (default), N >= 3 inscribed N-edge pyramids\n"
    "  --length L      characteristic length (m) dividing torques, 1e-06..1e+06; default: the\n"
    "                  largest contact distance from the reference point in the whole input\n"
    "  --threads N     worker threads, 1..1024 (default 1); at most one per grasp is used\n"
    "  --no-quality    verdicts only: epsilon and min_mu null\n";

Eigen::Vector3d ReadVector(const json& contact, const char* field, const std::string& what) {
  const auto it = contact.find(field);
  if (it == contact.end()) throw std::invalid_argument(what + ": missing \"" + field + "\"");
  if (!it->is_array() || it->size() != 3) {
    throw std::invalid_argument(what + ": \"" + field + "\" must be an array of 3 numbers, got " +
                                it->dump());
  }
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) {
    const json& x = (*it)[static_cast<std::size_t>(k)];
    if (!x.is_number()) {
      throw std::invalid_argument(what + ": \"" + field + "\"[" + std::to_string(k) +
                                  "] is not a number: " + grasp::internal::DescribeJson(x));
    }
    v[k] = x.get<double>();
  }
  return v;
}

// Unknown keys are errors, as in workspace and graspd configuration files: a
// mistyped "mu" would otherwise be silently replaced by the top-level one.
void CheckKeys(const json& object, std::initializer_list<const char*> known, const std::string& what) {
  for (auto it = object.begin(); it != object.end(); ++it) {
    if (std::find_if(known.begin(), known.end(), [&](const char* k) { return it.key() == k; }) != known.end()) {
      continue;
    }
    std::string list;
    for (const char* k : known) list += std::string(list.empty() ? "" : ", ") + k;
    throw std::invalid_argument(what + ": unknown key '" + it.key() + "' (known: " + list + ")");
  }
}

std::optional<double> ReadMu(const json& object, const std::string& what) {
  const auto it = object.find("mu");
  if (it == object.end()) return std::nullopt;
  if (!it->is_number()) {
    throw std::invalid_argument(what + ": \"mu\" is not a number: " + it->dump());
  }
  return it->get<double>();
}

std::vector<grasp::Grasp> ParseGrasps(const std::string& text, std::optional<double> mu_override) {
  // Duplicate keys are refused, as in workspace files: nlohmann keeps the last,
  // so {"mu": 0.2, "mu": 0.6} would run with 0.6 unnoticed.
  const json doc = grasp::internal::ParseJsonWithoutDuplicateKeys(text, "input");
  if (!doc.is_object()) throw std::invalid_argument("input must be a JSON object");
  CheckKeys(doc, {"mu", "grasps"}, "input");
  const std::optional<double> top_mu = ReadMu(doc, "input");
  const auto grasps_it = doc.find("grasps");
  if (grasps_it == doc.end() || !grasps_it->is_array()) {
    throw std::invalid_argument("input: missing \"grasps\" array");
  }
  std::vector<grasp::Grasp> grasps;
  grasps.reserve(grasps_it->size());
  for (std::size_t g = 0; g < grasps_it->size(); ++g) {
    const std::string grasp_what = "grasp " + std::to_string(g);
    const json& contacts = (*grasps_it)[g];
    if (!contacts.is_array()) {
      throw std::invalid_argument(grasp_what + ": must be an array of contacts");
    }
    if (contacts.size() < 2 || contacts.size() > static_cast<std::size_t>(grasp::kMaxContacts)) {
      throw std::invalid_argument(grasp_what + ": has " + std::to_string(contacts.size()) +
                                  " contacts; between 2 and " +
                                  std::to_string(grasp::kMaxContacts) + " are supported");
    }
    std::vector<grasp::Contact> parsed;
    for (std::size_t c = 0; c < contacts.size(); ++c) {
      const std::string what = grasp_what + ", contact " + std::to_string(c);
      const json& contact = contacts[c];
      if (!contact.is_object()) throw std::invalid_argument(what + ": must be an object");
      CheckKeys(contact, {"point", "normal", "mu"}, what);
      const Eigen::Vector3d point = ReadVector(contact, "point", what);
      const Eigen::Vector3d normal = ReadVector(contact, "normal", what);
      std::optional<double> mu = mu_override;
      if (!mu) mu = ReadMu(contact, what);
      if (!mu) mu = top_mu;
      if (!mu) {
        throw std::invalid_argument(what +
                                    ": no friction coefficient (give \"mu\" at the top level, "
                                    "per contact, or --mu)");
      }
      parsed.push_back(grasp::MakeContact(point, normal, *mu, what));
    }
    grasps.emplace_back(parsed, grasp_what);
  }
  return grasps;
}

json NullableNumber(bool valid, double value) {
  if (!valid || !std::isfinite(value)) return nullptr;
  return value;
}

}  // namespace

int RunEvaluate(Args args) {
  const ArgParser parser(args, {"input", "mu", "method", "cone-edges", "length", "threads"},
                         {"no-quality", "help"});
  if (parser.Has("help")) {
    std::cout << kEvaluateHelp;
    return 0;
  }
  const std::optional<std::string> input = parser.String("input");
  if (!input) throw UsageError{std::string("missing --input FILE|-\n") + kEvaluateHelp};

  grasp::EvaluationOptions options;
  const std::string method = parser.String("method").value_or("all");
  if (method == "geometric") {
    options.method = grasp::EvaluationMethod::kGeometric;
  } else if (method == "exact") {
    options.method = grasp::EvaluationMethod::kExact;
  } else if (method == "all") {
    options.method = grasp::EvaluationMethod::kAll;
  } else {
    throw UsageError{"option --method must be geometric, exact or all, got '" + method + "'"};
  }
  // In plan's ranges, checked before the cast to int.
  options.exact.cone_edges = ConeEdgesOption(parser);
  options.threads = ThreadsOption(parser, 1);
  options.quality = !parser.Has("no-quality");
  const std::optional<double> mu_override = parser.Double("mu");
  if (mu_override) grasp::ValidateFriction(*mu_override, "--mu");
  std::optional<double> length = parser.Double("length");
  // Without --length, L is computed; the core's "<= 0 for automatic" is not how
  // it is asked for here.
  if (length && !(*length >= grasp::kMinCharacteristicLength && *length <= grasp::kMaxCharacteristicLength)) {
    throw UsageError{"option --length must be in " + grasp::internal::FormatNumber(grasp::kMinCharacteristicLength) +
                     ".." + grasp::internal::FormatNumber(grasp::kMaxCharacteristicLength) +
                     " m (leave it out for the largest contact distance), got " +
                     grasp::internal::FormatNumber(*length)};
  }
  grasp::ValidateEvaluationOptions(options);

  const std::vector<grasp::Grasp> grasps = ParseGrasps(ReadFile(*input, "input file", /*stdin_dash=*/true), mu_override);
  if (!length) {
    // One L for the whole input, so that epsilons of different grasps compare.
    double largest = 0.0;
    for (const grasp::Grasp& g : grasps) {
      for (const grasp::Contact& c : g.contacts()) largest = std::max(largest, c.p_OC.norm());
    }
    length = largest > 0.0 ? largest : 1.0;
  }
  options.exact.characteristic_length = *length;
  // At most one thread per grasp does work: the summary reports those used,
  // and no solver is built for an idle one.
  options.threads = std::max(1, std::min(options.threads, static_cast<int>(grasps.size())));

  grasp::EvaluationTimings timings;
  const std::vector<grasp::GraspEvaluation> results =
      grasp::EvaluateGrasps(grasps, options, &timings);

  json out_grasps = json::array();
  std::int64_t antipodal = 0, geometric = 0, force_closure = 0;
  for (const grasp::GraspEvaluation& r : results) {
    json g;
    if (r.geometric_evaluated) {
      g["coplanar"] = r.geometric.coplanar;
      g["antipodal"] = r.geometric.antipodal;
      g["geometric"] = r.geometric.force_closure;
      g["rejected_by"] = r.geometric.force_closure ? json(nullptr)
                                                   : json(r.geometric.RejectedByName());
      antipodal += r.geometric.antipodal ? 1 : 0;
      geometric += r.geometric.force_closure ? 1 : 0;
    } else {
      g["coplanar"] = nullptr;
      g["antipodal"] = nullptr;
      g["geometric"] = nullptr;
      g["rejected_by"] = nullptr;
    }
    if (r.exact_evaluated) {
      g["force_closure"] = r.force_closure;
      force_closure += r.force_closure ? 1 : 0;
    } else {
      g["force_closure"] = nullptr;
    }
    g["epsilon"] = NullableNumber(r.quality_evaluated, r.quality.epsilon);
    g["min_mu"] = NullableNumber(r.quality_evaluated, r.quality.min_mu);
    out_grasps.push_back(std::move(g));
  }
  const bool geometric_run = options.method != grasp::EvaluationMethod::kExact;
  const bool exact_run = options.method != grasp::EvaluationMethod::kGeometric;
  json summary = {
      {"grasps", results.size()},
      {"antipodal", geometric_run ? json(antipodal) : json(nullptr)},
      {"geometric", geometric_run ? json(geometric) : json(nullptr)},
      {"force_closure", exact_run ? json(force_closure) : json(nullptr)},
      {"classify_ns", timings.classify_ns},
      {"quality_ns", options.quality ? json(timings.quality_ns) : json(nullptr)},
      {"cone_edges", options.exact.cone_edges},
      {"characteristic_length", *length},
      {"threads", options.threads},
  };
  const json out = {{"grasps", std::move(out_grasps)}, {"summary", std::move(summary)}};
  std::cout << grasp::internal::DumpJson(out) << "\n";
  return 0;
}

}  // namespace graspctl
