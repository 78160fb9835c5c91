#pragma once
// A small option parser for graspctl's verbs: "--name value", "--name=value" and
// bare flags. Unknown options and missing or malformed values are UsageErrors
// that name the option; an option of another form of the verb (plan --local and
// plan on graspd) is a UsageError saying where it applies.

#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"

namespace graspctl {

class ArgParser {
 public:
  /// `valued` are options that take a value, `flags` those that do not.
  /// `elsewhere` maps options (without "--") that this form of the verb does not
  /// take to why: "option --NAME WHY" is the UsageError for them.
  ArgParser(Args args, const std::set<std::string>& valued, const std::set<std::string>& flags,
            const std::map<std::string, std::string>& elsewhere = {});

  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  std::optional<std::string> String(const std::string& name) const;
  std::optional<double> Double(const std::string& name) const;
  std::optional<std::int64_t> Int(const std::string& name) const;
 private:
  std::map<std::string, std::string> values_;  // each option at most once
};

/// The value of option `name` parsed by `parse` (e.g. grasp::ParseMethod), whose
/// std::invalid_argument gets "option --NAME: " in front: the core's messages
/// name the value, not the option it came from.
template <typename Parse>
auto ParseOption(const ArgParser& parser, const std::string& name, Parse parse)
    -> std::optional<decltype(parse(std::string()))> {
  const std::optional<std::string> text = parser.String(name);
  if (!text) return std::nullopt;
  try {
    return parse(*text);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("option --" + name + ": " + e.what());
  }
}

/// --cone-edges, checked before it is narrowed to int (4294967299 once became 3):
/// 0 (exact cones) or 3..grasp::kMaxConeEdges; 0 when absent.
int ConeEdgesOption(const ArgParser& parser);

/// --threads, checked before it is narrowed to int: 1..grasp::kMaxPlanThreads;
/// `fallback` when absent.
int ThreadsOption(const ArgParser& parser, int fallback);

}  // namespace graspctl
