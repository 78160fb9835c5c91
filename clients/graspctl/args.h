#pragma once
// A small option parser for graspctl's verbs: "--name value", "--name=value" and
// bare flags. Unknown options and missing or malformed values are UsageErrors
// that name the option.

#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "commands.h"

namespace graspctl {

class ArgParser {
 public:
  /// `valued` are options that take a value, `flags` those that do not.
  ArgParser(Args args, const std::set<std::string>& valued, const std::set<std::string>& flags);

  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  std::optional<std::string> String(const std::string& name) const;
  std::optional<double> Double(const std::string& name) const;
  std::optional<std::int64_t> Int(const std::string& name) const;
  /// Every value given for a repeatable option, in order.
  std::vector<std::string> All(const std::string& name) const;

 private:
  std::multimap<std::string, std::string> values_;
};

}  // namespace graspctl
