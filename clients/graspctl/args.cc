#include "args.h"

#include "grasp/force_closure.h"
#include "grasp/planner.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>

namespace graspctl {

ArgParser::ArgParser(Args args, const std::set<std::string>& valued,
                     const std::set<std::string>& flags,
                     const std::map<std::string, std::string>& elsewhere) {
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string name = args[i];
    if (name.rfind("--", 0) != 0) throw UsageError{"unexpected argument '" + name + "'"};
    std::optional<std::string> value;
    if (const std::size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const std::string key = name.substr(2);
    // A script that appends an override would otherwise get the first value.
    if (values_.count(key) > 0 && (flags.count(key) > 0 || valued.count(key) > 0)) {
      throw UsageError{"option " + name + " is given twice"};
    }
    if (flags.count(key) > 0) {
      if (value) throw UsageError{"option " + name + " takes no value"};
      values_.emplace(key, "");
    } else if (valued.count(key) > 0) {
      if (!value) {
        if (i + 1 >= args.size()) throw UsageError{"option " + name + " needs a value"};
        value = args[++i];
      }
      values_.emplace(key, *value);
    } else if (const auto it = elsewhere.find(key); it != elsewhere.end()) {
      throw UsageError{"option " + name + " " + it->second};
    } else {
      throw UsageError{"unknown option " + name};
    }
  }
}

std::optional<std::string> ArgParser::String(const std::string& name) const {
  const auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

std::optional<double> ArgParser::Double(const std::string& name) const {
  const std::optional<std::string> text = String(name);
  if (!text) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(text->c_str(), &end);
  if (text->empty() || *end != '\0' || errno == ERANGE || !std::isfinite(value)) {
    throw UsageError{"option --" + name + " needs a finite number, got '" + *text + "'"};
  }
  return value;
}

std::optional<std::int64_t> ArgParser::Int(const std::string& name) const {
  const std::optional<std::string> text = String(name);
  if (!text) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const long long value = std::strtoll(text->c_str(), &end, 10);
  if (text->empty() || *end != '\0' || errno == ERANGE) {
    throw UsageError{"option --" + name + " needs an integer, got '" + *text + "'"};
  }
  return value;
}

int ConeEdgesOption(const ArgParser& parser) {
  const std::int64_t edges = parser.Int("cone-edges").value_or(0);
  if (edges != 0 && (edges < 3 || edges > grasp::kMaxConeEdges)) {
    throw UsageError{"option --cone-edges must be 0 or in 3.." + std::to_string(grasp::kMaxConeEdges) + ", got " +
                     std::to_string(edges)};
  }
  return static_cast<int>(edges);
}

int ThreadsOption(const ArgParser& parser, int fallback) {
  const std::optional<std::int64_t> threads = parser.Int("threads");
  if (!threads) return fallback;
  if (*threads < 1 || *threads > grasp::kMaxPlanThreads) {
    throw UsageError{"option --threads must be in 1.." + std::to_string(grasp::kMaxPlanThreads) + ", got " +
                     std::to_string(*threads)};
  }
  return static_cast<int>(*threads);
}

}  // namespace graspctl
