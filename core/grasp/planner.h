#pragma once
// The closure search: draws contact sets from each finger's candidate samples,
// classifies them (the paper's test, cheap rejections, the exact test) and ranks
// the force-closure ones by quality.
//
// Frames: O is the object frame (see object_model.h); P is the planning frame,
// in which the request gives the object's pose X_PO and the fingers' regions.
//
// Pipeline (Method::kExact), per drawn set:
//  1. the paper's sufficient test (four fingers; for five, the four-contact
//     subsets containing the thumb, since adding a contact keeps force closure);
//  2. for the sets it does not accept, cheap necessary conditions
//     (internal::IsCheaplyNotForceClosure): a set whose friction cones cannot make
//     some linear functional of the wrench negative is not force closure,
//     whatever the exact test would say;
//  3. the exact test (ForceClosureSolver) for the rest, lazily: only for the
//     sets whose upper bound of epsilon brings them to the top of the ranking
//     (below), since the others cannot rank whatever their verdict. A set whose
//     bound is negative has a wrench direction no contact can push along, so it
//     is not force closure either (counted with the cheap rejections).
//     PlanRequest::classify_all runs the exact test on every set instead.
// The paper's yes proves closure under circular friction cones. With linearised
// cones (exact.cone_edges > 0; inscribed pyramids, smaller than the circular
// cones) it proves nothing, so the sets it accepts go on through steps 2 and 3
// like the rest, and every grasp returned is closed under the model asked for.
// Method::kGeometric runs step 1 alone on every set, so its coplanar/antipodal/
// geometric counts are the paper's Table 1 columns; it needs circular cones.
// Ranking is best first on a cheap upper bound of epsilon (the descent of
// internal::CalcEpsilonUpperBound, resumed turn by turn): the set with the
// highest bound has its bound refined, or once refined its epsilon computed, by
// a search that stops early once it proves the set below the top_k-th epsilon
// found so far (near-duplicates counted, so a set proved below it may be
// searched again later). So epsilon is computed only for sets whose tight bounds
// reach the top; min_mu only for the returned ones (and ties with the last). The
// result is exactly a brute-force ranking's: every set classified, every epsilon
// computed, sorted (epsilon descending, then set), near-duplicates merged greedily.
//
// Determinism: set s is drawn from a counter-based generator seeded by (seed, s)
// (or, when the regions allow at most max_sets distinct sets, decoded from a
// seed-dependent bijection of s) and results are merged in set order, so without
// a time budget the result depends only on (object, request minus threads). With a time budget the number
// of sets drawn, hence the result, depends on the machine's speed.

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "grasp/contact.h"
#include "grasp/force_closure.h"
#include "grasp/geometric_test.h"
#include "grasp/object_model.h"

namespace grasp {

enum class Method {
  kGeometric,  ///< the paper's sufficient test alone (four or five fingers; circular cones only)
  kExact,      ///< the paper's test, cheap rejections, then the exact test
};

/// Parses "geometric" or "exact". @throws std::invalid_argument naming the text.
Method ParseMethod(const std::string& text);
const char* MethodName(Method method);

/// Longest finger name, bytes (graspd::MAX_FINGER_NAME_LENGTH).
inline constexpr std::size_t kMaxFingerNameBytes = 32;

/// Fewest and most fingers a request may have.
inline constexpr int kMinFingers = 2;
inline constexpr int kMaxFingers = 5;

/// Where one finger may touch, in the planning frame P.
struct FingerRegion {
  enum class Shape { kAnywhere, kBox, kSphere };
  /// Name, e.g. "thumb", "index": unique, and a readable name of at most
  /// kMaxFingerNameBytes (CheckReadableName).
  std::string finger;
  Shape shape{Shape::kAnywhere};
  Eigen::Vector3d box_min_P{Eigen::Vector3d::Zero()};  ///< kBox corners, metres (closed box)
  Eigen::Vector3d box_max_P{Eigen::Vector3d::Zero()};
  /// kSphere centre and radius (closed ball), metres, each coordinate and the
  /// radius at most kMaxCoordinate.
  Eigen::Vector3d center_P{Eigen::Vector3d::Zero()};
  double radius{0.0};
  /// Optional approach cone, used iff has_approach: the contact's inward normal
  /// (in P) must lie within approach_angle (radians, in [0, pi]) of approach_P
  /// (any non-zero vector; only its direction matters).
  bool has_approach{false};
  Eigen::Vector3d approach_P{Eigen::Vector3d::UnitZ()};
  double approach_angle{0.0};
};

/// `count` fingers that may each touch the whole surface, named thumb, index,
/// middle, ring, little (in that order). @throws std::invalid_argument unless
/// kMinFingers <= count <= kMaxFingers.
std::vector<FingerRegion> MakeUnconstrainedFingers(int count = 4);

/// Most worker threads a plan may ask for (PlanRequest::threads).
inline constexpr int kMaxPlanThreads = 1024;

struct PlanRequest {
  /// Pose of O in P. Its rotation must be orthonormal with det +1 (to 1e-6).
  Eigen::Isometry3d X_PO{Eigen::Isometry3d::Identity()};
  std::vector<FingerRegion> fingers;  ///< thumb first, 2..5 fingers
  double mu{0.5};                     ///< friction coefficient in [kMinFriction, kMaxFriction]
  /// Budget of contact sets drawn (> 0), at random with repetition. When the
  /// regions allow at most this many distinct sets (the product of the fingers'
  /// sample counts), and at most 2^32, each of them is drawn once instead
  /// (PlanStats::exhaustive). The seed then only orders them: it decides which
  /// are drawn when a budget cuts the search, and which of equal-epsilon grasps
  /// (the same points with fingers swapped) ranks first.
  std::int64_t max_sets{10000};
  /// Wall-time budget of the search and the ranking, from the start of Plan();
  /// <= 0 means none (NaN is an error). The search stops drawing sets once its
  /// time plus the first bounds of what it found (estimated from its own pace)
  /// reach 30% of it (checked every few hundred sets per worker; the first few
  /// hundred are drawn whatever the budget), leaving the rest for ranking; sets whose first
  /// bound the budget leaves no time for are not ranked (the first few hundred
  /// always are). Once it is spent, grasps whose epsilon is not yet computed are
  /// left out of the ranking, except that a first top_k are always evaluated
  /// (given the exact test first if they have not had it, in bound order, until
  /// as many have been found open as the first few hundred sets per thread that
  /// are always drawn), so a budget that found grasps among those returns some
  /// (fewer than top_k when near-duplicates are among those first ones).
  double time_budget_ms{0.0};
  /// A hard limit on the search and the ranking, ms from the start of Plan() (a
  /// service's deadline); <= 0: none (NaN is an error). The search paces itself
  /// to the smaller of it and time_budget_ms; once it is spent, the ranking
  /// returns the grasps evaluated by then, possibly none (no first top_k is
  /// insisted on: from 60% of the limit it stops refining bounds and evaluates
  /// the best-bounded sets in order, as once a time budget is spent, until a
  /// first top_k are evaluated if the limit leaves time (a time budget longer
  /// than that 60% is thus cut to it; a shorter one binds alone); the first
  /// bounds of sets not reached by then are left out; at 90% the ranking stops,
  /// leaving the rest for min_mu, and an epsilon search running then stops too,
  /// its set left out), min_mu is left NaN for returned grasps it still has no
  /// time for, and PlanStats::limit_cut says so. Plan() then overruns it by a first work item
  /// of sets and one first-bound block per worker at most, a few microseconds
  /// of an epsilon search, one min_mu, plus the final O(sets found) merging.
  /// A limit of a year or more is none.
  double hard_limit_ms{0.0};
  int top_k{10};                      ///< grasps returned (>= 1)
  std::uint64_t seed{1};              ///< same seed, same grasps, any thread count
  Method method{Method::kExact};
  /// Worker threads (1..kMaxPlanThreads) of the search and of the ranking's first bounds;
  /// at most one per 2048 sets to draw is used, since small searches run
  /// faster on fewer threads (PlanStats::threads). The rest of the ranking is
  /// one best-first pass on the calling thread.
  int threads{1};
  /// Run the exact test on every drawn set, so that PlanStats counts every
  /// force-closure set (PlanStats::unverified is 0). Off by default: the
  /// ranking then tests only the sets that could rank, which is what the grasps
  /// need (the same grasps either way) and half of a small request's time.
  bool classify_all{false};
  /// Cone model and L for the exact test and the quality measures;
  /// characteristic_length <= 0 means the object's (ObjectReport). cone_edges > 0
  /// (linearised cones) needs Method::kExact (see the pipeline above).
  ForceClosureOptions exact;
  GeometricOptions geometric;         ///< options of the paper's test
  /// Optional cancellation: when non-null and set (by any thread), the search
  /// stops at its next check (every few hundred sets per worker) and the ranking
  /// stops as a spent time budget does, so Plan() returns soon with what it has
  /// (possibly no grasps; PlanStats::cancelled says so). Not owned; must outlive
  /// the call.
  const std::atomic<bool>* cancel{nullptr};
};

struct PlannedContact {
  std::string finger;
  /// Surface point in O (the object's own coordinates, NOT relative to the
  /// centroid) and inward unit normal in O.
  Eigen::Vector3d p_OC, n_O;
  Eigen::Vector3d p_PC, n_P;  ///< the same in the planning frame
  std::int32_t triangle{-1};  ///< source triangle, -1 for primitives
  std::int32_t sample{-1};    ///< index into ObjectModel::samples()
};

struct PlannedGrasp {
  int rank{0};            ///< 1-based
  double epsilon{0.0};    ///< Ferrari-Canny, torques about the centroid, see force_closure.h
  /// Smallest closing friction; NaN if the solver found none, or if a hard
  /// budget ran out before it was computed.
  double min_mu{0.0};
  /// Accepted by the paper's test (a proof of closure under circular cones; with
  /// linearised ones the grasp was also given the exact test with them).
  bool geometric{false};
  std::int64_t set{0};    ///< index of the drawn set (reproduce with the same seed)
  std::vector<PlannedContact> contacts;  ///< one per finger, in request order
};

/// Per-stage counts. Stages form a funnel under Method::kExact (with circular
/// cones; for linearised ones see the end):
/// sets -> (paper's test: coplanar, antipodal, geometric yes) -> cheap_rejected
/// among the rest -> unverified (never given the exact test: their epsilon
/// bound could not rank) -> exact yes among the rest. So sets = geometric +
/// cheap_rejected + unverified + exact + exact "no", force_closure = geometric +
/// exact is the number of sets KNOWN to be force closure, and coplanar/antipodal
/// do not depend on the method. cheap_rejected includes sets whose epsilon bound
/// went negative; it, exact and unverified depend on top_k unless
/// PlanRequest::classify_all (then unverified is 0 and the counts are complete).
/// cheap_rejected also counts sets with two fingers closer than
/// kDuplicateFraction * L to each other (one spot, not two contacts), under
/// either method, after the paper's test's coplanar/antipodal counts but never
/// in geometric; such sets are never returned.
/// Under kGeometric nothing else is cheaply rejected, nothing is unverified and
/// exact is 0.
/// With linearised cones (exact.cone_edges > 0) the paper's yes decides nothing:
/// geometric still counts it (the Table 1 column), but those sets also go down
/// the funnel (cheap_rejected, unverified, exact), and force_closure = exact.
/// coplanar/antipodal are counted for four and five fingers only (five: all
/// points coplanar / some thumb subset antipodal).
struct PlanStats {
  std::int64_t sets{0}, cheap_rejected{0}, coplanar{0}, antipodal{0}, geometric{0}, exact{0};
  std::int64_t unverified{0};     ///< left without a verdict, see above
  std::int64_t force_closure{0};  ///< geometric + exact (exact alone with linearised cones)
  /// Known force-closure sets left after merging near-duplicates, counted in
  /// draw order (the returned grasps are merged in quality order; the counts
  /// agree up to the order-dependence of greedy merging). -1: not counted, as
  /// the time budget or the hard limit ran out first (or Plan() was cancelled).
  std::int64_t unique{0};
  /// Epsilon searches run on force-closure sets: only for sets whose cheap upper
  /// bound could still rank; those that prove a set below the current top_k stop
  /// early (and such a set may be searched once more), so this can exceed
  /// force_closure.
  std::int64_t epsilons{0};
  /// Wall times in ms: candidate lists; drawing, tests and epsilon of the
  /// force-closure sets; merging, sorting and min_mu; all of Plan().
  double sample_ms{0}, classify_ms{0}, rank_ms{0}, total_ms{0};
  int threads{0};  ///< worker threads used
  /// The regions allow at most max_sets (and 2^32) distinct sets, so the search
  /// enumerated them instead of drawing max_sets at random: each is drawn at most
  /// once, and all of them unless search_cut.
  bool exhaustive{false};
  /// When exhaustive, the number of distinct sets (sets equals it unless
  /// search_cut); 0 otherwise.
  std::int64_t distinct_sets{0};
  /// The time budget, the hard limit or cancel stopped the search before it had
  /// drawn all its sets (max_sets, or distinct_sets when exhaustive).
  bool search_cut{false};
  /// PlanRequest::hard_limit_ms ended the ranking (or min_mu) before it was done,
  /// at its 90% or by its 60% evaluate share (see there): grasps may be missing,
  /// not certainly the best drawn, or lack min_mu.
  bool limit_cut{false};
  /// PlanRequest::cancel was set when Plan() returned: counts and grasps may be
  /// partial.
  bool cancelled{false};
};

struct PlanResult {
  std::vector<PlannedGrasp> grasps;  ///< best first, at most top_k
  PlanStats stats;
};

/// Two grasps whose contacts are, finger by finger, within this fraction of the
/// object's characteristic length of each other are merged (the better is kept).
inline constexpr double kDuplicateFraction = 0.01;

/// Checks a request against an object. @throws std::invalid_argument naming the
/// field: friction, finger count, region shape, empty region ("finger 'index'
/// region contains no surface sample"), budgets, rotation of X_PO (e.g. built
/// from a non-unit quaternion), threads, method vs finger count.
void ValidatePlanRequest(const ObjectModel& object, const PlanRequest& request);

/// ValidatePlanRequest's checks of PlanRequest::X_PO: finite, a rotation to
/// 1e-6 (orthonormal, det +1), last row [0 0 0 1], translation within
/// kMaxCoordinate. @throws std::invalid_argument naming what is wrong.
void ValidatePlanningPose(const Eigen::Isometry3d& X_PO);

/// Its rotation check alone: R_PO orthonormal with det +1, to 1e-6 (a scaled,
/// sheared or mirrored matrix, or one with NaN, is refused). @throws
/// std::invalid_argument with both measures.
void ValidatePlanningRotation(const Eigen::Matrix3d& R_PO);

/// ValidatePlanRequest's checks that need no object: all but the empty-region
/// one, which scans every surface sample (milliseconds on a large object; Plan()
/// makes it anyway). For a receiver that must not stall on it. @throws as
/// ValidatePlanRequest.
void ValidatePlanRequestFields(const PlanRequest& request);

/// Plan()'s per-thread solver scratch (as MuJoCo's mjData to its mjModel): a
/// caller that plans repeatedly keeps one per thread and passes it, so the
/// solvers' buffers (~18 MB of address space each, one per search thread) are allocated once
/// rather than per plan. Not thread-safe: one plan at a time. Move-only.
class PlanScratch {
 public:
  PlanScratch() = default;
  PlanScratch(PlanScratch&&) noexcept = default;
  PlanScratch& operator=(PlanScratch&&) noexcept = default;

  /// Solvers built so far (grows to the most threads a plan used).
  int solver_count() const { return static_cast<int>(solvers_.size()); }
  /// Counters of solver i < solver_count(), summed over the plans it served
  /// (solver 0 also runs the ranking); for tests and benchmarks.
  const ForceClosureStats& solver_stats(int i) const { return solvers_.at(static_cast<std::size_t>(i)).stats(); }

 private:
  friend PlanResult Plan(const ObjectModel& object, const PlanRequest& request, PlanScratch* scratch);
  std::vector<ForceClosureSolver> solvers_;
};

/// Plans, reusing `scratch` (nullptr: a fresh one for this call). The result
/// does not depend on the scratch's history.
/// @throws std::invalid_argument as ValidatePlanRequest.
PlanResult Plan(const ObjectModel& object, const PlanRequest& request, PlanScratch* scratch);
/// Plans with a fresh scratch.
PlanResult Plan(const ObjectModel& object, const PlanRequest& request);

/// "N of M sets" (M the request's max_sets) or, when exhaustive, "N of D distinct
/// sets": how much a cut search drew, for messages.
std::string FormatSetsDrawn(const PlanStats& stats, std::int64_t max_sets);

/// True when `p_P` and inward normal `n_P` (planning frame) satisfy `region`.
bool RegionContains(const FingerRegion& region, const Eigen::Vector3d& p_P,
                    const Eigen::Vector3d& n_P);

namespace internal {

/// The unit vector along `v` (finite, non-zero), scaled by its largest component
/// before normalising so that no length from 1e-310 to 1e308 overflows or
/// underflows (an approach direction's length does not matter).
Eigen::Vector3d UnitDirection(const Eigen::Vector3d& v);

/// Cheap NECESSARY conditions for force closure, on circular cones with each
/// contact's mu (so also valid for the inscribed linearised cones). Returns true
/// only for grasps that are certainly not force closure. Force closure means the
/// contact wrenches span all of R^6 positively, so every non-zero linear
/// functional phi of the wrench must take a negative value on some contact's
/// cone. Two families of phi are tried:
///  - net force along -d, d the normalised sum of the normals: cone i yields only
///    f.d >= 0 iff n_i.d >= sin(atan(mu_i));
///  - moment about the line through contacts i and j (direction a): contact k
///    contributes f.m_k with m_k = a x (p_k - p_i), one-signed over its cone iff
///    |n_k.m_k| >= sin(atan(mu_k)) |m_k|; contacts on the line contribute 0.
///    (This rejects every two-contact grasp: nothing resists torque about the
///    line joining two point contacts.)
/// A set is rejected when, for one phi, every cone is on the same closed side.
bool IsCheaplyNotForceClosure(const Grasp& grasp);

/// Cheap upper bound of the Ferrari-Canny epsilon of `grasp` (circular cones, so
/// also a bound for linearised ones), torques divided by `characteristic_length`
/// (> 0): epsilon = min over unit u in R^6 of the support function h_W(u), so h_W
/// at any u bounds it. h_W is minimised approximately by at most `iterations`
/// projected subgradient steps (~40 ns each for four contacts) from each of the
/// `starts` (1..kMaxStarts) best start directions in turn: the 12 coordinate directions
/// and, for each pair of contacts, +- the moment about the line through them
/// (which only the other contacts resist). With a finite `stop_below` the steps
/// are Polyak's toward that level, and the descent stops once the bound is
/// below it.
double CalcEpsilonUpperBound(const Grasp& grasp, double characteristic_length, int iterations,
                             double stop_below = -std::numeric_limits<double>::infinity(),
                             int starts = 1);

/// The state of CalcEpsilonUpperBound's descent, so that it can be run in
/// pieces: the ranking refines a set's bound only as far as its turn needs.
struct UpperBoundSearch {
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  static constexpr int kAxes = 12;      ///< the +-coordinate directions of R^6
  static constexpr int kMaxStarts = 12;  ///< most starts of one descent
  Vector6d u{Vector6d::Zero()};     ///< current point of the descent (unit)
  double upper{std::numeric_limits<double>::infinity()};  ///< best h so far (unpadded)
  int start{0}, start_count{1};     ///< current start and number of starts
  int iteration{0};                 ///< steps taken from the current start
  std::array<std::uint8_t, kMaxStarts> order{};  ///< start directions, best first
  bool done() const { return start >= start_count; }
  /// `upper` with the margin for rounding: a valid upper bound of epsilon.
  double padded_upper() const;
};

/// CalcEpsilonUpperBound in two parts. Start evaluates the axes and picks the
/// `starts` best; Continue takes at most `max_steps` more steps (each one
/// evaluation of h; `iterations` per start) toward `stop_below` and returns the
/// padded bound, as CalcEpsilonUpperBound would after the same steps.
void StartEpsilonUpperBound(const Grasp& grasp, double characteristic_length, int starts,
                            UpperBoundSearch* search);
double ContinueEpsilonUpperBound(const Grasp& grasp, double characteristic_length,
                                 int iterations, double stop_below, int max_steps,
                                 UpperBoundSearch* search);

/// The search's running estimate of what one first bound costs, from bounds it
/// times (one per 64 sets found) on any of its threads. A thread
/// preempted while timing measures the scheduler, milliseconds for a bound of
/// about a microsecond, and the estimate stands for every set found: one such
/// sample ended a 1 s search after 16 ms (9,000 sets instead of 300,000). So a
/// sample counts for at most kMaxRatio times the fastest timed before it, and the
/// first, with nothing to compare it to, only sets that fastest. Thread-safe.
class BoundCostEstimate {
 public:
  // Measured on the paper's sphere: ~0.45 us fastest, ~0.6 us mean, and about 5
  // in 4000 above 16x (17 us to 0.3 ms: interrupts and preemptions, not bounds).
  static constexpr std::int64_t kMaxRatio = 16;

  /// Adds a bound timed at `ns` nanoseconds (ignored unless > 0: a zero would
  /// cap every later sample at 0).
  void Add(std::int64_t ns);
  /// Samples counted (the first one timed is not).
  std::int64_t count() const { return counted_.load(std::memory_order_relaxed); }
  /// Mean of the counted samples, ns; 0 before any.
  double mean_ns() const;

 private:
  std::atomic<std::int64_t> fastest_ns_{0};  // 0 before the first sample
  std::atomic<std::int64_t> counted_{0};
  std::atomic<std::int64_t> sum_ns_{0};
};

}  // namespace internal
}  // namespace grasp
