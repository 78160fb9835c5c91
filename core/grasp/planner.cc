#include "grasp/planner.h"
#include "grasp/internal/error_format.h"
#include "grasp/internal/run_workers.h"
#include "grasp/text_escape.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <new>
#include <numbers>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace grasp {
namespace {

using Clock = std::chrono::steady_clock;

// Share of a time budget that the search and the ranking's first bounds (one
// per set found, in proportion to them) may use together; the rest is left for
// the best-first ranking, whose descents also grow with the sets found. The
// search alone used to take half: the first bounds of what it found then spent
// the other half, and the ranking, out of time, took the top_k of the crude
// first bounds, so a larger budget gave worse grasps (epsilon 0.13 at 100 ms
// against 0.20 unbudgeted). Measured on the paper's two cases (bench_plan): at
// 0.6 the sphere's ranking still ran out of time at every budget; at 0.3 both
// do at least as well as 10,000 sets from 100 ms on and end within the budget;
// at 0.15 they draw too few sets.
constexpr double kSearchAndBoundsShareOfBudget = 0.3;
// Share of a hard limit after which the ranking stops; min_mu of the kept
// grasps gets the rest (a 10 ms deadline left none for 64 before). It also
// stops once what is left would not cover this much per grasp evaluated (a
// min_mu with exact cones: 60-150 us measured here).
constexpr double kRankShareOfLimit = 0.9;
// Share of a hard limit after which the ranking evaluates rather than refines
// (as once a time budget is spent), leaving it the time up to kRankShareOfLimit.
constexpr double kEvaluateShareOfLimit = 0.6;
constexpr double kMinMuReserveMs = 0.2;
// Hard limits from this on (a year) are none.
constexpr double kLongestLimitMs = 3.2e10;
// The search times the first bound of one found set in this many (on its own
// thread, a ~1/64 overhead) to estimate what the first-bounds pass will cost:
// per found set it is 2x (the cylinder) to 7x (the paper's sphere, whose
// search is cheap) the search's time per drawn set, so no fixed ratio serves.
constexpr std::int64_t kBoundSamplePeriod = 64;
// Until a first bound has been timed: this many times the search's time per set.
constexpr double kBoundCostPerDrawnSetCost = 2.5;

// Sets per work item. Workers claim items in order and check the clock between
// items, so this is also the period of the time-budget check.
constexpr std::int64_t kChunkSets = 256;
// Fewer sets per thread than this run faster on fewer threads (measured: 1,000
// sets on the cylinder take 3.0 ms on one thread, 6.8 ms on two).
constexpr std::int64_t kMinSetsPerThread = 2048;
// Sets between two looks at PlanRequest::cancel in the ranking's per-set passes.
constexpr std::size_t kCancelCheckPeriod = 256;
// Rotation of X_PO: |R^T R - I| and |det R - 1| allowed (a unit quaternion
// converted in double is far inside this).
constexpr double kRotationTolerance = 1e-6;
// Epsilons closer than this are ties, broken by min_mu.
constexpr double kEpsilonTie = 1e-9;
// A cone is "on one side" of a functional only with this margin (in cosine), so
// rounding never rejects a grasp that is force closure.
constexpr double kOneSidedMargin = 1e-12;
// Projected subgradient descent of the support function for the epsilon upper
// bound: initial step, the cap of steps per start and the number of starts
// (~40 ns a step for four contacts), tuned on the paper's two cases by
// instruction counts. Every set starts with the axes' bound (no steps); a set's
// turn in the ranking refines its bound until it is below this fraction of the
// next set's (or below the epsilon it would have to beat), so most sets take far
// fewer steps than the cap. (0.85 rather than 0.9: -12 % on a three-finger hand
// with small regions and approach cones, within 3 % on the paper's cases.)
constexpr double kUpperBoundStep = 1.0;
constexpr int kBoundIterations = 120;
constexpr int kBoundStarts = 5;
constexpr double kRefineBelowNext = 0.85;
constexpr double kPolyakFactor = 2.0;
// A set not yet given the exact test gets it once its descent has taken this
// many steps (about a verdict's cost) without proving it open: an open set whose
// circular-cone bound stays positive (common with linearised cones) would
// otherwise descend through all its starts before its verdict.
constexpr int kVerifyAfterSteps = 48;
// ... but at once, with no steps, once the exact tests of the ranking have found
// more than this many open sets and twice as many open as closed ones: where
// most sets are open, steps are wasted on them.
constexpr int kOpenVerdictsBeforeTestingAtOnce = 16;
constexpr std::array<const char*, kMaxFingers> kDefaultFingerNames = {"thumb", "index", "middle",
                                                                       "ring", "little"};

// Work items covering max_sets sets (written so that max_sets near INT64_MAX,
// "no budget of sets", does not overflow).
std::int64_t ChunkCount(std::int64_t max_sets) {
  return max_sets / kChunkSets + (max_sets % kChunkSets != 0 ? 1 : 0);
}

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

using internal::FormatVector;
using internal::FormatNumber;
using internal::RunWorkers;

// Degrees from radians for messages: 6 digits, so that the 30 deg a user wrote
// does not come back as 29.999999999999996.
std::string FormatDegrees(double radians) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", radians * 180.0 / std::numbers::pi);
  return text;
}

std::string FingerWhat(const FingerRegion& region, std::size_t index) {
  return "finger " + std::to_string(index) + " '" + EscapeName(region.finger) + "'";
}

// SplitMix64 (Steele, Lea & Flood 2014): a tiny counter-based generator whose
// state can be derived from (seed, set index) directly, which makes every set
// independent of which worker draws it.
std::uint64_t SplitMix64(std::uint64_t* state) {
  std::uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

void CheckFields(const PlanRequest& request) {
  ValidateFriction(request.mu, "plan request");
  const int count = static_cast<int>(request.fingers.size());
  if (count < kMinFingers || count > kMaxFingers) {
    throw std::invalid_argument("plan request: fingers: " + std::to_string(count) +
                                " given; " + std::to_string(kMinFingers) + " to " +
                                std::to_string(kMaxFingers) + " are supported (thumb first)");
  }
  if (request.method == Method::kGeometric && count < 4) {
    throw std::invalid_argument("plan request: method geometric needs 4 or 5 fingers (the "
                                "paper's test is for four contacts); " +
                                std::to_string(count) + " given");
  }
  for (std::size_t i = 0; i < request.fingers.size(); ++i) {
    const FingerRegion& region = request.fingers[i];
    const std::string what = "plan request: " + FingerWhat(region, i);
    if (region.finger.empty()) {
      throw std::invalid_argument("plan request: finger " + std::to_string(i) +
                                  ": name is empty");
    }
    // Printed in tables and messages, and sent over DDS: the names' rule.
    CheckReadableName(region.finger, kMaxFingerNameBytes, "plan request: finger " + std::to_string(i) + " name");
    for (std::size_t j = 0; j < i; ++j) {
      if (request.fingers[j].finger == region.finger) {
        throw std::invalid_argument(what + ": name is also used by finger " + std::to_string(j));
      }
    }
    switch (region.shape) {
      case FingerRegion::Shape::kAnywhere:
        break;
      case FingerRegion::Shape::kBox:
        if (!region.box_min_P.allFinite() || !region.box_max_P.allFinite()) {
          throw std::invalid_argument(what + ": box min " + FormatVector(region.box_min_P) +
                                      " / max " + FormatVector(region.box_max_P) +
                                      " has a NaN or infinite coordinate");
        }
        if ((region.box_min_P.array() > region.box_max_P.array()).any()) {
          throw std::invalid_argument(what + ": box min " + FormatVector(region.box_min_P) +
                                      " exceeds max " + FormatVector(region.box_max_P));
        }
        break;
      case FingerRegion::Shape::kSphere:
        if (!region.center_P.allFinite()) {
          throw std::invalid_argument(what + ": sphere center " + FormatVector(region.center_P) +
                                      " has a NaN or infinite coordinate");
        }
        if (!std::isfinite(region.radius) || !(region.radius > 0.0)) {
          throw std::invalid_argument(what + ": sphere radius " + FormatNumber(region.radius) +
                                      " is not finite and > 0");
        }
        // Beyond, squared distances overflow and every sample would be "inside".
        if (region.center_P.cwiseAbs().maxCoeff() > kMaxCoordinate || region.radius > kMaxCoordinate) {
          throw std::invalid_argument(what + ": sphere center " + FormatVector(region.center_P) + " / radius " +
                                      FormatNumber(region.radius) + " has a value beyond " +
                                      FormatNumber(kMaxCoordinate) + " m");
        }
        break;
      default:
        throw std::invalid_argument(what + ": unknown region shape " +
                                    std::to_string(static_cast<int>(region.shape)));
    }
    if (region.has_approach) {
      // Any finite non-zero direction, however long or short, has a unit
      // direction (internal::UnitDirection).
      if (!region.approach_P.allFinite() || !(region.approach_P.cwiseAbs().maxCoeff() > 0.0)) {
        throw std::invalid_argument(what + ": approach direction " +
                                    FormatVector(region.approach_P) +
                                    " is not a finite non-zero vector");
      }
      if (!std::isfinite(region.approach_angle) || region.approach_angle < 0.0 ||
          region.approach_angle > std::numbers::pi) {
        throw std::invalid_argument(what + ": approach angle " + FormatNumber(region.approach_angle) +
                                    " rad is not in [0, pi]");
      }
    }
  }
  if (request.max_sets < 1) {
    throw std::invalid_argument("plan request: max_sets " + std::to_string(request.max_sets) +
                                " must be >= 1");
  }
  if (std::isnan(request.time_budget_ms)) {
    throw std::invalid_argument("plan request: time_budget_ms is NaN (use <= 0 for no limit)");
  }
  if (std::isnan(request.hard_limit_ms)) {
    throw std::invalid_argument("plan request: hard_limit_ms is NaN (use <= 0 for no limit)");
  }
  if (request.top_k < 1) {
    throw std::invalid_argument("plan request: top_k " + std::to_string(request.top_k) +
                                " must be >= 1");
  }
  if (request.threads < 1 || request.threads > kMaxPlanThreads) {
    throw std::invalid_argument("plan request: threads " + std::to_string(request.threads) +
                                " must be in 1.." + std::to_string(kMaxPlanThreads));
  }
  ValidatePlanningPose(request.X_PO);
  ValidateForceClosureOptions(request.exact);
  ValidateGeometricOptions(request.geometric);
  // The paper's yes is a statement about circular cones; the inscribed pyramids
  // of a linearised model are smaller, so it says nothing of them.
  if (request.method == Method::kGeometric && request.exact.cone_edges != 0) {
    throw std::invalid_argument("plan request: method geometric decides with circular friction cones; exact.cone_edges " +
                                std::to_string(request.exact.cone_edges) +
                                " (linearised cones) needs method exact, which tests every set with them");
  }
}

// One finger's candidates: the object's samples inside its region, or all of
// them without a list (an unconstrained finger, the common case: writing out
// every index cost more than a small search).
struct FingerCandidates {
  bool all{false};
  std::size_t sample_count{0};        // used iff all
  std::vector<std::int32_t> indices;  // used iff !all
  std::size_t size() const { return all ? sample_count : indices.size(); }
  bool empty() const { return size() == 0; }
  std::int32_t operator[](std::size_t i) const {
    return all ? static_cast<std::int32_t>(i) : indices[i];
  }
};

// A region's test with its approach axis and cosine computed once: they cost
// more than the rest of the test, which runs for every sample and finger (a
// workspace of four approach cones spent 2.5-7 ms on 20,000 samples).
class RegionTest {
 public:
  explicit RegionTest(const FingerRegion& region)
      : region_(region),
        u_P_(region.has_approach ? internal::UnitDirection(region.approach_P) : Eigen::Vector3d::UnitZ()),
        cos_angle_(std::cos(region.approach_angle)) {}

  bool Contains(const Eigen::Vector3d& p_P, const Eigen::Vector3d& n_P) const {
    switch (region_.shape) {
      case FingerRegion::Shape::kAnywhere:
        break;
      case FingerRegion::Shape::kBox:
        if ((p_P.array() < region_.box_min_P.array()).any() || (p_P.array() > region_.box_max_P.array()).any()) {
          return false;
        }
        break;
      case FingerRegion::Shape::kSphere:
        if ((p_P - region_.center_P).squaredNorm() > region_.radius * region_.radius) return false;
        break;
    }
    return !region_.has_approach || !(n_P.dot(u_P_) < cos_angle_);
  }

 private:
  const FingerRegion& region_;
  Eigen::Vector3d u_P_;
  double cos_angle_;
};

// Per finger, the object's samples inside its region.
std::vector<FingerCandidates> BuildCandidates(const ObjectModel& object, const PlanRequest& request) {
  const std::vector<SurfaceSample>& samples = object.samples();
  const Eigen::Matrix3d R_PO = request.X_PO.linear();
  const Eigen::Vector3d p_PO = request.X_PO.translation();
  std::vector<FingerCandidates> candidates(request.fingers.size());
  std::vector<std::size_t> tested;
  std::vector<RegionTest> tests;  // of the `tested` fingers
  for (std::size_t f = 0; f < request.fingers.size(); ++f) {
    const FingerRegion& region = request.fingers[f];
    if (region.shape == FingerRegion::Shape::kAnywhere && !region.has_approach) {
      candidates[f].all = true;
      candidates[f].sample_count = samples.size();
    } else {
      candidates[f].indices.reserve(samples.size());
      tested.push_back(f);
      tests.emplace_back(region);
    }
  }
  if (!tested.empty()) {
    for (std::size_t s = 0; s < samples.size(); ++s) {
      const Eigen::Vector3d p_PS = R_PO * samples[s].p_OS + p_PO;
      const Eigen::Vector3d n_P = R_PO * samples[s].n_O;
      for (std::size_t t = 0; t < tested.size(); ++t) {
        if (tests[t].Contains(p_PS, n_P)) candidates[tested[t]].indices.push_back(static_cast<std::int32_t>(s));
      }
    }
  }
  for (std::size_t f = 0; f < request.fingers.size(); ++f) {
    if (candidates[f].empty()) {
      std::string why;
      const FingerRegion& region = request.fingers[f];
      if (region.has_approach) {
        // Tell a region that misses the object from an approach cone that
        // excludes every normal in it (error path only: a second pass is fine).
        FingerRegion shape_only = region;
        shape_only.has_approach = false;
        std::size_t inside = 0;
        for (const SurfaceSample& sample : samples) {
          if (RegionContains(shape_only, R_PO * sample.p_OS + p_PO, R_PO * sample.n_O)) ++inside;
        }
        if (inside > 0) {
          why = "; " + std::to_string(inside) + " lie in its " +
                (region.shape == FingerRegion::Shape::kAnywhere ? std::string("region")
                 : region.shape == FingerRegion::Shape::kBox   ? std::string("box")
                                                               : std::string("sphere")) +
                " but none has its inward normal within " + FormatDegrees(region.approach_angle) +
                " deg of the approach direction";
        }
      }
      throw std::invalid_argument("plan request: finger '" + EscapeName(region.finger) +
                                  "' region contains no surface sample (of " +
                                  std::to_string(samples.size()) + ")" + why);
    }
  }
  return candidates;
}

// Contacts made from the object's samples on the fly (about the centroid, with
// the request's mu): cheaper than a per-plan table of every sample's contact,
// whose first touch of ~1 MB cost more than the whole candidate stage.
// Samples are valid by ObjectModel's contract (unit inward normals).
struct ContactSource {
  const std::vector<SurfaceSample>* samples{nullptr};
  Eigen::Vector3d p_OCentroid{Eigen::Vector3d::Zero()};
  double mu{0.5};
  void Fill(std::int32_t s, Contact* c) const {
    const SurfaceSample& sample = (*samples)[static_cast<std::size_t>(s)];
    c->p_OC = sample.p_OS - p_OCentroid;
    c->n_O = sample.n_O;
    c->mu = mu;
  }
};

// A set found by the search that is force closure, or may be: the exact test of
// the sets that pass the cheap rejections waits until the ranking needs it.
struct Found {
  std::int64_t set{0};
  std::array<std::int32_t, kMaxFingers> sample{};
  double upper{std::numeric_limits<double>::infinity()};  // upper bound of epsilon
  double epsilon{-1.0};  // computed lazily, only for grasps that may rank
  double min_mu{std::numeric_limits<double>::quiet_NaN()};
  bool geometric{false};
  // What is known of its closure. kOpenByBound: the epsilon bound went negative
  // (a wrench direction no contact can push along); kOpen: the exact test said no.
  enum class Verdict : std::uint8_t { kClosed, kUnknown, kOpen, kOpenByBound } verdict{Verdict::kClosed};
  // How far the ranking has got with it: the bound's descent can go on, is
  // spent, or the bound is from an epsilon search that stopped below a target.
  // kUnbounded: cancel or the time budget came before its first bound; not ranked.
  enum class Stage : std::uint8_t { kDescending, kDescended, kProvedBelow, kUnbounded } stage{Stage::kDescending};
  // (The descent behind `upper` lives in the ranking's own array: the search's
  // outputs hold every set that passes the cheap rejections, so they stay small.)
};

struct Counts {
  std::int64_t sets{0}, cheap_rejected{0}, coplanar{0}, antipodal{0}, geometric{0}, exact{0};
  void Add(const Counts& o) {
    sets += o.sets;
    cheap_rejected += o.cheap_rejected;
    coplanar += o.coplanar;
    antipodal += o.antipodal;
    geometric += o.geometric;
    exact += o.exact;
  }
};

// The four-contact subsets of five fingers that contain the thumb.
constexpr std::array<std::array<int, 4>, 4> kThumbSubsets = {
    {{0, 1, 2, 3}, {0, 1, 2, 4}, {0, 1, 3, 4}, {0, 2, 3, 4}}};

// How the search turns a set index into one sample per finger. When the
// regions allow at most max_sets distinct sets (small regions, a finger pinned to
// one sample), drawing max_sets of them at random would mostly draw the same
// sets again (a million copies of the only one); each is then drawn once, in an
// order that the seed scrambles: set s is the mixed-radix number
// (s * multiplier + offset) mod total, one digit per finger, a bijection of
// [0, total) as the multiplier is coprime to total. Both come from the seed; the
// multiplier lies in the middle half of [0, total), so that consecutive sets land
// far apart (a cut search then still spreads over the regions).
struct SetOrder {
  bool exhaustive{false};
  std::int64_t total{0};  // sets to draw: max_sets, or every distinct set
  std::uint64_t multiplier{1}, offset{0};
};

SetOrder MakeSetOrder(const std::vector<FingerCandidates>& candidates, std::int64_t max_sets,
                      std::uint64_t seed_base) {
  SetOrder order;
  order.total = max_sets;
  // Above 2^32 (hours of search) they are drawn at random whatever max_sets says,
  // which keeps the index arithmetic in 64 bits.
  const std::int64_t limit = std::min<std::int64_t>(max_sets, std::int64_t{1} << 32);
  std::int64_t distinct = 1;
  for (const FingerCandidates& list : candidates) {
    const std::int64_t size = static_cast<std::int64_t>(list.size());
    if (distinct > limit / size) return order;  // more than max_sets: drawn at random
    distinct *= size;
  }
  order.exhaustive = true;
  order.total = distinct;
  const std::uint64_t total = static_cast<std::uint64_t>(distinct);
  std::uint64_t state = seed_base;
  std::uint64_t multiplier = total / 4 + SplitMix64(&state) % (total / 2 + 1);
  // Coprime to total: below 2^32 one lies within a few dozen steps (Jacobsthal).
  while (std::gcd(multiplier, total) != 1) multiplier = multiplier + 1 < total ? multiplier + 1 : 1;
  order.multiplier = multiplier;
  order.offset = SplitMix64(&state) % total;
  return order;
}

// Everything a worker needs, read-only and shared.
struct SearchInput {
  const PlanRequest* request{nullptr};
  const std::vector<FingerCandidates>* candidates{nullptr};
  SetOrder order;
  ContactSource contacts;
  std::uint64_t seed_base{0};
  Clock::time_point start;         // of Plan()
  Clock::time_point search_start;  // of the search (after the set-up)
  // Fingers closer than this (squared, in metres^2) are one contact.
  double min_separation2{0.0};
  double length{1.0};  // L of the exact test and its bounds, metres
};

// Sets drawn and found by all workers so far, and the first bounds timed (for
// the time-budget estimate).
struct SearchProgress {
  std::atomic<std::int64_t> drawn{0};
  std::atomic<std::int64_t> found{0};
  internal::BoundCostEstimate bound_cost;
  int threads{1};  // of the search, and so of the first-bounds pass
};

// The budget the search paces itself to: the smaller of the soft budget and the
// hard limit that are set; 0 when neither is.
double PacingBudgetMs(const PlanRequest& request) {
  const double soft = request.time_budget_ms > 0.0 ? request.time_budget_ms : 0.0;
  const double hard = request.hard_limit_ms > 0.0 ? request.hard_limit_ms : 0.0;
  if (soft > 0.0 && hard > 0.0) return std::min(soft, hard);
  return soft > 0.0 ? soft : hard;
}

// Whether the search should stop drawing: the time since Plan() started plus
// the estimated first bounds of what it found (at the search's own pace, from
// search_start: the set-up before it is no measure of it) reach the share of
// the budget.
bool SearchBudgetSpent(double budget_ms, Clock::time_point start, Clock::time_point search_start,
                       const SearchProgress& progress) {
  const double elapsed_ms = MsSince(start);
  const std::int64_t drawn = progress.drawn.load(std::memory_order_relaxed);
  const std::int64_t found = progress.found.load(std::memory_order_relaxed);
  double bounds_ms = 0.0;
  if (progress.bound_cost.count() > 0) {
    const double per_bound_ms = 1e-6 * progress.bound_cost.mean_ns();
    bounds_ms = per_bound_ms * static_cast<double>(found) / progress.threads;
  } else if (drawn > 0) {
    bounds_ms = kBoundCostPerDrawnSetCost * MsSince(search_start) * static_cast<double>(found) / static_cast<double>(drawn);
  }
  return elapsed_ms + bounds_ms >= kSearchAndBoundsShareOfBudget * budget_ms;
}

// Whether the paper's yes decides a set: it proves closure under circular cones,
// not under a linearised model's inscribed pyramids.
bool PaperDecides(const PlanRequest& request) { return request.exact.cone_edges == 0; }

// Two fingers within sqrt(min_separation2) of each other.
bool HasCoincidentFingers(const Grasp& grasp, double min_separation2) {
  for (int i = 0; i < grasp.size(); ++i) {
    for (int j = i + 1; j < grasp.size(); ++j) {
      if ((grasp[i].p_OC - grasp[j].p_OC).squaredNorm() < min_separation2) return true;
    }
  }
  return false;
}

// A cache line each: workers update their counts for every set drawn.
struct alignas(64) WorkerOutput {
  Counts counts;
  std::vector<Found> found;
};

void SearchWorker(const SearchInput& in, ForceClosureSolver* solver,
                  std::atomic<std::int64_t>* next_chunk, SearchProgress* progress,
                  std::atomic<bool>* stop, WorkerOutput* out) {
  const PlanRequest& request = *in.request;
  const int n = static_cast<int>(request.fingers.size());
  const ContactSource& contacts = in.contacts;
  const auto& candidates = *in.candidates;
  const bool exact = request.method == Method::kExact;
  const bool paper_decides = PaperDecides(request);
  const double budget_ms = PacingBudgetMs(request);
  const bool has_time_budget = budget_ms > 0.0;

  // Grasps are built once and overwritten in place: the Grasp constructor
  // validates and formats messages, which would allocate per set.
  std::array<Contact, kMaxFingers> init{};
  for (int f = 0; f < n; ++f) {
    contacts.Fill(candidates[static_cast<std::size_t>(f)][0], &init[static_cast<std::size_t>(f)]);
  }
  Grasp grasp(std::span<const Contact>(init.data(), static_cast<std::size_t>(n)));
  Grasp four(std::span<const Contact>(init.data(), 4));
  std::array<std::int32_t, kMaxFingers> pick{};

  const SetOrder& order = in.order;
  out->found.reserve(static_cast<std::size_t>(std::min<std::int64_t>(order.total, 4096)));
  Counts& counts = out->counts;
  for (;;) {
    if (stop->load(std::memory_order_relaxed)) break;
    if (request.cancel != nullptr && request.cancel->load(std::memory_order_relaxed)) {
      stop->store(true, std::memory_order_relaxed);
      break;
    }
    // The first work item is drawn whatever the budget, so that a budget too
    // small for the set-up still searches something.
    if (has_time_budget && next_chunk->load(std::memory_order_relaxed) > 0 &&
        SearchBudgetSpent(budget_ms, in.start, in.search_start, *progress)) {
      stop->store(true, std::memory_order_relaxed);
      break;
    }
    const std::int64_t chunk = next_chunk->fetch_add(1, std::memory_order_relaxed);
    if (chunk >= ChunkCount(order.total)) break;
    const std::int64_t begin = chunk * kChunkSets;
    const std::int64_t end = std::min(begin + kChunkSets, order.total);
    const std::size_t found_before = out->found.size();
    for (std::int64_t s = begin; s < end; ++s) {
      // Exhaustive: the digits of set s. No overflow: s, multiplier and offset
      // are below total <= 2^32. Else the generator's state for set s.
      std::uint64_t digits = 0, state = 0;
      if (order.exhaustive) {
        digits = (static_cast<std::uint64_t>(s) * order.multiplier + order.offset) % static_cast<std::uint64_t>(order.total);
      } else {
        state = in.seed_base ^ (static_cast<std::uint64_t>(s) * 0xD1B54A32D192ED03ULL);
      }
      for (int f = 0; f < n; ++f) {
        const FingerCandidates& list = candidates[static_cast<std::size_t>(f)];
        std::size_t index;
        if (order.exhaustive) {
          index = static_cast<std::size_t>(digits % list.size());
          digits /= list.size();
        } else {
          index = static_cast<std::size_t>(SplitMix64(&state) % list.size());
        }
        const std::int32_t sample = list[index];
        pick[static_cast<std::size_t>(f)] = sample;
        contacts.Fill(sample, &grasp[f]);
      }
      ++counts.sets;
      // The paper's test runs first (it is the cheaper one), so the coplanar and
      // antipodal counts are the same whichever method is asked for.
      bool geometric = false;
      if (n == 4) {
        const GeometricResult r = CalcGeometricForceClosure(grasp, request.geometric);
        counts.coplanar += r.coplanar ? 1 : 0;
        counts.antipodal += r.antipodal ? 1 : 0;
        geometric = r.force_closure;
      } else if (n == 5) {
        bool all_coplanar = true, any_antipodal = false;
        for (const std::array<int, 4>& subset : kThumbSubsets) {
          for (int k = 0; k < 4; ++k) four[k] = grasp[subset[static_cast<std::size_t>(k)]];
          const GeometricResult r = CalcGeometricForceClosure(four, request.geometric);
          all_coplanar = all_coplanar && r.coplanar;
          any_antipodal = any_antipodal || r.antipodal;
          if (r.force_closure) {
            geometric = true;
            break;
          }
        }
        // A subset accepted early leaves the rest untested; only count coplanar
        // when every subset was seen to be coplanar.
        counts.coplanar += (all_coplanar && !geometric) ? 1 : 0;
        counts.antipodal += any_antipodal ? 1 : 0;
      }
      // Two fingers on one spot are not an n-finger grasp (overlapping regions
      // can draw it): rejected whatever the tests say (after the paper's test's
      // counts, which stay its Table 1 columns).
      if (HasCoincidentFingers(grasp, in.min_separation2)) {
        ++counts.cheap_rejected;
        continue;
      }
      // The paper's yes proves closure under circular cones only: with linearised
      // ones (pyramids inside them) the set goes on to the exact test as the rest.
      counts.geometric += geometric ? 1 : 0;
      bool closure = geometric && paper_decides;
      Found::Verdict verdict = Found::Verdict::kClosed;
      if (!closure && exact) {
        if (internal::IsCheaplyNotForceClosure(grasp)) {
          ++counts.cheap_rejected;
          continue;
        }
        if (request.classify_all) {
          closure = solver->CalcForceClosure(grasp);
          counts.exact += closure ? 1 : 0;
        } else {
          closure = true;  // may be: the ranking decides, if the set can rank
          verdict = Found::Verdict::kUnknown;
        }
      }
      if (!closure) continue;
      Found found;
      found.set = s;
      found.sample = pick;
      found.geometric = geometric;
      found.verdict = verdict;
      out->found.push_back(found);
      if (has_time_budget && out->found.size() % kBoundSamplePeriod == 1) {
        // Time one first bound, as the ranking's first pass will compute it.
        const Clock::time_point bound_start = Clock::now();
        internal::UpperBoundSearch bound;
        internal::StartEpsilonUpperBound(grasp, in.length, kBoundStarts, &bound);
        progress->bound_cost.Add(
            std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - bound_start).count());
      }
    }
    progress->drawn.fetch_add(end - begin, std::memory_order_relaxed);
    progress->found.fetch_add(static_cast<std::int64_t>(out->found.size() - found_before), std::memory_order_relaxed);
  }
}

// Open-addressing table from grid cells to the head of a chain of kept grasps,
// so that near-duplicates are merged in O(n) rather than by comparing all pairs.
// It grows with what is kept (a plan keeps top_k grasps, or the sets known to
// close when counting unique ones), not with what was found: sized by the sets
// found, its first touch cost milliseconds under a time budget.
class CellTable {
 public:
  // Room for `expected` cells without growing.
  explicit CellTable(std::size_t expected) {
    std::size_t capacity = 16;
    while (capacity < 2 * expected + 1) capacity *= 2;
    Resize(capacity);
  }
  // Slot holding `cell`, or the empty slot where it would go.
  std::size_t Find(const Eigen::Vector3i& cell) const {
    std::uint64_t h = static_cast<std::uint32_t>(cell.x());
    h = (h << 21) ^ static_cast<std::uint32_t>(cell.y());
    h = (h << 21) ^ static_cast<std::uint32_t>(cell.z());
    std::size_t slot = static_cast<std::size_t>(SplitMix64(&h)) & mask_;
    while (heads_[slot] >= 0 && cells_[slot] != cell) slot = (slot + 1) & mask_;
    return slot;
  }
  int head(std::size_t slot) const { return heads_[slot]; }
  // Makes `head` the chain's head of `cell` (found at `slot` by Find).
  void Set(std::size_t slot, const Eigen::Vector3i& cell, int head) {
    if (heads_[slot] < 0) {
      ++used_;
      if (2 * used_ + 1 > heads_.size()) {  // at most half full
        cells_[slot] = cell;
        heads_[slot] = head;
        Resize(2 * heads_.size());
        return;
      }
    }
    cells_[slot] = cell;
    heads_[slot] = head;
  }

 private:
  void Resize(std::size_t capacity) {
    std::vector<Eigen::Vector3i> cells(capacity, Eigen::Vector3i::Zero());
    std::vector<int> heads(capacity, -1);
    cells.swap(cells_);
    heads.swap(heads_);
    mask_ = capacity - 1;
    for (std::size_t i = 0; i < heads.size(); ++i) {
      if (heads[i] < 0) continue;
      const std::size_t slot = Find(cells[i]);
      cells_[slot] = cells[i];
      heads_[slot] = heads[i];
    }
  }

  std::vector<Eigen::Vector3i> cells_;
  std::vector<int> heads_;
  std::size_t mask_{0};
  std::size_t used_{0};
};

// Near-duplicate test against the grasps kept so far: two grasps are near
// duplicates when every finger's contacts are within `tolerance`. Kept grasps
// are hashed by the grid cell (two tolerances wide) of their contact of
// `key_finger`, so a query looks at 8 cells only; the finger
// with the widest region spreads the grasps best (a thumb confined to a small
// cap would put thousands of grasps into a few cells).
class DuplicateIndex {
 public:
  // `expected`: grasps likely kept, allocated up front (more are still taken).
  // Cells are counted from the centroid: within a few L of it, their int
  // indices cannot overflow, as they could from O for an object far from it.
  DuplicateIndex(const std::vector<Found>& found, const std::vector<SurfaceSample>& samples,
                 const Eigen::Vector3d& p_OCentroid, int fingers, int key_finger, double tolerance, std::size_t expected)
      : found_(found),
        samples_(samples),
        p_OCentroid_(p_OCentroid),
        fingers_(fingers),
        key_finger_(key_finger),
        tolerance2_(tolerance * tolerance),
        cell_size_(tolerance > 0.0 ? 2.0 * tolerance : 1.0),
        table_(expected) {
    kept_.reserve(expected);
  }

  // Cells are two tolerances wide, so the ball of one tolerance around the
  // point meets its own cell and, per axis, at most the neighbour on the side
  // of the cell's half it lies in: 8 cells, not 27.
  bool IsNearKept(int r) const {
    const Eigen::Vector3d scaled = (Point(r, key_finger_) - p_OCentroid_) / cell_size_;
    const Eigen::Vector3d floor = scaled.array().floor();
    const Eigen::Vector3i cell = floor.cast<int>();
    Eigen::Vector3i side;
    for (int a = 0; a < 3; ++a) side[a] = scaled[a] - floor[a] < 0.5 ? -1 : 1;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3i offset((corner & 1) ? side.x() : 0, (corner & 2) ? side.y() : 0,
                                   (corner & 4) ? side.z() : 0);
      const std::size_t slot = table_.Find(cell + offset);
      for (int k = table_.head(slot); k >= 0; k = kept_[static_cast<std::size_t>(k)].next) {
        if (Near(kept_[static_cast<std::size_t>(k)].set, r)) return true;
      }
    }
    return false;
  }

  void Keep(int r) {
    const Eigen::Vector3i cell = CellOf(r);
    const std::size_t slot = table_.Find(cell);
    kept_.push_back({r, table_.head(slot)});
    table_.Set(slot, cell, static_cast<int>(kept_.size()) - 1);
  }

 private:
  struct Kept {
    int set;   // index into found_
    int next;  // next kept grasp of the same cell, or -1
  };
  const Eigen::Vector3d& Point(int r, int finger) const {
    const std::int32_t s = found_[static_cast<std::size_t>(r)].sample[static_cast<std::size_t>(finger)];
    return samples_[static_cast<std::size_t>(s)].p_OS;
  }
  Eigen::Vector3i CellOf(int r) const {
    return ((Point(r, key_finger_) - p_OCentroid_) / cell_size_).array().floor().cast<int>();
  }
  bool Near(int a, int b) const {
    for (int f = 0; f < fingers_; ++f) {
      if ((Point(a, f) - Point(b, f)).squaredNorm() > tolerance2_) return false;
    }
    return true;
  }

  const std::vector<Found>& found_;
  const std::vector<SurfaceSample>& samples_;
  const Eigen::Vector3d p_OCentroid_;
  int fingers_, key_finger_;
  double tolerance2_, cell_size_;
  CellTable table_;
  std::vector<Kept> kept_;
};

// The ranking's resumable bound descents, one slot per found set, in storage
// left untouched until the first-bounds pass starts a set's descent: under a
// spent budget most sets never get one, and zeroing ~80 B for each of ~10^5
// sets (fresh pages) cost more than the budget's whole ranking share.
class BoundSlots {
 public:
  explicit BoundSlots(std::size_t n) : slots_(std::make_unique_for_overwrite<Slot[]>(n)) {}
  internal::UpperBoundSearch& Construct(std::size_t r) {
    return *::new (static_cast<void*>(slots_[r].bytes)) internal::UpperBoundSearch();
  }
  // Only for sets whose slot was constructed.
  internal::UpperBoundSearch& operator[](std::size_t r) {
    return *std::launder(reinterpret_cast<internal::UpperBoundSearch*>(slots_[r].bytes));
  }

 private:
  static_assert(std::is_trivially_destructible_v<internal::UpperBoundSearch>);
  struct Slot {
    alignas(internal::UpperBoundSearch) std::byte bytes[sizeof(internal::UpperBoundSearch)];
  };
  std::unique_ptr<Slot[]> slots_;
};

// The sets found, in draw order (the ranking's tie-break and the unique count
// depend on it). Each worker's are already in draw order, since it claims work
// items in order and draws each item's sets in order, so a merge suffices, and
// one worker's need no copy.
std::vector<Found> MergeInDrawOrder(std::vector<WorkerOutput>* outputs) {
  for (const WorkerOutput& out : *outputs) {
    assert(std::is_sorted(out.found.begin(), out.found.end(),
                          [](const Found& a, const Found& b) { return a.set < b.set; }));
    (void)out;
  }
  if (outputs->size() == 1) return std::move((*outputs)[0].found);
  std::size_t total = 0;
  for (const WorkerOutput& out : *outputs) total += out.found.size();
  std::vector<Found> merged;
  merged.reserve(total);
  // A min-heap of each worker's next set.
  std::vector<std::pair<std::int64_t, std::size_t>> heads;  // (set, worker)
  std::vector<std::size_t> next(outputs->size(), 0);
  const auto later = [](const std::pair<std::int64_t, std::size_t>& a,
                        const std::pair<std::int64_t, std::size_t>& b) { return a.first > b.first; };
  for (std::size_t w = 0; w < outputs->size(); ++w) {
    if (!(*outputs)[w].found.empty()) heads.emplace_back((*outputs)[w].found.front().set, w);
  }
  std::make_heap(heads.begin(), heads.end(), later);
  while (!heads.empty()) {
    std::pop_heap(heads.begin(), heads.end(), later);
    const std::size_t w = heads.back().second;
    const std::vector<Found>& from = (*outputs)[w].found;
    // Copy the worker's run up to the next worker's head (a run of work items).
    const std::int64_t limit = heads.size() > 1 ? heads.front().first : std::numeric_limits<std::int64_t>::max();
    std::size_t i = next[w];
    while (i < from.size() && from[i].set < limit) merged.push_back(from[i++]);
    next[w] = i;
    if (i < from.size()) {
      heads.back().first = from[i].set;
      std::push_heap(heads.begin(), heads.end(), later);
    } else {
      heads.pop_back();
    }
  }
  for (WorkerOutput& out : *outputs) std::vector<Found>().swap(out.found);
  return merged;
}

// Steps of a bound's descent so far (each start takes kBoundIterations and one
// more to move on).
int StepsTaken(const internal::UpperBoundSearch& bound) {
  return bound.start * (kBoundIterations + 1) + bound.iteration;
}

// Steps after which a set not yet tested gets the exact test, given the
// verdicts of the ranking's exact tests so far.
int VerifyAfter(int open, int closed) {
  return open > kOpenVerdictsBeforeTestingAtOnce && open > 2 * closed ? 0 : kVerifyAfterSteps;
}

// A valid grasp of n contacts whose contacts are then overwritten in place.
Grasp MakeScratchGrasp(int n) {
  std::array<Contact, kMaxFingers> init{};
  return Grasp(std::span<const Contact>(init.data(), static_cast<std::size_t>(n)));
}

void FillGrasp(const Found& g, const ContactSource& contacts, int n, Grasp* grasp) {
  for (int f = 0; f < n; ++f) contacts.Fill(g.sample[static_cast<std::size_t>(f)], &(*grasp)[f]);
}

}  // namespace

Method ParseMethod(const std::string& text) {
  if (text == "geometric") return Method::kGeometric;
  if (text == "exact") return Method::kExact;
  throw std::invalid_argument("method '" + text + "' is not one of geometric, exact");
}

const char* MethodName(Method method) {
  return method == Method::kGeometric ? "geometric" : "exact";
}

std::vector<FingerRegion> MakeUnconstrainedFingers(int count) {
  if (count < kMinFingers || count > kMaxFingers) {
    throw std::invalid_argument("fingers: " + std::to_string(count) + " requested; " +
                                std::to_string(kMinFingers) + " to " +
                                std::to_string(kMaxFingers) + " are supported");
  }
  std::vector<FingerRegion> fingers(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) fingers[static_cast<std::size_t>(i)].finger = kDefaultFingerNames[static_cast<std::size_t>(i)];
  return fingers;
}

std::string FormatSetsDrawn(const PlanStats& stats, std::int64_t max_sets) {
  return std::to_string(stats.sets) + " of " +
         (stats.exhaustive ? std::to_string(stats.distinct_sets) + " distinct sets" : std::to_string(max_sets) + " sets");
}

bool RegionContains(const FingerRegion& region, const Eigen::Vector3d& p_P,
                    const Eigen::Vector3d& n_P) {
  return RegionTest(region).Contains(p_P, n_P);
}

namespace internal {

Eigen::Vector3d UnitDirection(const Eigen::Vector3d& v) {
  const Eigen::Vector3d scaled = v / v.cwiseAbs().maxCoeff();
  return scaled.normalized();
}

bool IsCheaplyNotForceClosure(const Grasp& grasp) {
  const int n = grasp.size();
  std::array<double, kMaxContacts> sin_theta{};
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const double mu = grasp[i].mu;
    sin_theta[static_cast<std::size_t>(i)] = mu / std::sqrt(1.0 + mu * mu);
    d += grasp[i].n_O;
  }
  // Net force along -d: cone i only yields f.d >= 0 when its axis is within
  // pi/2 - theta of d, i.e. n.d >= sin(theta).
  const double d_norm = d.norm();
  if (d_norm > 0.0) {
    bool all_positive = true;
    for (int i = 0; i < n && all_positive; ++i) {
      all_positive = grasp[i].n_O.dot(d) >= (sin_theta[static_cast<std::size_t>(i)] + kOneSidedMargin) * d_norm;
    }
    if (all_positive) return true;
  }
  // Moment about the line through contacts i and j.
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector3d a = grasp[j].p_OC - grasp[i].p_OC;
      if (a.squaredNorm() == 0.0) continue;  // coincident contacts define no line
      bool can_be_positive = false, can_be_negative = false;
      for (int k = 0; k < n && !(can_be_positive && can_be_negative); ++k) {
        if (k == i || k == j) continue;  // on the line: no moment about it
        const Eigen::Vector3d m = a.cross(grasp[k].p_OC - grasp[i].p_OC);
        const double m_norm = m.norm();
        if (m_norm == 0.0) continue;
        const double c = grasp[k].n_O.dot(m) / m_norm;
        const double s = sin_theta[static_cast<std::size_t>(k)] + kOneSidedMargin;
        if (c < s) can_be_negative = true;   // some force in the cone has f.m < 0
        if (c > -s) can_be_positive = true;  // some force in the cone has f.m > 0
      }
      if (!(can_be_positive && can_be_negative)) return true;
    }
  }
  return false;
}

namespace {

// The exact-cone support function h_W of a grasp's primitive wrenches, with the
// contacts as structure of arrays so that its per-contact loop vectorises (it
// runs ~10^6 times per plan).
class WrenchSupport {
 public:
  WrenchSupport(const Grasp& grasp, double characteristic_length)
      : n_(grasp.size()), inv_length_(1.0 / characteristic_length) {
    for (int i = 0; i < n_; ++i) {
      const std::size_t k = static_cast<std::size_t>(i);
      const double mu = grasp[i].mu;
      cos_theta_[k] = 1.0 / std::sqrt(1.0 + mu * mu);
      sin_theta_[k] = mu * cos_theta_[k];
      px_[k] = grasp[i].p_OC.x();
      py_[k] = grasp[i].p_OC.y();
      pz_[k] = grasp[i].p_OC.z();
      nx_[k] = grasp[i].n_O.x();
      ny_[k] = grasp[i].n_O.y();
      nz_[k] = grasp[i].n_O.z();
    }
  }

  // h(u) = max over contacts of the largest u.w on the cone's rim. For contact
  // i, u.w = f.g with g = u_f + (u_tau x p_i)/L, maximised on the rim by
  // f = cos(theta) n + sin(theta) g_perp/|g_perp|. The maximising wrench (a
  // subgradient of h at u) is built for the winning contact only.
  double Eval(const UpperBoundSearch::Vector6d& u, UpperBoundSearch::Vector6d* w) const {
    if (n_ < 2) __builtin_unreachable();  // a Grasp has 2.. contacts
    const double ux = u[0], uy = u[1], uz = u[2];
    const double tx = inv_length_ * u[3], ty = inv_length_ * u[4], tz = inv_length_ * u[5];
    std::array<double, kMaxContacts> h, along, across, gx, gy, gz;  // first n_ used
    for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i) {
      gx[i] = ux + (ty * pz_[i] - tz * py_[i]);
      gy[i] = uy + (tz * px_[i] - tx * pz_[i]);
      gz[i] = uz + (tx * py_[i] - ty * px_[i]);
      along[i] = gx[i] * nx_[i] + gy[i] * ny_[i] + gz[i] * nz_[i];
      const double perp2 = gx[i] * gx[i] + gy[i] * gy[i] + gz[i] * gz[i] - along[i] * along[i];
      across[i] = std::sqrt(perp2 > 0.0 ? perp2 : 0.0);
      h[i] = cos_theta_[i] * along[i] + sin_theta_[i] * across[i];
    }
    std::size_t b = 0;
    for (std::size_t i = 1; i < static_cast<std::size_t>(n_); ++i) {
      if (h[i] > h[b]) b = i;
    }
    const Eigen::Vector3d n_b(nx_[b], ny_[b], nz_[b]);
    Eigen::Vector3d f = cos_theta_[b] * n_b;
    if (across[b] > 0.0) {
      const Eigen::Vector3d g(gx[b], gy[b], gz[b]);
      f += (sin_theta_[b] / across[b]) * (g - along[b] * n_b);
    }
    w->head<3>() = f;
    w->tail<3>() = inv_length_ * Eigen::Vector3d(px_[b], py_[b], pz_[b]).cross(f);
    return h[b];
  }

  // h(u) and h(-u) at once: g_i changes sign, so its part along n_i does and
  // the part across it does not.
  std::pair<double, double> EvalBothSigns(const UpperBoundSearch::Vector6d& u) const {
    const double ux = u[0], uy = u[1], uz = u[2];
    const double tx = inv_length_ * u[3], ty = inv_length_ * u[4], tz = inv_length_ * u[5];
    double plus = -std::numeric_limits<double>::infinity(), minus = plus;
    for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i) {
      const double gx = ux + (ty * pz_[i] - tz * py_[i]);
      const double gy = uy + (tz * px_[i] - tx * pz_[i]);
      const double gz = uz + (tx * py_[i] - ty * px_[i]);
      const double along = gx * nx_[i] + gy * ny_[i] + gz * nz_[i];
      const double perp2 = gx * gx + gy * gy + gz * gz - along * along;
      const double across = sin_theta_[i] * std::sqrt(perp2 > 0.0 ? perp2 : 0.0);
      plus = std::max(plus, across + cos_theta_[i] * along);
      minus = std::max(minus, across - cos_theta_[i] * along);
    }
    return {plus, minus};
  }

  // h at the 12 directions +-e_k of R^6 (Axis(k)) at once: there g_i is e_k for
  // a force axis and (e_k x p_i)/L for a torque axis, so its part along n_i is
  // n_i[k] or (p_i x n_i)[k]/L, and |g_i|^2 is 1 or (|p_i|^2 - p_i[k]^2)/L^2,
  // and both signs share the square root.
  void EvalAxes(std::array<double, UpperBoundSearch::kAxes>* h) const {
    const double inv_l2 = inv_length_ * inv_length_;
    h->fill(-std::numeric_limits<double>::infinity());
    for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i) {
      const std::array<double, 6> along = {
          nx_[i], ny_[i], nz_[i],
          inv_length_ * (py_[i] * nz_[i] - pz_[i] * ny_[i]),
          inv_length_ * (pz_[i] * nx_[i] - px_[i] * nz_[i]),
          inv_length_ * (px_[i] * ny_[i] - py_[i] * nx_[i])};
      const std::array<double, 6> g2 = {1.0, 1.0, 1.0,
                                        inv_l2 * (py_[i] * py_[i] + pz_[i] * pz_[i]),
                                        inv_l2 * (pz_[i] * pz_[i] + px_[i] * px_[i]),
                                        inv_l2 * (px_[i] * px_[i] + py_[i] * py_[i])};
      for (std::size_t d = 0; d < 6; ++d) {
        const double perp2 = g2[d] - along[d] * along[d];
        const double across = sin_theta_[i] * std::sqrt(perp2 > 0.0 ? perp2 : 0.0);
        const double a = cos_theta_[i] * along[d];
        (*h)[2 * d] = std::max((*h)[2 * d], a + across);
        (*h)[2 * d + 1] = std::max((*h)[2 * d + 1], across - a);
      }
    }
  }

 private:
  int n_;
  double inv_length_;
  std::array<double, kMaxContacts> px_{}, py_{}, pz_{}, nx_{}, ny_{}, nz_{}, cos_theta_{}, sin_theta_{};
};

UpperBoundSearch::Vector6d Axis(int k) {
  UpperBoundSearch::Vector6d e = UpperBoundSearch::Vector6d::Zero();
  e[k / 2] = (k % 2 == 0) ? 1.0 : -1.0;
  return e;
}

// The moment about the line through contacts i and j (direction a), as a
// functional of the wrench (f, tau/L): a.((p - p_i) x f) = (L a).(tau/L) +
// (p_i x a).f. Only the other contacts resist it, so h is often small there.
// Zero when the contacts coincide.
UpperBoundSearch::Vector6d PairDirection(const Grasp& grasp, double length, int i, int j) {
  UpperBoundSearch::Vector6d u = UpperBoundSearch::Vector6d::Zero();
  const Eigen::Vector3d a = grasp[j].p_OC - grasp[i].p_OC;
  const double a_norm = a.norm();
  if (!(a_norm > 0.0)) return u;
  u.head<3>() = grasp[i].p_OC.cross(a);
  u.tail<3>() = length * a;
  return u.normalized();
}

// Start direction k: the axes, then +- PairDirection for each pair i < j.
UpperBoundSearch::Vector6d StartDirection(const Grasp& grasp, double length, int k) {
  if (k < UpperBoundSearch::kAxes) return Axis(k);
  int pair = (k - UpperBoundSearch::kAxes) / 2;
  const double sign = ((k - UpperBoundSearch::kAxes) % 2 == 0) ? 1.0 : -1.0;
  for (int i = 0; i < grasp.size(); ++i) {
    const int later = grasp.size() - 1 - i;
    if (pair < later) return sign * PairDirection(grasp, length, i, i + 1 + pair);
    pair -= later;
  }
  assert(false && "start direction out of range");
  return Axis(0);
}

}  // namespace

// Rounding in h is ~1e-16; the margin keeps the bound an upper bound.
double UpperBoundSearch::padded_upper() const { return upper * (1.0 + 1e-9) + 1e-12; }

void StartEpsilonUpperBound(const Grasp& grasp, double characteristic_length, int starts,
                            UpperBoundSearch* search) {
  const WrenchSupport support(grasp, characteristic_length);
  constexpr int kMaxDirections = UpperBoundSearch::kAxes + kMaxContacts * (kMaxContacts - 1);
  std::array<double, kMaxDirections> start_h{};  // h at each start direction
  std::array<double, UpperBoundSearch::kAxes> axes{};
  support.EvalAxes(&axes);
  std::copy(axes.begin(), axes.end(), start_h.begin());
  int count = UpperBoundSearch::kAxes;
  for (int i = 0; i < grasp.size(); ++i) {
    for (int j = i + 1; j < grasp.size(); ++j) {
      const UpperBoundSearch::Vector6d u = PairDirection(grasp, characteristic_length, i, j);
      // Coincident contacts give no direction; +inf keeps it from being chosen.
      const std::pair<double, double> h =
          u.isZero() ? std::pair<double, double>(std::numeric_limits<double>::infinity(),
                                                 std::numeric_limits<double>::infinity())
                     : support.EvalBothSigns(u);
      start_h[static_cast<std::size_t>(count++)] = h.first;
      start_h[static_cast<std::size_t>(count++)] = h.second;
    }
  }
  // The start_count lowest by insertion into a short sorted list (ties: the
  // lower index first, as a stable sort would).
  search->start_count = std::clamp(starts, 1, UpperBoundSearch::kMaxStarts);
  std::array<double, UpperBoundSearch::kMaxStarts> lowest{};
  int kept = 0;
  for (int k = 0; k < count; ++k) {
    const double h = start_h[static_cast<std::size_t>(k)];
    if (kept == search->start_count && !(h < lowest[static_cast<std::size_t>(kept - 1)])) continue;
    int at = kept < search->start_count ? kept++ : kept - 1;
    for (; at > 0 && h < lowest[static_cast<std::size_t>(at - 1)]; --at) {
      lowest[static_cast<std::size_t>(at)] = lowest[static_cast<std::size_t>(at - 1)];
      search->order[static_cast<std::size_t>(at)] = search->order[static_cast<std::size_t>(at - 1)];
    }
    lowest[static_cast<std::size_t>(at)] = h;
    search->order[static_cast<std::size_t>(at)] = static_cast<std::uint8_t>(k);
  }
  search->start_count = kept;
  search->upper = lowest[0];
  search->start = 0;
  search->iteration = 0;
  search->u = StartDirection(grasp, characteristic_length, search->order[0]);
}

double ContinueEpsilonUpperBound(const Grasp& grasp, double characteristic_length,
                                 int iterations, double stop_below, int max_steps,
                                 UpperBoundSearch* search) {
  const WrenchSupport support(grasp, characteristic_length);
  UpperBoundSearch::Vector6d w;
  UpperBoundSearch& s = *search;
  for (int steps = 0; steps < max_steps && !s.done() && s.padded_upper() >= stop_below; ++steps) {
    if (s.iteration >= iterations) {
      // This start is spent: its last point counts, then the next start.
      s.upper = std::min(s.upper, support.Eval(s.u, &w));
      if (++s.start < s.start_count) {
        s.u = StartDirection(grasp, characteristic_length, s.order[static_cast<std::size_t>(s.start)]);
        s.iteration = 0;
      }
      continue;
    }
    const double h = support.Eval(s.u, &w);
    s.upper = std::min(s.upper, h);
    const UpperBoundSearch::Vector6d tangent = w - w.dot(s.u) * s.u;
    const double t2 = tangent.squaredNorm();
    double step = kUpperBoundStep / (1.0 + 0.2 * s.iteration);
    if (std::isfinite(stop_below) && t2 > 0.0) {
      // With a target level, Polyak's step (h - target)/|g|^2, doubled because
      // renormalising onto the sphere shortens it (1.5 or 2.5 take ~50% more
      // steps on the paper's cases), and no longer than |step * tangent| = 1.
      step = std::min(kPolyakFactor * (h - stop_below) / t2, 1.0 / std::sqrt(t2));
    }
    s.u = (s.u - step * tangent).normalized();
    ++s.iteration;
  }
  return s.padded_upper();
}

double CalcEpsilonUpperBound(const Grasp& grasp, double characteristic_length, int iterations,
                             double stop_below, int starts) {
  UpperBoundSearch search;
  StartEpsilonUpperBound(grasp, characteristic_length, starts, &search);
  return ContinueEpsilonUpperBound(grasp, characteristic_length, iterations, stop_below,
                                   std::numeric_limits<int>::max(), &search);
}

void BoundCostEstimate::Add(std::int64_t ns) {
  if (ns <= 0) return;  // no measurement (steady_clock never goes back; coarse ticks may read 0)
  std::int64_t fastest = fastest_ns_.load(std::memory_order_relaxed);
  while ((fastest == 0 || ns < fastest) &&
         !fastest_ns_.compare_exchange_weak(fastest, ns, std::memory_order_relaxed)) {
  }
  if (fastest == 0) return;  // the first: only the fastest so far
  sum_ns_.fetch_add(std::min(ns, kMaxRatio * fastest), std::memory_order_relaxed);
  counted_.fetch_add(1, std::memory_order_relaxed);
}

double BoundCostEstimate::mean_ns() const {
  const std::int64_t n = count();
  return n > 0 ? static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) / static_cast<double>(n) : 0.0;
}

}  // namespace internal

void ValidatePlanningRotation(const Eigen::Matrix3d& R_PO) {
  const double orthonormality = (R_PO.transpose() * R_PO - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R_PO.determinant();
  if (!(orthonormality <= kRotationTolerance) || !(std::abs(det - 1.0) <= kRotationTolerance)) {
    throw std::invalid_argument(
        "plan request: X_PO rotation is not a rotation (max |R^T R - I| = " +
        FormatNumber(orthonormality) + ", det = " + FormatNumber(det) +
        "); build it from a unit quaternion (|q| = 1 to 1e-6)");
  }
}

void ValidatePlanningPose(const Eigen::Isometry3d& X_PO) {
  const Eigen::Matrix4d& m = X_PO.matrix();
  if (!m.allFinite()) {
    throw std::invalid_argument("plan request: X_PO has a NaN or infinite entry");
  }
  ValidatePlanningRotation(X_PO.linear());
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 0.0) {
    throw std::invalid_argument("plan request: X_PO's last row is not [0 0 0 1]");
  }
  // Far off, planning-frame points lose the object's detail in rounding (at
  // 1e12 m the spacing of doubles is 1e-4 m), as contacts beyond it would.
  const double offset = X_PO.translation().cwiseAbs().maxCoeff();
  if (offset > kMaxCoordinate) {
    throw std::invalid_argument("plan request: X_PO translation " + FormatVector(X_PO.translation()) +
                                " m has a coordinate beyond " + FormatNumber(kMaxCoordinate) +
                                " m; express the pose in a frame near the object");
  }
}

void ValidatePlanRequest(const ObjectModel& object, const PlanRequest& request) {
  CheckFields(request);
  BuildCandidates(object, request);
}

void ValidatePlanRequestFields(const PlanRequest& request) { CheckFields(request); }

PlanResult Plan(const ObjectModel& object, const PlanRequest& request) {
  PlanScratch scratch;
  return Plan(object, request, &scratch);
}

PlanResult Plan(const ObjectModel& object, const PlanRequest& request, PlanScratch* plan_scratch) {
  PlanScratch local_scratch;
  if (plan_scratch == nullptr) plan_scratch = &local_scratch;
  const Clock::time_point start = Clock::now();
  CheckFields(request);
  PlanResult result;
  PlanStats& stats = result.stats;
  const int n = static_cast<int>(request.fingers.size());
  const ObjectReport& report = object.report();

  // Stage 1: candidate lists.
  const std::vector<FingerCandidates> candidates = BuildCandidates(object, request);
  const std::vector<SurfaceSample>& samples = object.samples();
  ContactSource contacts;
  contacts.samples = &samples;
  contacts.p_OCentroid = report.p_OCentroid;
  contacts.mu = request.mu;
  stats.sample_ms = MsSince(start);

  // Stage 2: draw and classify, in parallel (the exact test waits for the ranking
  // unless classify_all).
  const Clock::time_point classify_start = Clock::now();
  ForceClosureOptions solver_options = request.exact;
  if (!(solver_options.characteristic_length > 0.0)) {
    solver_options.characteristic_length = report.characteristic_length;
  }
  std::uint64_t seed_state = request.seed;
  const std::uint64_t seed_base = SplitMix64(&seed_state);
  const SetOrder set_order = MakeSetOrder(candidates, request.max_sets, seed_base);
  const std::int64_t chunks = ChunkCount(set_order.total);
  // A thread per kMinSetsPerThread sets at least: a second thread's start-up
  // (its solver's fresh scratch pages) costs more than small searches gain.
  const std::int64_t useful_threads =
      std::max<std::int64_t>(1, set_order.total / kMinSetsPerThread);
  const int threads = static_cast<int>(
      std::min<std::int64_t>({static_cast<std::int64_t>(request.threads), chunks, useful_threads}));
  std::vector<ForceClosureSolver>& solvers = plan_scratch->solvers_;
  for (ForceClosureSolver& solver : solvers) solver.set_options(solver_options);
  while (static_cast<int>(solvers.size()) < threads) solvers.emplace_back(solver_options);
  std::vector<WorkerOutput> outputs(static_cast<std::size_t>(threads));
  SearchInput input;
  input.request = &request;
  input.candidates = &candidates;
  input.order = set_order;
  input.contacts = contacts;
  input.seed_base = seed_base;
  input.start = start;
  input.search_start = classify_start;
  input.length = solver_options.characteristic_length;
  // Near-duplicate grasps (merged in the ranking) and coincident fingers (never
  // drawn into a set) share one tolerance.
  const double tolerance = kDuplicateFraction * report.characteristic_length;
  input.min_separation2 = tolerance * tolerance;
  std::atomic<std::int64_t> next_chunk{0};
  SearchProgress progress;
  progress.threads = threads;
  std::atomic<bool> stop{false};
  RunWorkers(threads, [&](int w) {
    SearchWorker(input, &solvers[static_cast<std::size_t>(w)], &next_chunk, &progress, &stop,
                 &outputs[static_cast<std::size_t>(w)]);
  });
  Counts counts;
  for (const WorkerOutput& out : outputs) counts.Add(out.counts);
  std::vector<Found> found = MergeInDrawOrder(&outputs);
  stats.classify_ms = MsSince(classify_start);

  // Stage 3: rank (merging near-duplicates, then best first, see below).
  const Clock::time_point rank_start = Clock::now();
  // The time budget covers ranking too: once spent, grasps whose epsilon is not
  // yet known are left out of the ranking rather than delaying the answer.
  const auto cancelled = [&] {
    return request.cancel != nullptr && request.cancel->load(std::memory_order_relaxed);
  };
  const auto over_limit = [&] { return request.hard_limit_ms > 0.0 && MsSince(start) >= request.hard_limit_ms; };
  // The ranking stops short of the hard limit, so that the grasps it keeps get
  // their min_mu in what is left.
  const auto over_rank_limit = [&] {
    return request.hard_limit_ms > 0.0 && MsSince(start) >= kRankShareOfLimit * request.hard_limit_ms;
  };
  // Where a hard limit ends the ranking, ms from start, with `grasps` evaluated:
  // at kRankShareOfLimit, or sooner once what is left would not give each, and
  // one more, its min_mu reserve.
  const auto rank_end_ms = [&](std::size_t grasps) {
    return std::min(kRankShareOfLimit * request.hard_limit_ms,
                    request.hard_limit_ms - static_cast<double>(grasps + 1) * kMinMuReserveMs);
  };
  // An epsilon search stops there too. A limit of a year or more is none: its
  // time point would overflow.
  const auto search_stop_at = [&](std::size_t grasps) {
    if (!(request.hard_limit_ms > 0.0 && request.hard_limit_ms < kLongestLimitMs)) return Clock::time_point::max();
    return start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(rank_end_ms(grasps)));
  };
  const auto over_soft_budget = [&] {
    return request.time_budget_ms > 0.0 && MsSince(start) >= request.time_budget_ms;
  };
  // From kEvaluateShareOfLimit of a hard limit on, the ranking does what a spent
  // time budget makes it do: no more refining of bounds, the sets evaluated in
  // bound order, a first top_k if the limit leaves time for it: a limit alone
  // used to spend itself on refining bounds (131,328 three-finger sets, and not
  // one evaluated in 300 ms). A soft budget that ends first is the one that binds.
  const bool share_binds =
      request.hard_limit_ms > 0.0 &&
      !(request.time_budget_ms > 0.0 && request.time_budget_ms <= kEvaluateShareOfLimit * request.hard_limit_ms);
  const auto over_evaluate_share = [&] {
    return share_binds && MsSince(start) >= kEvaluateShareOfLimit * request.hard_limit_ms;
  };
  const auto over_budget = [&] { return over_soft_budget() || over_evaluate_share() || over_rank_limit(); };
  int key_finger = 0;
  for (int f = 1; f < n; ++f) {
    if (candidates[static_cast<std::size_t>(f)].size() > candidates[static_cast<std::size_t>(key_finger)].size()) {
      key_finger = f;
    }
  }
  // Best first. The result is what a greedy pass in epsilon order would give
  // (each grasp kept unless it is a near-duplicate of a better kept one), but
  // epsilon (costly) is computed lazily. Every set starts with the bound of its
  // start directions (in parallel); then the set with the highest bound is
  // taken, one at a time: while its descent can go on, it takes steps until its
  // bound is below kRefineBelowNext of the next set's (or below the target), and
  // goes back; once spent, it is evaluated by an epsilon search that stops early
  // once it proves the set below the top_k-th epsilon found so far (and goes back
  // with that lower bound). A set not yet given the exact test gets it there (the
  // search starts with it) or after some steps, and is dropped if open, or if its
  // bound goes negative; the sets left pending at the end never need it. An
  // evaluated grasp is final once no pending bound exceeds its epsilon. So each set's bound is refined only as far as its turn
  // needs, the costly searches go to the sets whose tight bounds are highest,
  // and the threshold that prunes the rest is near its final value after a few
  // of them. Serial: the order of the work is what saves it. The pass stops
  // after top_k kept grasps and those tied with the last (for the min_mu
  // tie-break).
  const std::size_t top_k = static_cast<std::size_t>(request.top_k);
  std::vector<Grasp> scratch;
  for (int w = 0; w < threads; ++w) scratch.push_back(MakeScratchGrasp(n));
  const double length = solver_options.characteristic_length;
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  // Each set's resumable bound descent (set up by the first-bounds pass below).
  BoundSlots bounds(found.size());
  {
    const int workers = static_cast<int>(std::max<std::size_t>(
        1, std::min<std::size_t>(static_cast<std::size_t>(threads), found.size() / 64)));
    RunWorkers(workers, [&](int w) {
      Grasp& grasp = scratch[static_cast<std::size_t>(w)];
      // Contiguous blocks, so that workers do not write to the same cache lines.
      const std::size_t begin = found.size() * static_cast<std::size_t>(w) / static_cast<std::size_t>(workers);
      const std::size_t end = found.size() * static_cast<std::size_t>(w + 1) / static_cast<std::size_t>(workers);
      for (std::size_t r = begin; r < end; ++r) {
        // Cancel, or a spent budget, leaves the sets not reached out of the ranking
        // (a budget after the first block, as the search always draws a first chunk).
        if ((r - begin) % kCancelCheckPeriod == 0 &&
            (cancelled() || (r - begin >= kCancelCheckPeriod && over_budget()))) {
          for (std::size_t rest = r; rest < end; ++rest) found[rest].stage = Found::Stage::kUnbounded;
          break;
        }
        FillGrasp(found[r], contacts, n, &grasp);
        internal::UpperBoundSearch& bound = bounds.Construct(r);
        internal::StartEpsilonUpperBound(grasp, length, kBoundStarts, &bound);
        found[r].upper = bound.padded_upper();
        if (found[r].verdict == Found::Verdict::kUnknown && found[r].upper < 0.0) {
          found[r].verdict = Found::Verdict::kOpenByBound;
        }
      }
    });
  }

  // Pending grasps in a max-heap by bound, evaluated ones by epsilon.
  const auto by_upper = [&](int a, int b) {
    const Found& fa = found[static_cast<std::size_t>(a)];
    const Found& fb = found[static_cast<std::size_t>(b)];
    if (fa.upper != fb.upper) return fa.upper < fb.upper;
    return fa.set > fb.set;
  };
  const auto by_epsilon = [&](int a, int b) {
    const Found& fa = found[static_cast<std::size_t>(a)];
    const Found& fb = found[static_cast<std::size_t>(b)];
    if (fa.epsilon != fb.epsilon) return fa.epsilon < fb.epsilon;
    return fa.set > fb.set;
  };
  // Whether evaluated grasp e is next in the brute force's order (epsilon
  // descending, then set ascending) before pending set p: p's epsilon is at
  // most its bound, and a tie goes to the lower set.
  const auto final_before = [&](int e, int p) {
    const Found& fe = found[static_cast<std::size_t>(e)];
    const Found& fp = found[static_cast<std::size_t>(p)];
    if (fe.epsilon != fp.upper) return fe.epsilon > fp.upper;
    return fe.set < fp.set;
  };
  std::vector<int> pending, evaluated;
  pending.reserve(found.size());
  bool unbounded = false;  // sets the first-bounds pass had no time for
  for (std::size_t r = 0; r < found.size(); ++r) {
    unbounded = unbounded || found[r].stage == Found::Stage::kUnbounded;
    if (found[r].verdict != Found::Verdict::kOpenByBound && found[r].stage != Found::Stage::kUnbounded) {
      pending.push_back(static_cast<int>(r));
    }
  }
  if (unbounded && (over_evaluate_share() || over_rank_limit()) && !cancelled()) stats.limit_cut = true;
  std::make_heap(pending.begin(), pending.end(), by_upper);
  // The top_k largest epsilons evaluated so far (a min-heap), near-duplicates or
  // not: a target for the bounds and the searches, never a reason to drop a set.
  std::vector<double> best;
  best.reserve(top_k);
  std::vector<int> kept;
  DuplicateIndex kept_index(found, samples, report.p_OCentroid, n, key_finger, tolerance, top_k);
  double kth = 0.0;  // epsilon of the top_k-th kept grasp
  std::int64_t open_after_budget = 0;  // exact tests that found open sets once the budget was spent
  int open_verdicts = 0, closed_verdicts = 0;  // of the ranking's exact tests
  Grasp& grasp = scratch[0];
  ForceClosureSolver& solver = solvers[0];
  for (;;) {
    const double bound = pending.empty() ? kNone : found[static_cast<std::size_t>(pending.front())].upper;
    if (!evaluated.empty() && (pending.empty() || final_before(evaluated.front(), pending.front()))) {
      // No pending grasp can come before it: it is the next in epsilon order.
      std::pop_heap(evaluated.begin(), evaluated.end(), by_epsilon);
      const int r = evaluated.back();
      evaluated.pop_back();
      const double e = found[static_cast<std::size_t>(r)].epsilon;
      if (kept.size() >= top_k && e < kth - kEpsilonTie) break;
      if (!kept_index.IsNearKept(r)) {
        kept_index.Keep(r);
        kept.push_back(r);
        if (kept.size() == top_k) kth = e;
      }
      continue;
    }
    if (pending.empty()) break;
    if (kept.size() >= top_k && bound < kth - kEpsilonTie) break;
    // Always rank a first top_k, whatever the budget, but once it is spent stop
    // after as many exact tests that found open sets as the search's first work
    // items hold (kChunkSets per thread, drawn whatever the budget): a budget spent
    // before the search tests what it drew, as testing every set did, and a larger
    // one overruns by at most that many tests. Past a hard limit's evaluate share
    // no such cap is needed: the limit stops the ranking at kRankShareOfLimit.
    const bool budget_spent = over_budget();
    const bool soft_budget_spent = over_soft_budget();
    const bool limit_spent = request.hard_limit_ms > 0.0 && MsSince(start) >= rank_end_ms(kept.size() + evaluated.size());
    if (cancelled() || limit_spent ||
        (budget_spent && (kept.size() + evaluated.size() >= top_k ||
                          (soft_budget_spent && open_after_budget >= kChunkSets * threads)))) {
      if ((limit_spent || over_evaluate_share()) && !cancelled()) stats.limit_cut = true;
      pending.clear();  // rank what is evaluated
      continue;
    }
    std::pop_heap(pending.begin(), pending.end(), by_upper);
    const int r = pending.back();
    pending.pop_back();
    Found& g = found[static_cast<std::size_t>(r)];
    // Two kinds of target. Once top_k grasps are kept, a set below the last of
    // them cannot rank: `final_target` drops what is proved below it. Before,
    // the top_k-th epsilon evaluated (near-duplicates counted, so it can exceed
    // the final value) only orders the work: a set proved below it goes back.
    // A target at or above the set's own bound is of no use to it.
    const bool final_target = kept.size() >= top_k;
    const double candidate = final_target ? kth - kEpsilonTie
                             : best.size() >= top_k ? best.front()
                                                    : kNone;
    const double target = candidate < g.upper ? candidate : kNone;
    FillGrasp(g, contacts, n, &grasp);
    if (g.verdict == Found::Verdict::kUnknown) {
      // Tested once its descent has had a verdict's worth of steps (none once the
      // tests have found mostly open sets), or at once when the budget is spent.
      if (budget_spent || StepsTaken(bounds[static_cast<std::size_t>(r)]) >= VerifyAfter(open_verdicts, closed_verdicts)) {
        if (!solver.CalcForceClosure(grasp)) {
          g.verdict = Found::Verdict::kOpen;
          ++open_verdicts;
          open_after_budget += budget_spent ? 1 : 0;
          continue;  // not force closure: dropped
        }
        g.verdict = Found::Verdict::kClosed;
        ++closed_verdicts;
        ++counts.exact;
      }
    }
    if (g.stage == Found::Stage::kDescending && pending.empty() && !final_target) {
      g.stage = Found::Stage::kDescended;  // the last one: nothing to order it against
    }
    // A spent budget leaves no time for ordering: straight to the epsilon search.
    if (budget_spent && g.stage == Found::Stage::kDescending) g.stage = Found::Stage::kDescended;
    if (g.stage == Found::Stage::kDescending) {
      const double next = pending.empty() ? kNone : kRefineBelowNext * found[static_cast<std::size_t>(pending.front())].upper;
      const double aim = std::max(target, next);
      internal::UpperBoundSearch& bound = bounds[static_cast<std::size_t>(r)];
      const int start = bound.start, iteration = bound.iteration;
      // An untested set descends only until its test is due (see above).
      const int max_steps = g.verdict == Found::Verdict::kUnknown
                                ? VerifyAfter(open_verdicts, closed_verdicts) - StepsTaken(bound)
                                : std::numeric_limits<int>::max();
      g.upper = std::min(g.upper, internal::ContinueEpsilonUpperBound(
                                      grasp, length, kBoundIterations, aim, max_steps, &bound));
      if (g.verdict == Found::Verdict::kUnknown && g.upper < 0.0) {
        g.verdict = Found::Verdict::kOpenByBound;
        continue;  // not force closure: dropped
      }
      // Every turn makes progress, so the pass ends: steps, or else the search.
      const bool stepped = bound.start != start || bound.iteration != iteration;
      if (bound.done() || !stepped) g.stage = Found::Stage::kDescended;
    } else {
      // A set proved below an earlier target and on top again is searched to the
      // end unless the target is final.
      const double threshold = final_target || g.stage == Found::Stage::kDescended ? target : kNone;
      bool below = false, closed = true, timed_out = false;
      // The search decides the exact verdict first: a set not yet tested gets
      // it here. It stops at the ranking's share of a hard limit: a symmetric
      // grasp's search can take milliseconds, and running past the limit cost
      // a service the whole answer.
      const double value = solver.CalcEpsilonUnlessBelow(grasp, threshold, &below, &closed,
                                                         search_stop_at(kept.size() + evaluated.size()), &timed_out);
      if (g.verdict == Found::Verdict::kUnknown) {
        if (!closed) {
          g.verdict = Found::Verdict::kOpen;
          ++open_verdicts;
          continue;  // not force closure: dropped
        }
        g.verdict = Found::Verdict::kClosed;
        ++closed_verdicts;
        ++counts.exact;
      }
      if (closed) ++stats.epsilons;  // (no search runs on a set the test finds open)
      if (timed_out) {
        // Unevaluated at the limit: out of the ranking, as the pending sets are.
        stats.limit_cut = true;
        pending.clear();
        continue;
      }
      if (below) {
        g.upper = std::min(g.upper, value);
        g.stage = Found::Stage::kProvedBelow;
        if (final_target) continue;  // cannot rank: dropped
      } else {
        g.epsilon = value;
        evaluated.push_back(r);
        std::push_heap(evaluated.begin(), evaluated.end(), by_epsilon);
        if (best.size() < top_k) {
          best.push_back(value);
          std::push_heap(best.begin(), best.end(), std::greater<double>());
        } else if (value > best.front()) {
          std::pop_heap(best.begin(), best.end(), std::greater<double>());
          best.back() = value;
          std::push_heap(best.begin(), best.end(), std::greater<double>());
        }
        continue;
      }
    }
    pending.push_back(r);
    std::push_heap(pending.begin(), pending.end(), by_upper);
  }
  // min_mu for the kept grasps (top_k and ties with the last).
  const std::size_t scored = kept.size();
  for (std::size_t i = 0; i < scored; ++i) {
    Found& g = found[static_cast<std::size_t>(kept[i])];
    if (over_limit()) {
      g.min_mu = std::numeric_limits<double>::quiet_NaN();  // no time left for it
      stats.limit_cut = true;
      continue;
    }
    FillGrasp(g, contacts, n, &grasp);
    g.min_mu = solver.CalcMinFriction(grasp);
  }
  // Tie groups: runs whose epsilon is within kEpsilonTie of the run's first.
  std::vector<std::pair<int, int>> order;  // (group, index into kept)
  order.reserve(scored);
  int group = -1;
  double group_epsilon = 0.0;
  for (std::size_t i = 0; i < scored; ++i) {
    const double e = found[static_cast<std::size_t>(kept[i])].epsilon;
    if (group < 0 || e < group_epsilon - kEpsilonTie) {
      ++group;
      group_epsilon = e;
    }
    order.emplace_back(group, static_cast<int>(i));
  }
  std::sort(order.begin(), order.end(), [&](const std::pair<int, int>& a, const std::pair<int, int>& b) {
    if (a.first != b.first) return a.first < b.first;
    const Found& ga = found[static_cast<std::size_t>(kept[static_cast<std::size_t>(a.second)])];
    const Found& gb = found[static_cast<std::size_t>(kept[static_cast<std::size_t>(b.second)])];
    const bool a_nan = std::isnan(ga.min_mu), b_nan = std::isnan(gb.min_mu);
    if (a_nan != b_nan) return b_nan;
    if (!a_nan && ga.min_mu != gb.min_mu) return ga.min_mu < gb.min_mu;
    return ga.set < gb.set;
  });
  const std::size_t returned = std::min(order.size(), static_cast<std::size_t>(request.top_k));
  const Eigen::Matrix3d R_PO = request.X_PO.linear();
  result.grasps.reserve(returned);
  for (std::size_t i = 0; i < returned; ++i) {
    const Found& g = found[static_cast<std::size_t>(kept[static_cast<std::size_t>(order[i].second)])];
    PlannedGrasp planned;
    planned.rank = static_cast<int>(i) + 1;
    planned.epsilon = g.epsilon;
    planned.min_mu = g.min_mu;
    planned.geometric = g.geometric;
    planned.set = g.set;
    planned.contacts.resize(static_cast<std::size_t>(n));
    for (int f = 0; f < n; ++f) {
      const std::int32_t s = g.sample[static_cast<std::size_t>(f)];
      const SurfaceSample& sample = samples[static_cast<std::size_t>(s)];
      PlannedContact& c = planned.contacts[static_cast<std::size_t>(f)];
      c.finger = request.fingers[static_cast<std::size_t>(f)].finger;
      c.p_OC = sample.p_OS;
      c.n_O = sample.n_O;
      c.p_PC = request.X_PO * sample.p_OS;
      c.n_P = R_PO * c.n_O;
      c.triangle = sample.triangle;
      c.sample = s;
    }
    result.grasps.push_back(std::move(planned));
  }
  // (Given up at the soft budget or near the limit, not at the evaluate share: a
  // plan ranked in time still counts.)
  const auto no_time_for_unique = [&] { return cancelled() || over_soft_budget() || over_rank_limit(); };
  if (no_time_for_unique()) {
    stats.unique = -1;  // no time for the count below (nor for building its index)
  } else {
    // unique: the same merging in draw order over the sets known to close,
    // which needs no epsilon.
    const std::size_t closed = static_cast<std::size_t>(
        std::count_if(found.begin(), found.end(), [](const Found& g) { return g.verdict == Found::Verdict::kClosed; }));
    // With hundreds of thousands of closed sets this takes seconds: a statistic
    // must not hold the answer past its budget or limit, so it is given up then.
    DuplicateIndex index(found, samples, report.p_OCentroid, n, key_finger, tolerance, closed);
    for (std::size_t r = 0; r < found.size(); ++r) {
      if (r % kCancelCheckPeriod == 0 && no_time_for_unique()) {
        stats.unique = -1;
        break;
      }
      if (found[r].verdict != Found::Verdict::kClosed) continue;
      if (!index.IsNearKept(static_cast<int>(r))) {
        index.Keep(static_cast<int>(r));
        ++stats.unique;
      }
    }
  }
  std::int64_t closed_sets = 0;
  for (const Found& g : found) {
    switch (g.verdict) {
      case Found::Verdict::kClosed: ++closed_sets; break;
      case Found::Verdict::kUnknown: ++stats.unverified; break;
      case Found::Verdict::kOpenByBound: ++counts.cheap_rejected; break;
      case Found::Verdict::kOpen: break;
    }
  }
  stats.sets = counts.sets;
  stats.exhaustive = set_order.exhaustive;
  stats.distinct_sets = set_order.exhaustive ? set_order.total : 0;
  stats.search_cut = counts.sets < set_order.total;
  stats.cheap_rejected = counts.cheap_rejected;
  stats.coplanar = counts.coplanar;
  stats.antipodal = counts.antipodal;
  stats.geometric = counts.geometric;
  stats.exact = counts.exact;
  stats.force_closure = (PaperDecides(request) ? counts.geometric : 0) + counts.exact;
  assert(stats.force_closure == closed_sets);
  (void)closed_sets;
  stats.cancelled = cancelled();
  stats.threads = threads;
  stats.rank_ms = MsSince(rank_start);
  stats.total_ms = MsSince(start);
  return result;
}

}  // namespace grasp
