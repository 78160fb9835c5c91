#pragma once
// Point contacts with Coulomb friction, and grasps made of them.
//
// Conventions used throughout graspd's core:
//  - Frame O is the object frame. Contact positions p_OC are expressed in O and
//    measured from the point about which torques are taken (the object's centroid
//    for grasps produced by the planner), in metres.
//  - Contact normals n_O are unit vectors pointing INTO the object (the paper's
//    convention): a finger pushes along +n.
//  - mu is the Coulomb friction coefficient (dimensionless, in [kMinFriction,
//    kMaxFriction] = [1e-4, 1000]). The friction cone is circular with half-angle atan(mu).

#include <array>
#include <cstddef>
#include <span>
#include <string>

#include <Eigen/Core>

namespace grasp {

/// Largest number of contacts any test in the core accepts.
inline constexpr int kMaxContacts = 8;
/// Largest friction coefficient accepted. Beyond it the cone is numerically a
/// half-space (cos(atan(mu)) < 1e-3) and no physical contact behaves so.
inline constexpr double kMaxFriction = 1000.0;
/// Smallest friction coefficient accepted. The friction cones are then so thin
/// that rounding, not the contacts, decides force closure (four contacts on two
/// faces of a box were called closed at mu 1e-12, with epsilon 0); no physical
/// contact has so little; min_mu's search stops at it too (MinFrictionFloor).
inline constexpr double kMinFriction = 1e-4;
/// Largest contact distance from the reference point accepted, in metres; it keeps
/// every product the tests form far from overflow.
inline constexpr double kMaxCoordinate = 1e6;

/// @throws std::invalid_argument naming `what` unless mu is in [kMinFriction,
/// kMaxFriction].
void ValidateFriction(double mu, const std::string& what);

/// One point contact with friction. Construct through MakeContact() to get a
/// validated, normalised contact; the fields are public for cheap reads.
struct Contact {
  Eigen::Vector3d p_OC{Eigen::Vector3d::Zero()};  ///< position in O, metres
  Eigen::Vector3d n_O{Eigen::Vector3d::UnitZ()};  ///< inward unit normal in O
  double mu{0.5};                                 ///< friction coefficient
};

/// Builds a contact from a position, an inward normal of any non-zero finite length
/// (normalised here) and a friction coefficient.
/// @throws std::invalid_argument naming `what` (e.g. "grasp 3, contact 1") and the
///         field when a coordinate is NaN or infinite, the point is farther than
///         kMaxCoordinate, the normal is zero, or mu is not in [kMinFriction, kMaxFriction].
Contact MakeContact(const Eigen::Vector3d& p_OC, const Eigen::Vector3d& normal_O,
                    double mu, const std::string& what = "contact");

/// A set of 2..kMaxContacts contacts, stored inline (no heap) so that grasps can
/// be copied into per-worker scratch freely. For the paper's four-finger test,
/// contact 0 is the thumb.
class Grasp {
 public:
  Grasp() = default;

  /// Copies `contacts` in. @throws std::invalid_argument naming `what` when there
  /// are fewer than 2 or more than kMaxContacts contacts, or when a contact is
  /// invalid (see ValidateContact()).
  explicit Grasp(std::span<const Contact> contacts, const std::string& what = "grasp");

  int size() const { return size_; }
  const Contact& operator[](int i) const { return contacts_[static_cast<std::size_t>(i)]; }
  Contact& operator[](int i) { return contacts_[static_cast<std::size_t>(i)]; }
  std::span<const Contact> contacts() const {
    return {contacts_.data(), static_cast<std::size_t>(size_)};
  }

  /// Returns a copy whose every contact has friction coefficient `mu`.
  Grasp WithFriction(double mu) const;

 private:
  std::array<Contact, kMaxContacts> contacts_{};
  int size_{0};
};

/// Checks an already built contact (normal of unit length, finite values, mu in
/// [kMinFriction, kMaxFriction]).
/// @throws std::invalid_argument naming `what` and the offending field and value.
void ValidateContact(const Contact& contact, const std::string& what);

}  // namespace grasp
