#include "grasp/contact.h"

#include "grasp/internal/error_format.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace grasp {
namespace {

// Below the smallest normal double, dividing by the length loses the direction.
constexpr double kMinNormalLength = std::numeric_limits<double>::min();
// Normals stored in a Contact are unit to within this.
constexpr double kUnitTolerance = 1e-9;

using internal::FormatVector;

void CheckFinite(const Eigen::Vector3d& v, const std::string& what, const char* field) {
  if (!v.allFinite()) {
    throw std::invalid_argument(what + ": " + field + " " + FormatVector(v) +
                                " has a NaN or infinite coordinate");
  }
}

void CheckReach(const Eigen::Vector3d& p, const std::string& what) {
  if (p.lpNorm<Eigen::Infinity>() > kMaxCoordinate) {
    throw std::invalid_argument(what + ": point " + FormatVector(p) + " is farther than " +
                                internal::FormatNumber(kMaxCoordinate) +
                                " m from the reference point");
  }
}

}  // namespace

void ValidateFriction(double mu, const std::string& what) {
  if (!std::isfinite(mu) || !(mu >= kMinFriction) || mu > kMaxFriction) {
    throw std::invalid_argument(what + ": mu " + internal::FormatNumber(mu) + " is not a friction coefficient in [" +
                                internal::FormatNumber(kMinFriction) + ", " + internal::FormatNumber(kMaxFriction) +
                                "]");
  }
}

Contact MakeContact(const Eigen::Vector3d& p_OC, const Eigen::Vector3d& normal_O, double mu,
                    const std::string& what) {
  CheckFinite(p_OC, what, "point");
  CheckFinite(normal_O, what, "normal");
  CheckReach(p_OC, what);
  // stableNorm: a normal like [-1e200, 0, 0] is valid and must not overflow.
  const double length = normal_O.stableNorm();
  if (!(length > kMinNormalLength) || !std::isfinite(length)) {
    throw std::invalid_argument(what + ": normal " + FormatVector(normal_O) +
                                " is zero or too short to give a direction");
  }
  ValidateFriction(mu, what);
  Contact contact;
  contact.p_OC = p_OC;
  contact.n_O = normal_O / length;
  contact.mu = mu;
  return contact;
}

void ValidateContact(const Contact& contact, const std::string& what) {
  CheckFinite(contact.p_OC, what, "point");
  CheckFinite(contact.n_O, what, "normal");
  CheckReach(contact.p_OC, what);
  if (std::abs(contact.n_O.norm() - 1.0) > kUnitTolerance) {
    throw std::invalid_argument(what + ": normal " + FormatVector(contact.n_O) +
                                " is not of unit length (build contacts with MakeContact)");
  }
  ValidateFriction(contact.mu, what);
}

Grasp::Grasp(std::span<const Contact> contacts, const std::string& what) {
  if (contacts.size() < 2 || contacts.size() > static_cast<std::size_t>(kMaxContacts)) {
    throw std::invalid_argument(what + ": has " + std::to_string(contacts.size()) +
                                " contacts; between 2 and " + std::to_string(kMaxContacts) +
                                " are supported");
  }
  for (std::size_t i = 0; i < contacts.size(); ++i) {
    ValidateContact(contacts[i], what + ", contact " + std::to_string(i));
    contacts_[i] = contacts[i];
  }
  size_ = static_cast<int>(contacts.size());
}

Grasp Grasp::WithFriction(double mu) const {
  ValidateFriction(mu, "friction override");
  Grasp copy = *this;
  for (int i = 0; i < size_; ++i) copy.contacts_[static_cast<std::size_t>(i)].mu = mu;
  return copy;
}

}  // namespace grasp
