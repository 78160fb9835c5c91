#pragma once
// The sufficient four-finger force-closure test of Liu, Jiang & Cheng, "A Fast
// Grasp Planning Algorithm for Humanoid Robot Hands", Biomimetics 9(10):599, 2024
// (Section 3), with the equations as restored in the project's reading notes.
//
// Contact 0 is the thumb (the paper's P1), contacts 1..3 are P2..P4. The test is
// SUFFICIENT only: a "yes" is always force closure under the grasp's circular
// friction cones (not under a linearised model's inscribed pyramids, which are
// smaller), a "no" means "not shown", and the result names the step that gave up.
// The paper's three-point condition (eqs. 25-26) fixes the force directions to the
// projected normals and so cannot guarantee concurrent lines of action; by default
// each plane's verdict is therefore confirmed by an exact planar check within the
// friction fans (see GeometricOptions::confirm_three_point), which keeps the test
// sound.
//
// Steps, in the paper's order (the first failing one is reported):
//  1. coplanarity rejection (Sec. 2.3);
//  2. antipodal pre-filter: the thumb's solid friction cone meets the closed
//     triangle P2P3P4 (Sec. 2.2), decided exactly;
//  3. for each contact plane P123, P124, P134 in turn: at least two contacts whose
//     cones cut the plane in a friction fan (eqs. 7-9), then two-point (eq. 13) or
//     three-point (eqs. 25-26) planar equilibrium.

#include <string>

#include <Eigen/Core>

#include "grasp/contact.h"

namespace grasp {

/// The step of the paper's test that decided the grasp.
enum class GeometricStep {
  kAccepted,             ///< all three contact planes are in planar force closure
  kNotFourContacts,      ///< the test is defined for exactly four contacts
  kCoplanar,             ///< the four points are (numerically) coplanar (Sec. 2.3)
  kNotAntipodal,         ///< the thumb's cone misses triangle P2P3P4 (Sec. 2.2)
  kNoFrictionFan,        ///< fewer than two cones meet a contact plane (eqs. 7-9)
  kNoPlanarEquilibrium,  ///< neither two- nor three-point equilibrium (eqs. 13, 25-26)
};

struct GeometricOptions {
  /// Relative coplanarity tolerance: the points are coplanar when
  /// |(P2-P1) x (P3-P1) . (P4-P1)| <= coplanar_tolerance * s^3, where s is the
  /// longest distance between two of the points. Finite and >= 0.
  double coplanar_tolerance{1e-9};
  /// When true (the default), a plane accepted by the paper's simplified
  /// three-point condition is confirmed by an exact check that forces inside the
  /// three friction fans can balance every in-plane wrench. When false, the
  /// condition is used as printed; its planar step can then accept a plane that
  /// is not in planar closure (no three-dimensional counterexample is known, but
  /// none is ruled out), and it exists only so that benchmarks can report how
  /// often the paper's shortcut errs.
  bool confirm_three_point{true};
};

/// @throws std::invalid_argument naming the field and value when
///         coplanar_tolerance is negative, NaN or infinite.
void ValidateGeometricOptions(const GeometricOptions& options);

struct GeometricResult {
  bool force_closure{false};  ///< the paper's verdict ("yes" is certain)
  bool coplanar{false};       ///< the four points are coplanar
  bool antipodal{false};      ///< the thumb's friction cone meets triangle P2P3P4
  GeometricStep rejected_by{GeometricStep::kNotFourContacts};  ///< kAccepted on yes
  int plane{-1};  ///< 0, 1, 2 for P123, P124, P134 when a plane step rejected; else -1

  /// Short machine-friendly name of the deciding step: "accepted", "not_four_contacts",
  /// "coplanar", "antipodal", "friction_fan:P124", "equilibrium:P134", ...
  std::string RejectedByName() const;
};

/// Runs the paper's test. No heap allocation. `grasp` is assumed valid (it is, if
/// built through Grasp's constructor); each contact's own mu is used. `coplanar`
/// and `antipodal` are filled for every four-contact grasp, even when an earlier
/// step rejected it. A grasp of other than four contacts gives kNotFourContacts.
/// @throws std::invalid_argument on bad options (see ValidateGeometricOptions).
GeometricResult CalcGeometricForceClosure(const Grasp& grasp,
                                          const GeometricOptions& options = {});

namespace internal {

/// Which test found that a cone meets a triangle (the first that fires, in the
/// order vertex, axis, edge), or kNone.
enum class ConeTriangleHit { kNone, kVertex, kAxis, kEdge };

/// Decides exactly (up to rounding) whether the solid single-nappe circular cone
/// with apex p_A, unit axis n_A and half-angle theta, given as cos^2(theta) in
/// (0, 1), meets the closed triangle abc (which may be degenerate). Exposed for
/// tests of the antipodal step.
ConeTriangleHit CalcConeTriangleHit(const Eigen::Vector3d& p_A, const Eigen::Vector3d& n_A,
                                    double cos2_theta, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace internal
}  // namespace grasp
