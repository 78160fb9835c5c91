#pragma once
// Wrench space of a grasp: per-contact data precomputed once per grasp and the
// support function of the set of unit primitive wrenches (see force_closure.h).
// Header-only; used by the force-closure solver and by tests.

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "grasp/contact.h"

namespace grasp::internal {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

inline constexpr int kMaxWrenchConeEdges = 64;

/// Unit tangent vectors e1, e2 with (e1, e2, n) right-handed. Deterministic in n
/// (the linearised cones' edges are placed relative to e1), so tests building
/// edges themselves obtain the same polytope.
inline void CalcTangentBasis(const Eigen::Vector3d& n, Eigen::Vector3d* e1,
                             Eigen::Vector3d* e2) {
  // Cross with the axis least aligned with n: well conditioned.
  const Eigen::Vector3d a = n.cwiseAbs();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
  if (a.y() <= a.x() && a.y() <= a.z()) {
    axis = Eigen::Vector3d::UnitY();
  } else if (a.z() <= a.x() && a.z() <= a.y()) {
    axis = Eigen::Vector3d::UnitZ();
  }
  *e1 = n.cross(axis).normalized();
  *e2 = n.cross(*e1);
}

/// One contact as seen from wrench space, torques scaled by 1/L.
struct WrenchContact {
  Eigen::Vector3d n_O;       // inward unit normal
  Eigen::Vector3d e1_O;      // tangent basis
  Eigen::Vector3d e2_O;
  Eigen::Vector3d p_scaled;  // p_OC / L (dimensionless)
  double cos_theta{1.0};     // theta = atan(mu), the cone half-angle
  double sin_theta{0.0};
};

/// The wrench space of one grasp under one cone model.
struct WrenchSpace {
  std::array<WrenchContact, kMaxContacts> contacts;
  int size{0};
  int cone_edges{0};  // 0: exact circular cones
  double length{1.0};  // L, metres
  // cos/sin of the edge angles 2 pi k / N, k < N (linearised cones only).
  std::array<double, kMaxWrenchConeEdges> edge_cos{};
  std::array<double, kMaxWrenchConeEdges> edge_sin{};

  /// Force f at contact i as a wrench (f, p_i x f / L).
  Vector6d WrenchOf(int i, const Eigen::Vector3d& f) const {
    Vector6d w;
    w.head<3>() = f;
    w.tail<3>() = contacts[static_cast<std::size_t>(i)].p_scaled.cross(f);
    return w;
  }

  /// Unit force along edge k of contact i's inscribed pyramid.
  Eigen::Vector3d EdgeForce(int i, int k) const {
    const WrenchContact& c = contacts[static_cast<std::size_t>(i)];
    const std::size_t kk = static_cast<std::size_t>(k);
    return c.cos_theta * c.n_O +
           c.sin_theta * (edge_cos[kk] * c.e1_O + edge_sin[kk] * c.e2_O);
  }
};

/// The characteristic length used for `grasp`: `requested` if > 0, else the largest
/// contact distance (1 if every contact sits at the reference point, a grasp that
/// cannot resist torques anyway).
inline double CalcCharacteristicLength(const Grasp& grasp, double requested) {
  if (requested > 0.0) return requested;
  double largest = 0.0;
  for (const Contact& c : grasp.contacts()) largest = std::max(largest, c.p_OC.norm());
  return largest > 0.0 ? largest : 1.0;
}

/// Fills `ws` for `grasp`. `mu_override` > 0 replaces every contact's mu.
inline void BuildWrenchSpace(const Grasp& grasp, int cone_edges, double length,
                             double mu_override, WrenchSpace* ws) {
  assert(length > 0.0);
  ws->size = grasp.size();
  ws->length = length;
  if (ws->cone_edges != cone_edges) {
    ws->cone_edges = cone_edges;
    for (int k = 0; k < cone_edges; ++k) {
      const double phi = 2.0 * std::numbers::pi * k / cone_edges;
      ws->edge_cos[static_cast<std::size_t>(k)] = std::cos(phi);
      ws->edge_sin[static_cast<std::size_t>(k)] = std::sin(phi);
    }
  }
  const double inv_length = 1.0 / length;
  for (int i = 0; i < grasp.size(); ++i) {
    const Contact& in = grasp[i];
    WrenchContact& c = ws->contacts[static_cast<std::size_t>(i)];
    c.n_O = in.n_O;
    CalcTangentBasis(in.n_O, &c.e1_O, &c.e2_O);
    c.p_scaled = in.p_OC * inv_length;
    const double mu = mu_override > 0.0 ? mu_override : in.mu;
    // cos(atan(mu)), sin(atan(mu)) without trigonometry.
    const double r = 1.0 / std::sqrt(1.0 + mu * mu);
    c.cos_theta = r;
    c.sin_theta = mu * r;
  }
}

/// atan2 to about 1e-5 rad (a polynomial on [0, 1] and octant folding): the edge
/// choice below only needs the angle to well within half an edge spacing.
inline double FastAtan2(double y, double x) {
  const double ax = std::abs(x);
  const double ay = std::abs(y);
  const double hi = std::max(ax, ay);
  if (!(hi > 0.0)) return 0.0;
  const double a = std::min(ax, ay) / hi;
  const double s = a * a;
  double r = ((-0.0464964749 * s + 0.15931422) * s - 0.327622764) * s * a + a;
  if (ay > ax) r = 0.5 * std::numbers::pi - r;
  if (x < 0.0) r = std::numbers::pi - r;
  if (y < 0.0) r = -r;
  return r;
}

/// Fraction of an edge spacing around a midpoint within which the two nearest
/// edges are compared exactly (FastAtan2's error is far smaller for N <= 64).
inline constexpr double kEdgeChoiceSlack = 0.01;

/// Support function of W = hull of the unit primitive wrenches: returns
/// h(u) = max_{w in W} u.w and writes a maximiser to *s.
inline double CalcSupport(const WrenchSpace& ws, const Vector6d& u, Vector6d* s) {
  const Eigen::Vector3d u_f = u.head<3>();
  const Eigen::Vector3d u_t = u.tail<3>();
  double best = -std::numeric_limits<double>::infinity();
  int best_i = 0;
  Eigen::Vector3d best_f = Eigen::Vector3d::Zero();
  for (int i = 0; i < ws.size; ++i) {
    const WrenchContact& c = ws.contacts[static_cast<std::size_t>(i)];
    // u.(f, p x f) = f.(u_f + u_t x p) = f.v
    const Eigen::Vector3d v = u_f + u_t.cross(c.p_scaled);
    const double vn = v.dot(c.n_O);
    Eigen::Vector3d f;
    double h;
    if (ws.cone_edges == 0) {
      const Eigen::Vector3d v_perp = v - vn * c.n_O;
      const double r = v_perp.norm();
      if (r > 1e-300) {
        f = c.cos_theta * c.n_O + (c.sin_theta / r) * v_perp;
      } else {
        f = c.cos_theta * c.n_O + c.sin_theta * c.e1_O;
      }
      h = c.cos_theta * vn + c.sin_theta * r;
    } else {
      // The edge angularly nearest to v's tangential part maximises v.f.
      const double a1 = v.dot(c.e1_O);
      const double a2 = v.dot(c.e2_O);
      const int n_edges = ws.cone_edges;
      const double t = FastAtan2(a2, a1) * (n_edges / (2.0 * std::numbers::pi));
      int k = static_cast<int>(std::lround(t));
      const double frac = t - k;
      // Near a midpoint the approximate angle may pick the wrong one of two
      // neighbours: compare them exactly.
      if (std::abs(frac) > 0.5 - kEdgeChoiceSlack) {
        const int other = frac > 0 ? k + 1 : k - 1;
        const std::size_t ko = static_cast<std::size_t>((other % n_edges + n_edges) % n_edges);
        const std::size_t kc = static_cast<std::size_t>((k % n_edges + n_edges) % n_edges);
        if (ws.edge_cos[ko] * a1 + ws.edge_sin[ko] * a2 > ws.edge_cos[kc] * a1 + ws.edge_sin[kc] * a2) {
          k = other;
        }
      }
      k = (k % n_edges + n_edges) % n_edges;
      const std::size_t kk = static_cast<std::size_t>(k);
      const double tangential = ws.edge_cos[kk] * a1 + ws.edge_sin[kk] * a2;
      f = c.cos_theta * c.n_O + c.sin_theta * (ws.edge_cos[kk] * c.e1_O + ws.edge_sin[kk] * c.e2_O);
      h = c.cos_theta * vn + c.sin_theta * tangential;
    }
    if (h > best) {
      best = h;
      best_i = i;
      best_f = f;
    }
  }
  *s = ws.WrenchOf(best_i, best_f);
  return best;
}

/// Centroid of the primitive set, (1/k) sum_i cos(theta_i) G_i n_i: the mean of the
/// disks' centres (exact) or of all edge wrenches (linearised). It lies in the
/// relative interior of W.
inline Vector6d CalcPrimitiveCentroid(const WrenchSpace& ws) {
  Vector6d c = Vector6d::Zero();
  for (int i = 0; i < ws.size; ++i) {
    const WrenchContact& wc = ws.contacts[static_cast<std::size_t>(i)];
    c += ws.WrenchOf(i, wc.cos_theta * wc.n_O);
  }
  return c / ws.size;
}

/// Smallest over largest diagonal pivot of a diagonally pivoted LDL^T of
/// M = sum_i G_i G_i^T, G_i = [I; [p_i/L]x]. Near 0 exactly when the contacts'
/// wrenches span less than R^6 (e.g. all contacts on one line).
inline double CalcRankRatio(const WrenchSpace& ws) {
  Matrix6d m = Matrix6d::Zero();
  for (int i = 0; i < ws.size; ++i) {
    const Eigen::Vector3d& p = ws.contacts[static_cast<std::size_t>(i)].p_scaled;
    Eigen::Matrix3d px;
    px << 0, -p.z(), p.y(), p.z(), 0, -p.x(), -p.y(), p.x(), 0;
    m.topLeftCorner<3, 3>().diagonal().array() += 1.0;
    m.bottomLeftCorner<3, 3>() += px;
    m.bottomRightCorner<3, 3>() -= px * px;
  }
  m.topRightCorner<3, 3>() = m.bottomLeftCorner<3, 3>().transpose();
  double first = 0.0;
  double smallest = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 6; ++k) {
    int pivot = k;
    for (int j = k + 1; j < 6; ++j) {
      if (m(j, j) > m(pivot, pivot)) pivot = j;
    }
    if (pivot != k) {
      m.row(k).swap(m.row(pivot));
      m.col(k).swap(m.col(pivot));
    }
    const double d = m(k, k);
    if (k == 0) first = d;
    smallest = std::min(smallest, d);
    if (!(d > 0.0)) return 0.0;
    for (int i = k + 1; i < 6; ++i) {
      const double l = m(i, k) / d;
      for (int j = k + 1; j < 6; ++j) m(i, j) -= l * m(k, j);
    }
  }
  return first > 0.0 ? smallest / first : 0.0;
}

}  // namespace grasp::internal
