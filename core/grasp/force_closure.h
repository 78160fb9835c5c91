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

#include <cstdint>
#include <memory>

#include "grasp/contact.h"

namespace grasp {

struct ForceClosureOptions {
  /// 0: exact circular cones (the default). N >= 3 (up to kMaxConeEdges): inscribed
  /// N-edge pyramids.
  int cone_edges{0};
  /// Characteristic length L in metres dividing torques. <= 0 means "use the
  /// largest contact distance from the reference point of each grasp".
  double characteristic_length{0.0};
};

inline constexpr int kMaxConeEdges = 64;

/// Validates options. @throws std::invalid_argument naming the bad field and value.
void ValidateForceClosureOptions(const ForceClosureOptions& options);

/// Quality of one grasp.
struct GraspQuality {
  /// Ferrari-Canny epsilon: radius of the largest origin-centred ball inside W,
  /// in units of force per unit of total (summed) contact force magnitude
  /// (dimensionless since torques are divided by L). 0 when not force closure.
  double epsilon{0.0};
  /// Smallest friction coefficient, applied to every contact alike, at which the
  /// grasp is still force closure under the chosen cone model. NaN when the grasp
  /// is not force closure at its own friction.
  double min_mu{0.0};
};

namespace internal {
struct ForceClosureScratch;
}  // namespace internal

/// Solver with preallocated per-worker scratch: construct one per thread and reuse
/// it; its Calc* methods do not allocate. Not thread-safe; cheap to move.
class ForceClosureSolver {
 public:
  /// @throws std::invalid_argument on bad options (see ValidateForceClosureOptions).
  explicit ForceClosureSolver(const ForceClosureOptions& options = {});
  ~ForceClosureSolver();
  ForceClosureSolver(ForceClosureSolver&&) noexcept;
  ForceClosureSolver& operator=(ForceClosureSolver&&) noexcept;

  const ForceClosureOptions& options() const { return options_; }

  /// The exact verdict, each contact with its own mu.
  bool CalcForceClosure(const Grasp& grasp);
  /// Ferrari-Canny epsilon (0 if not force closure).
  double CalcEpsilon(const Grasp& grasp);
  /// Smallest common friction coefficient that keeps force closure (NaN if none <=
  /// the grasp's own largest mu).
  double CalcMinFriction(const Grasp& grasp);
  GraspQuality CalcQuality(const Grasp& grasp);

 private:
  ForceClosureOptions options_;
  std::unique_ptr<internal::ForceClosureScratch> scratch_;
};

}  // namespace grasp
