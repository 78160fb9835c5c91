#pragma once
// Exact force-closure test and grasp quality measures for 2..kMaxContacts point
// contacts with Coulomb friction.
//
// Wrench model. Contact i at p_i (relative to the torque reference point, metres)
// applying force f contributes the wrench w = (f, p_i x f / L) in R^6, where L is
// the characteristic length (metres) that makes torques commensurate with forces.
// Primitive wrenches are those of UNIT forces on the friction cone's boundary:
// with exact cones the whole circle of such forces, with linearised cones the N
// edges of the inscribed N-sided pyramid (so a linearised "yes" is never wrong for
// the circular cone, and its effective friction is mu*cos(pi/N)).
//
// Force closure (Salisbury): the primitive wrenches positively span R^6, i.e. the
// origin is interior to their convex hull W.
//
// How the verdict is decided, and its tolerance. (1) The contacts' wrenches must
// span R^6: a diagonally pivoted LDL^T of M = sum_i G_i G_i^T (G_i = [I; [p_i]x/L])
// must have smallest/largest pivot > kRankTolerance (two contacts, or contacts on
// one line, never pass). (2) c, the centroid of the primitive set, is interior to
// W; the grasp is force closure iff the point q = -kVerdictMargin * max(|c|,
// 1e-3) * c/|c|, slightly beyond the origin on the ray from c, lies in W,
// decided by a minimum-norm-point (GJK) iteration on W's support function that
// ends with either a 6-simplex of primitive wrenches containing q or a
// separating hyperplane. So a "yes" means the origin is interior with a depth of
// at least |q| along that ray; grasps closer than that to the boundary are
// called "no" (the floor of 1e-3 keeps q off rounding level when c is tiny, as
// for antipodal pairs). Its effect on the
// verdict is far below 1% of mu (tests find min_mu of a case known in closed form
// to 1e-3 and agree with an LP reference on thousands of random grasps). When q
// falls (structurally: two contacts' wrench subspaces share a line, so many sets of
// primitive wrenches span hyperplanes through the origin) into a flat simplex, the
// two points q +- 0.1|q| e off that simplex's span are tested instead (both inside
// means q inside). Runs that hit the iteration cap, or stall on the boundary in
// rounding, answer "no" and are counted in stats().undecided.
//
// Epsilon: an expanding polytope (EPA) inside W, refined at its facet closest to
// the origin with W's support point in that facet's normal direction, until the
// support value (an upper bound of epsilon) is within a relative
// kEpsilonRelTol* of the facet's offset (a lower bound). With linearised cones W
// is the polytope of the N-edge pyramids' edge wrenches, so that epsilon is smaller
// than the exact-cone one.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>

#include "grasp/contact.h"

namespace grasp {

struct ForceClosureOptions {
  /// 0: exact circular cones (the default). N >= 3 (up to kMaxConeEdges): inscribed
  /// N-edge pyramids.
  int cone_edges{0};
  /// Characteristic length L in metres dividing torques, in
  /// [kMinCharacteristicLength, kMaxCharacteristicLength]. <= 0 means "use the
  /// largest contact distance from the reference point of each grasp".
  double characteristic_length{0.0};
};

inline constexpr int kMaxConeEdges = 64;
/// Range of a given characteristic length, metres: beyond it torques / L
/// overflow or vanish in rounding against forces, and every epsilon is 0.
inline constexpr double kMinCharacteristicLength = 1e-6;
inline constexpr double kMaxCharacteristicLength = kMaxCoordinate;

/// Validates options. @throws std::invalid_argument naming the bad field and value.
void ValidateForceClosureOptions(const ForceClosureOptions& options);

/// Quality of one grasp.
struct GraspQuality {
  /// Ferrari-Canny epsilon: radius of the largest origin-centred ball inside W.
  /// Unit: wrench norm (|(f, tau/L)|, newtons) resisted per newton of total
  /// (summed) contact force magnitude, hence dimensionless. 0 when not force
  /// closure. A lower bound (to rounding): the true value lies in
  /// [epsilon, epsilon_upper].
  double epsilon{0.0};
  /// Upper bound of the Ferrari-Canny epsilon: 0 when not force closure, +inf in
  /// the rare runs that stopped before any bound (see stats().epsilon_capped).
  double epsilon_upper{0.0};
  /// Smallest friction coefficient (dimensionless), applied to every contact
  /// alike, at which the grasp is still force closure under the chosen cone model
  /// (linearised cones need up to 1/cos(pi/N) more than exact ones). NaN when the
  /// grasp is not force closure at its own friction. See kMinFrictionFloor.
  double min_mu{0.0};
};

/// The verdict's relative margin along the ray from the centroid (see above).
inline constexpr double kVerdictMargin = 1e-6;
/// Smallest accepted pivot ratio of M (see above).
inline constexpr double kRankTolerance = 1e-9;
/// Cap of minimum-norm-point iterations per verdict.
inline constexpr int kMaxVerdictIterations = 200;
/// Relative gap (upper - lower) / lower at which the epsilon search stops:
/// linearised cones are polytopes, solved to rounding; circular cones are curved
/// and would need ever more vertices.
inline constexpr double kEpsilonRelTolLinearised = 1e-6;
inline constexpr double kEpsilonRelTolExact = 1e-3;
/// min_mu is searched by bisection on log(mu) in [MinFrictionFloor(mu_max),
/// mu_max] (mu_max the grasp's largest mu) to a relative precision of
/// kMinFrictionRelPrecision; the value returned is the upper end of the final
/// bracket, so the grasp is force closure at it. A grasp still closed at the floor
/// returns the floor (it closes with any friction down to there).
inline constexpr double kMinFrictionFloor = 1e-4;
inline constexpr double kMinFrictionRelPrecision = 1e-4;
/// The floor of min_mu's search: kMinFrictionFloor * mu_max, but never below
/// kMinFriction, so that a min_mu can be given back as a friction coefficient
/// and no verdict is made where rounding decides.
inline double MinFrictionFloor(double mu_max) { return std::max(kMinFriction, kMinFrictionFloor * mu_max); }

/// Counters, for tests and benchmarks.
struct ForceClosureStats {
  std::int64_t verdicts{0};   ///< CalcForceClosure-type decisions made
  std::int64_t undecided{0};  ///< of which answered "no" on the iteration cap or a stall
  std::int64_t epsilons{0};   ///< epsilon searches run on force-closure grasps
  std::int64_t epsilon_capped{0};  ///< of which stopped on capacity or degeneracy
  std::int64_t epsilon_timed_out{0};  ///< of which stopped at the caller's stop_at
};

namespace internal {
struct ForceClosureScratch;
}  // namespace internal

/// Solver with preallocated per-worker scratch (about 18 MB of address space,
/// touched only as far as a search needs; built once, ~20-40 us):
/// construct one per thread and reuse it; its Calc* methods do not allocate.
/// Not thread-safe; cheap to move (a moved-from solver must not be used).
/// `grasp` arguments are assumed valid (as built by Grasp's constructor).
class ForceClosureSolver {
 public:
  /// @throws std::invalid_argument on bad options (see ValidateForceClosureOptions).
  explicit ForceClosureSolver(const ForceClosureOptions& options = {});
  ~ForceClosureSolver();
  ForceClosureSolver(ForceClosureSolver&&) noexcept;
  ForceClosureSolver& operator=(ForceClosureSolver&&) noexcept;

  const ForceClosureOptions& options() const { return options_; }
  /// Replaces the options, keeping the scratch (results then depend on the new
  /// options only). @throws std::invalid_argument as the constructor.
  void set_options(const ForceClosureOptions& options);

  /// The exact verdict, each contact with its own mu. ~2 us for four contacts
  /// with exact cones, ~3 us with 32 edges (one core).
  bool CalcForceClosure(const Grasp& grasp);
  /// Ferrari-Canny epsilon (0 if not force closure), the lower bound of
  /// GraspQuality::epsilon.
  double CalcEpsilon(const Grasp& grasp);
  /// Smallest common friction coefficient that keeps force closure (NaN if none <=
  /// the grasp's own largest mu).
  double CalcMinFriction(const Grasp& grasp);
  /// Epsilon with both bounds, plus min_mu. Epsilon costs tens of microseconds
  /// (more with exact cones), min_mu about 20 verdicts near the boundary.
  GraspQuality CalcQuality(const Grasp& grasp);
  /// Epsilon as CalcEpsilon(), unless the search proves first that it is below
  /// `threshold`: then *below is set and the value returned is an upper bound of
  /// epsilon that is < threshold (cheaper: for ranking, where only grasps that
  /// can reach a threshold need their epsilon). The search starts with the exact
  /// verdict; when `closed` is non-null it receives it (false: not force closure,
  /// 0 returned and *below false), so a caller need not decide it beforehand.
  /// The search also gives up once the steady clock passes `stop_at` (a caller's
  /// deadline, looked at every few microseconds of search): then *timed_out (if
  /// non-null) is set, *below is false, and the value returned is only a lower
  /// bound of epsilon, short of the usual precision. `below` must not be null.
  double CalcEpsilonUnlessBelow(const Grasp& grasp, double threshold, bool* below,
                                bool* closed = nullptr,
                                std::chrono::steady_clock::time_point stop_at =
                                    std::chrono::steady_clock::time_point::max(),
                                bool* timed_out = nullptr);

  const ForceClosureStats& stats() const;
  void ResetStats();

 private:
  double CalcEpsilonBounds(const Grasp& grasp, double* upper,
                           double stop_below = -std::numeric_limits<double>::infinity(),
                           bool* below = nullptr, bool* closed = nullptr,
                           std::chrono::steady_clock::time_point stop_at =
                               std::chrono::steady_clock::time_point::max(),
                           bool* timed_out = nullptr);

  ForceClosureOptions options_;
  std::unique_ptr<internal::ForceClosureScratch> scratch_;
};

}  // namespace grasp
