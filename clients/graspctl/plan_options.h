#pragma once
// What the two forms of `graspctl plan` (--local in-process, and on graspd)
// share and what each alone takes, so that an option of the other form is
// named as such rather than as unknown.

#include <cstdint>
#include <map>
#include <string>

namespace graspctl {

/// plan --local's sets with only a time budget: as many as graspd's default limit
/// (a budget alone used to draw without bound, ~120 bytes kept per set drawn).
inline constexpr std::int64_t kTimeOnlySets = 1000000;
/// The most sets plan --local draws (about 12 GB of found sets at worst).
inline constexpr std::int64_t kMaxLocalSets = 100000000;

/// Options of plan on graspd that plan --local refuses, each with why (the
/// ArgParser "elsewhere" map).
inline const std::map<std::string, std::string>& OnlineOnlyPlanOptions() {
  static const std::map<std::string, std::string> options = [] {
    const std::string why = "does not apply with --local: --local plans in this process, without graspd "
                            "(drop --local to plan on graspd)";
    return std::map<std::string, std::string>{
        {"domain", why}, {"deadline-ms", why}, {"timeout-ms", why}, {"wait-through-restart", why}};
  }();
  return options;
}

/// Options of plan --local that plan on graspd refuses, each with why.
inline const std::map<std::string, std::string>& LocalOnlyPlanOptions() {
  static const std::map<std::string, std::string> options = {
      {"scale",
       "applies only with --local: graspd's objects are loaded already (give a mesh's unit when loading "
       "it: graspctl load --unit)"},
      {"samples",
       "applies only with --local: graspd samples an object when it loads it (graspctl load --samples)"},
      {"sample-seed",
       "applies only with --local: graspd samples an object when it loads it (graspctl load --sample-seed)"},
  };
  return options;
}

}  // namespace graspctl
