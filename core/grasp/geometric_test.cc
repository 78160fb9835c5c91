#include "grasp/geometric_test.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

// Why three planes in planar force closure give 3-D force closure (Sec. 2.3):
// a contact force lying in a contact plane, inside that contact's friction fan,
// is a genuine force of its 3-D cone. Planar force closure of plane k lets the
// contacts of that plane resist any wrench of S_k, the 3-D subspace of wrenches
// whose lines lie in the plane. For four non-coplanar points, S_123 + S_124 +
// S_134 contains the six edge lines of the tetrahedron, whose Pluecker
// coordinates are independent, so it is all of R^6. Any external wrench thus
// splits into three in-plane parts, each resisted in its plane; each contact's
// forces from its (up to three) planes sum to a force inside its convex cone.
// Hence the test is sufficient, provided each planar verdict is itself sound:
// two-point equilibrium with the segment strictly inside non-degenerate fans is
// planar force closure (Nguyen), and the three-point route is confirmed by an
// exact planar positive-span check unless the caller asks for the paper's
// printed shortcut.

namespace grasp {
namespace {

using Eigen::Vector3d;

// Strict "inside the cone" comparisons for two-point equilibrium add this
// relative margin so that rounding cannot turn a boundary case into a yes.
constexpr double kStrictMargin = 1e-12;
// Exact planar check: wrench pairs closer to parallel than this (sine of their
// angle) span no plane and are skipped; a wrench counts as strictly on one side
// of a plane only beyond this relative distance (cosine to the plane's normal).
constexpr double kParallelSine = 1e-12;
constexpr double kSideCosine = 1e-9;

// The contact planes through the thumb: P123, P124, P134 (0-based contacts).
constexpr std::array<std::array<int, 3>, 3> kPlanes{{{0, 1, 2}, {0, 1, 3}, {0, 2, 3}}};
constexpr std::array<const char*, 3> kPlaneNames{"P123", "P124", "P134"};

// theta = atan(mu): cos^2(theta) = 1 / (1 + mu^2), without trigonometry.
double Cos2Theta(double mu) { return 1.0 / (1.0 + mu * mu); }

bool OppositeSigns(double a, double b) { return (a < 0.0 && b > 0.0) || (a > 0.0 && b < 0.0); }

// d strictly inside the open cone, with a small relative margin.
bool StrictlyInCone(const Vector3d& d, const Vector3d& n, double cos2_theta) {
  const double dn = d.dot(n);
  return dn > 0.0 && dn * dn > cos2_theta * (1.0 + kStrictMargin) * d.squaredNorm();
}

// Ray p + t n, t >= 0, against the closed triangle abc (Moeller-Trumbore without
// the division: compare against det instead).
bool RayHitsTriangle(const Vector3d& p, const Vector3d& n, const Vector3d& a,
                     const Vector3d& b, const Vector3d& c) {
  const Vector3d e1 = b - a;
  const Vector3d e2 = c - a;
  const Vector3d pvec = n.cross(e2);
  double det = e1.dot(pvec);
  // A ray parallel to the plane meets the triangle only through its edges (or
  // not at all); the edge branch decides that case.
  if (det == 0.0) return false;
  const Vector3d tvec = p - a;
  const Vector3d qvec = tvec.cross(e1);
  double u = tvec.dot(pvec);
  double v = n.dot(qvec);
  double t = e2.dot(qvec);
  if (det < 0.0) {
    det = -det;
    u = -u;
    v = -v;
    t = -t;
  }
  return t >= 0.0 && u >= 0.0 && v >= 0.0 && u + v <= det;
}

// A triangle vertex seen from the cone's apex: d = X - apex, dn = d.n and
// f = dn^2 - cos^2(theta) |d|^2 (>= 0 on either nappe of the double cone).
struct ConeVertex {
  Vector3d d;
  double dn;
  double f;
};

ConeVertex MakeConeVertex(const Vector3d& x, const Vector3d& p, const Vector3d& n,
                          double cos2_theta) {
  ConeVertex v;
  v.d = x - p;
  v.dn = v.d.dot(n);
  v.f = v.dn * v.dn - cos2_theta * v.d.squaredNorm();
  return v;
}

bool InCone(const ConeVertex& v) { return v.dn >= 0.0 && v.f >= 0.0; }

// Segment v0 v1 (X = v0.d + t D, t in [0, 1], D = v1.d - v0.d), neither end in
// the cone, against the solid cone. The set of t in the (convex) cone is an
// interval; its ends are among {0, 1, roots of f(t) = qa t^2 + 2 qb t + qc},
// f(0) = v0.f, f(1) = v1.f, and a root lies on the right nappe iff X.n >= 0.
bool SegmentInteriorMeetsCone(double cos2_theta, const ConeVertex& v0, const ConeVertex& v1) {
  const Vector3d d = v1.d - v0.d;
  const double dn = v1.dn - v0.dn;
  const double qa = dn * dn - cos2_theta * d.squaredNorm();
  const double qb = v0.dn * dn - cos2_theta * v0.d.dot(d);
  const double qc = v0.f;
  if (v0.f < 0.0 && v1.f < 0.0) {
    // Both ends outside the double cone: f >= 0 somewhere in (0, 1) only around
    // an interior maximum t* = -qb/qa, and then the whole stretch lies on one
    // nappe (changing nappe means passing the apex), so test X(t*) there. No
    // root is needed.
    if (!(qa < 0.0)) return false;               // f convex: below 0 on [0, 1]
    if (!(qb > 0.0 && qb < -qa)) return false;   // t* outside (0, 1)
    if (qb * qb - qa * qc < 0.0) return false;   // f(t*) < 0
    return v0.dn * qa - qb * dn <= 0.0;          // X(t*).n >= 0 (times qa < 0)
  }
  // An end on the negative nappe: the crossing points are roots of f.
  const double disc = qb * qb - qa * qc;
  if (disc < 0.0) return false;
  // Stable roots: q = -(qb + sign(qb) sqrt(disc)); t1 = q / qa, t2 = qc / q.
  const double q = -(qb + std::copysign(std::sqrt(disc), qb));
  if (q == 0.0) return false;  // qb = disc = 0: only a double root at an end
  const std::array<double, 2> roots{q / qa, qc / q};  // q / 0 is inf: rejected below
  for (const double t : roots) {
    if (t >= 0.0 && t <= 1.0 && v0.dn + t * dn >= 0.0) return true;
  }
  return false;
}

// A fast sufficient condition for planar force closure of three contacts with
// fans (Nguyen's concurrency construction): if some point X of the plane lies
// strictly inside the triangle and each X - Pi is strictly inside fan i, forces
// along X - Pi balance (concurrent at X, positively spanning since X is interior)
// with every force strictly inside its fan, and each fan's edges add moment
// about X: a non-marginal equilibrium of full rank, hence force closure.
// X is where the projected normal lines of Pa and Pb meet, which is exact when
// all three are concurrent (every grasp of a sphere). With m_a = n_a - (n_k.n_a
// / |n_k|^2) n_k, X = Pa + s m_a and s = -(r_b.e_ab) / (n_a * n_b) by crossing
// with m_b (signed crosses as in CalcPlaneStep, which passes those values in).
// Every test below is invariant under scaling all of X - Pi by one positive
// factor, so they use lambda (X - Pi), lambda = |n_k|^2 |n_a * n_b|: no division.
bool ConcurrentForcesCloseThePlane(const Grasp& grasp, const std::array<int, 3>& ids,
                                   const std::array<double, 4>& cos2_theta,
                                   const Vector3d& n_k, double n_k2, double n_k_dot_na,
                                   double rb_dot_e_ab, double na_x_nb, const Vector3d& e_ab,
                                   const Vector3d& e_bc, const Vector3d& e_ca) {
  const Contact& a = grasp[ids[0]];
  const Contact& b = grasp[ids[1]];
  const Contact& c = grasp[ids[2]];
  // na_x_nb != 0 since eq. 25 passed.
  const double lambda = n_k2 * std::abs(na_x_nb);
  const double sigma = na_x_nb > 0.0 ? -rb_dot_e_ab : rb_dot_e_ab;  // lambda s / |n_k|^2
  const Vector3d d_a = sigma * (n_k2 * a.n_O - n_k_dot_na * n_k);  // lambda (X - Pa)
  const Vector3d d_b = d_a - lambda * e_ab;                           // lambda (X - Pb)
  const Vector3d d_c = d_a + lambda * e_ca;                           // lambda (X - Pc)
  if (!StrictlyInCone(d_a, a.n_O, cos2_theta[static_cast<std::size_t>(ids[0])]) ||
      !StrictlyInCone(d_b, b.n_O, cos2_theta[static_cast<std::size_t>(ids[1])]) ||
      !StrictlyInCone(d_c, c.n_O, cos2_theta[static_cast<std::size_t>(ids[2])])) {
    return false;
  }
  // Strictly inside the triangle: X on the same side of all three edges.
  const double s0 = e_ab.cross(d_a).dot(n_k);
  const double s1 = e_bc.cross(d_b).dot(n_k);
  const double s2 = e_ca.cross(d_c).dot(n_k);
  return (s0 > 0.0 && s1 > 0.0 && s2 > 0.0) || (s0 < 0.0 && s1 < 0.0 && s2 < 0.0);
}

// Exact planar force closure of three contacts with friction fans in the plane of
// unit normal n_hat: the six fan-edge wrenches (fx, fy, moment) positively span
// R^3. For a polyhedral cone in R^3 this holds iff the generators have rank 3 and
// no plane through two independent generators has all the others on one closed
// side (a facet of a cone that is not R^3 is spanned by two of its generators).
bool FansPositivelySpanPlane(const Grasp& grasp, const std::array<int, 3>& ids,
                             const Vector3d& n_hat) {
  const Vector3d& pa = grasp[ids[0]].p_OC;
  // In-plane basis u, w = n_hat x u: orthogonal, both of length |u|.
  const Vector3d u = grasp[ids[1]].p_OC - pa;
  const Vector3d w = n_hat.cross(u);
  const double u2 = u.squaredNorm();
  const Vector3d p_ref = (pa + grasp[ids[1]].p_OC + grasp[ids[2]].p_OC) / 3.0;

  std::array<Vector3d, 6> wrenches;
  for (int k = 0; k < 3; ++k) {
    const Contact& contact = grasp[ids[static_cast<std::size_t>(k)]];
    const double mu = contact.mu;
    const double s = n_hat.dot(contact.n_O);  // sin(phi_i) = cos(lambda_i), eq. 8
    // Fan edges n_i1, n_i2 (eq. 12) times |m| / cos(alpha_i) > 0, with
    // m = n_i - s n_hat = |m| n_si (eq. 11): m +/- tan(alpha_i) (n_hat x m), where
    // cos(alpha_i) = cos(theta) / cos(phi_i) (eq. 10) gives
    // tan^2(alpha_i) = mu^2 - (1 + mu^2) s^2: one root, no trigonometry.
    const double tan2 = mu * mu - (1.0 + mu * mu) * s * s;
    if (!(tan2 > 0.0)) return false;  // no proper fan: cannot help (caller checked)
    const double tan_alpha = std::sqrt(tan2);
    const Vector3d m = contact.n_O - s * n_hat;
    const Vector3d q = n_hat.cross(m);
    const Vector3d r = contact.p_OC - p_ref;
    const double rx = r.dot(u);
    const double ry = r.dot(w);
    for (int sign = 0; sign < 2; ++sign) {
      const Vector3d edge = sign == 0 ? Vector3d(m + tan_alpha * q) : Vector3d(m - tan_alpha * q);
      const double fx = edge.dot(u);
      const double fy = edge.dot(w);
      // Moment about p_ref in the (u, w) coordinates, divided by |u|^2 so that
      // torques are forces times a lever arm in units of |u| (a linear rescaling
      // of the wrench space, which keeps positive spanning).
      wrenches[static_cast<std::size_t>(2 * k + sign)] = Vector3d(fx, fy, (rx * fy - ry * fx) / u2);
    }
  }

  std::array<double, 6> norm2;
  for (std::size_t i = 0; i < wrenches.size(); ++i) norm2[i] = wrenches[i].squaredNorm();
  bool found_plane = false;
  for (std::size_t i = 0; i < wrenches.size(); ++i) {
    for (std::size_t j = i + 1; j < wrenches.size(); ++j) {
      const Vector3d c = wrenches[i].cross(wrenches[j]);
      const double c2 = c.squaredNorm();
      if (c2 <= kParallelSine * kParallelSine * norm2[i] * norm2[j]) continue;
      found_plane = true;
      const double side2 = kSideCosine * kSideCosine * c2;
      bool above = false;
      bool below = false;
      for (std::size_t k = 0; k < wrenches.size(); ++k) {
        const double cv = c.dot(wrenches[k]);
        if (cv * cv <= side2 * norm2[k]) continue;
        (cv > 0.0 ? above : below) = true;
      }
      if (!(above && below)) return false;
    }
  }
  // With a plane found and every such plane split, the rank is 3.
  return found_plane;
}

// Planar force closure of one contact plane. Returns the rejecting step, or
// kAccepted.
GeometricStep CalcPlaneStep(const Grasp& grasp, const std::array<int, 3>& ids,
                            const std::array<double, 4>& cos2_theta,
                            const GeometricOptions& options) {
  const Vector3d& pa = grasp[ids[0]].p_OC;
  const Vector3d& pb = grasp[ids[1]].p_OC;
  const Vector3d& pc = grasp[ids[2]].p_OC;
  // Plane normal n_k (eq. 7), left unnormalised: only signs and ratios are used.
  const Vector3d n_k = (pb - pa).cross(pc - pb);
  const double n_k2 = n_k.squaredNorm();
  // Non-coplanar points span every contact plane, but with coplanar_tolerance 0
  // rounding can pass two coincident points as non-coplanar: no plane, no fan.
  if (!(n_k2 > 0.0)) return GeometricStep::kNoFrictionFan;

  // Friction fans (eqs. 7-9): phi_i = |pi/2 - lambda_i| < theta, i.e.
  // sin^2(phi_i) = (n_k.n_i)^2 / |n_k|^2 < sin^2(theta) = 1 - cos^2(theta).
  std::array<bool, 3> has_fan{};
  std::array<double, 3> n_k_dot_n{};
  int fans = 0;
  for (std::size_t k = 0; k < 3; ++k) {
    const int id = ids[k];
    const double s = n_k.dot(grasp[id].n_O);
    n_k_dot_n[k] = s;
    has_fan[k] = s * s < (1.0 - cos2_theta[static_cast<std::size_t>(id)]) * n_k2;
    fans += has_fan[k] ? 1 : 0;
  }
  if (fans < 2) return GeometricStep::kNoFrictionFan;

  // Two-point equilibrium (eq. 13): the segment PiPj strictly inside both fans.
  // The fan is the cone cut by the plane and the segment lies in the plane, so
  // "inside fan i" is "inside cone i"; this needs neither alpha_i nor the edges.
  for (std::size_t k = 0; k < 3; ++k) {
    for (std::size_t l = k + 1; l < 3; ++l) {
      if (!has_fan[k] || !has_fan[l]) continue;
      const int i = ids[k];
      const int j = ids[l];
      const Vector3d d_ij = grasp[j].p_OC - grasp[i].p_OC;
      if (StrictlyInCone(d_ij, grasp[i].n_O, cos2_theta[static_cast<std::size_t>(i)]) &&
          StrictlyInCone(-d_ij, grasp[j].n_O, cos2_theta[static_cast<std::size_t>(j)])) {
        return GeometricStep::kAccepted;
      }
    }
  }
  if (fans < 3) return GeometricStep::kNoPlanarEquilibrium;

  // Three-point equilibrium, the paper's simplified condition with the projected
  // normals n_si. A signed planar cross product x * y of in-plane vectors is
  // (x cross y).n_k; for projected normals (n_si cross v).n_k = (n_i cross v).n_k
  // for in-plane v, and (n_si cross n_sj).n_k = (n_i cross n_j).n_k, so the raw
  // normals serve and no projection or normalisation is needed (signs only).
  // With r_x = n_k x n_x, the signed cross n_x * v is (n_x x v).n_k = r_x.v.
  const Vector3d& ni = grasp[ids[0]].n_O;
  const Vector3d& nj = grasp[ids[1]].n_O;
  const Vector3d& nk = grasp[ids[2]].n_O;
  const Vector3d ri = n_k.cross(ni);
  const Vector3d rj = n_k.cross(nj);
  const Vector3d rk = n_k.cross(nk);
  // Eq. 25: the projected normals positively span the plane.
  const double ni_x_nj = ri.dot(nj);
  if (!OppositeSigns(-ni_x_nj, rj.dot(nk)) || !OppositeSigns(ni_x_nj, ri.dot(nk))) {
    return GeometricStep::kNoPlanarEquilibrium;
  }
  // Eq. 26: the cyclic moment-sign conditions (PkPi = Pi - Pk), written with
  // the edges e_ab = Pb - Pa, e_bc = Pc - Pb, e_ca = Pa - Pc:
  //   n_i * PkPi = ri.e_ca,  n_j * PkPj = -rj.e_bc,
  //   n_i * PjPi = -ri.e_ab, n_k * PjPk = rk.e_bc,
  //   n_j * PiPj = rj.e_ab,  n_k * PiPk = -rk.e_ca.
  const Vector3d e_ab = pb - pa;
  const Vector3d e_bc = pc - pb;
  const Vector3d e_ca = pa - pc;
  const double rj_dot_e_ab = rj.dot(e_ab);
  if (!OppositeSigns(ri.dot(e_ca), -rj.dot(e_bc)) ||
      !OppositeSigns(-ri.dot(e_ab), rk.dot(e_bc)) ||
      !OppositeSigns(rj_dot_e_ab, -rk.dot(e_ca))) {
    return GeometricStep::kNoPlanarEquilibrium;
  }
  // Eqs. 25-26 fix the three force directions, which balance only if their lines
  // of action meet in one point; the signs cannot ensure that, so confirm: first
  // by the cheap concurrency construction, then by the exact check.
  if (options.confirm_three_point &&
      !ConcurrentForcesCloseThePlane(grasp, ids, cos2_theta, n_k, n_k2, n_k_dot_n[0],
                                     rj_dot_e_ab, ni_x_nj, e_ab, e_bc, e_ca) &&
      !FansPositivelySpanPlane(grasp, ids, n_k / std::sqrt(n_k2))) {
    return GeometricStep::kNoPlanarEquilibrium;
  }
  return GeometricStep::kAccepted;
}

}  // namespace

namespace internal {

ConeTriangleHit CalcConeTriangleHit(const Vector3d& p_A, const Vector3d& n_A, double cos2_theta,
                                    const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const ConeVertex va = MakeConeVertex(a, p_A, n_A, cos2_theta);
  const ConeVertex vb = MakeConeVertex(b, p_A, n_A, cos2_theta);
  const ConeVertex vc = MakeConeVertex(c, p_A, n_A, cos2_theta);
  // (a) a vertex inside the cone.
  if (InCone(va) || InCone(vb) || InCone(vc)) return ConeTriangleHit::kVertex;
  // The cone lies in the half-space d.n >= 0; a triangle wholly behind misses.
  if (va.dn < 0.0 && vb.dn < 0.0 && vc.dn < 0.0) return ConeTriangleHit::kNone;
  // (b) the axis ray hits the triangle. Needed because the cone's footprint on
  // the triangle's plane is convex: meeting T with no vertex inside and no edge
  // crossing, it lies inside T, so it is bounded and contains the axis's hit.
  if (RayHitsTriangle(p_A, n_A, a, b, c)) return ConeTriangleHit::kAxis;
  // (c) an edge crosses the cone.
  if (SegmentInteriorMeetsCone(cos2_theta, va, vb) ||
      SegmentInteriorMeetsCone(cos2_theta, vb, vc) ||
      SegmentInteriorMeetsCone(cos2_theta, vc, va)) {
    return ConeTriangleHit::kEdge;
  }
  return ConeTriangleHit::kNone;
}

}  // namespace internal

void ValidateGeometricOptions(const GeometricOptions& options) {
  if (!std::isfinite(options.coplanar_tolerance) || !(options.coplanar_tolerance >= 0.0)) {
    std::ostringstream out;
    out << "geometric test options: coplanar_tolerance " << options.coplanar_tolerance
        << " is not a finite number >= 0";
    throw std::invalid_argument(out.str());
  }
}

std::string GeometricResult::RejectedByName() const {
  const auto with_plane = [this](const char* step) {
    std::string name(step);
    if (plane >= 0 && plane < 3) {
      name += ':';
      name += kPlaneNames[static_cast<std::size_t>(plane)];
    }
    return name;
  };
  switch (rejected_by) {
    case GeometricStep::kAccepted: return "accepted";
    case GeometricStep::kNotFourContacts: return "not_four_contacts";
    case GeometricStep::kCoplanar: return "coplanar";
    case GeometricStep::kNotAntipodal: return "antipodal";
    case GeometricStep::kNoFrictionFan: return with_plane("friction_fan");
    case GeometricStep::kNoPlanarEquilibrium: return with_plane("equilibrium");
  }
  return "unknown";
}

GeometricResult CalcGeometricForceClosure(const Grasp& grasp, const GeometricOptions& options) {
  // Inline range check; the throwing validation only runs when it fails.
  if (!(options.coplanar_tolerance >= 0.0 &&
        options.coplanar_tolerance <= std::numeric_limits<double>::max())) {
    ValidateGeometricOptions(options);
  }
  GeometricResult result;
  if (grasp.size() != 4) {
    result.rejected_by = GeometricStep::kNotFourContacts;
    return result;
  }
  const Vector3d& p1 = grasp[0].p_OC;
  const Vector3d& p2 = grasp[1].p_OC;
  const Vector3d& p3 = grasp[2].p_OC;
  const Vector3d& p4 = grasp[3].p_OC;
  const std::array<double, 4> cos2_theta{Cos2Theta(grasp[0].mu), Cos2Theta(grasp[1].mu),
                                         Cos2Theta(grasp[2].mu), Cos2Theta(grasp[3].mu)};

  // Step 1 (Sec. 2.3): coplanarity, |(P2-P1) x (P3-P1) . (P4-P1)| <= tol s^3,
  // compared squared to avoid roots.
  const Vector3d d12 = p2 - p1;
  const Vector3d d13 = p3 - p1;
  const Vector3d d14 = p4 - p1;
  const double triple = d12.cross(d13).dot(d14);
  double s2 = d12.squaredNorm();
  s2 = std::max(s2, d13.squaredNorm());
  s2 = std::max(s2, d14.squaredNorm());
  s2 = std::max(s2, (p3 - p2).squaredNorm());
  s2 = std::max(s2, (p4 - p2).squaredNorm());
  s2 = std::max(s2, (p4 - p3).squaredNorm());
  const double tol = options.coplanar_tolerance;
  result.coplanar = triple * triple <= tol * tol * s2 * s2 * s2;

  // Step 2 (Sec. 2.2, Table 1's "antipodal"): the thumb's cone meets P2P3P4.
  result.antipodal = internal::CalcConeTriangleHit(p1, grasp[0].n_O, cos2_theta[0], p2, p3, p4) !=
                     internal::ConeTriangleHit::kNone;

  if (result.coplanar) {
    result.rejected_by = GeometricStep::kCoplanar;
    return result;
  }
  if (!result.antipodal) {
    result.rejected_by = GeometricStep::kNotAntipodal;
    return result;
  }

  // Steps 3-4 (Sec. 3.1-3.2): each contact plane through the thumb in turn.
  for (std::size_t k = 0; k < kPlanes.size(); ++k) {
    const GeometricStep step = CalcPlaneStep(grasp, kPlanes[k], cos2_theta, options);
    if (step != GeometricStep::kAccepted) {
      result.rejected_by = step;
      result.plane = static_cast<int>(k);
      return result;
    }
  }
  result.force_closure = true;
  result.rejected_by = GeometricStep::kAccepted;
  return result;
}

}  // namespace grasp
