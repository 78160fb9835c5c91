#include "grasp/geometric_test.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "grasp/force_closure.h"

namespace grasp {
namespace {

using Eigen::Vector3d;
using internal::CalcConeTriangleHit;
using internal::ConeTriangleHit;

constexpr double kPi = 3.14159265358979323846;

Grasp MakeGrasp(const std::array<Vector3d, 4>& p, const std::array<Vector3d, 4>& n,
                const std::array<double, 4>& mu) {
  std::vector<Contact> contacts;
  for (std::size_t i = 0; i < 4; ++i) contacts.push_back(MakeContact(p[i], n[i], mu[i]));
  return Grasp(contacts);
}

Grasp MakeGrasp(const std::array<Vector3d, 4>& p, const std::array<Vector3d, 4>& n, double mu) {
  return MakeGrasp(p, n, {mu, mu, mu, mu});
}

// Regular tetrahedron inscribed in a sphere of radius r about the origin, with
// the inward normals pointing at the centre. Faces are at distance r/3 from the
// centre, so each normal makes phi = asin(1/3) (19.47 deg) with each contact
// plane, and an edge makes acos(sqrt(2/3)) (35.26 deg) with the normals.
Grasp Tetrahedron(const std::array<double, 4>& mu, double r = 0.5) {
  std::array<Vector3d, 4> p{Vector3d(1, 1, 1), Vector3d(1, -1, -1), Vector3d(-1, 1, -1),
                            Vector3d(-1, -1, 1)};
  std::array<Vector3d, 4> n;
  for (std::size_t i = 0; i < 4; ++i) {
    p[i] *= r / std::sqrt(3.0);
    n[i] = -p[i];
  }
  return MakeGrasp(p, n, mu);
}

Grasp Tetrahedron(double mu) { return Tetrahedron({mu, mu, mu, mu}); }

// ---------------------------------------------------------------------------
// Hand-made cases.

TEST(GeometricTest, RegularTetrahedronWithFrictionIsAccepted) {
  // mu 0.6: theta = 30.96 deg > phi = 19.47 deg, so every contact has a fan in
  // every plane, but no edge is inside two cones (35.26 deg > theta): the
  // acceptance goes through the (confirmed) three-point route.
  const GeometricResult result = CalcGeometricForceClosure(Tetrahedron(0.6));
  EXPECT_TRUE(result.force_closure);
  EXPECT_FALSE(result.coplanar);
  EXPECT_TRUE(result.antipodal);
  EXPECT_EQ(result.rejected_by, GeometricStep::kAccepted);
  EXPECT_EQ(result.plane, -1);
  EXPECT_EQ(result.RejectedByName(), "accepted");
}

TEST(GeometricTest, RegularTetrahedronFanThresholdIsTanOfPhi) {
  // Fans exist iff mu > tan(asin(1/3)) = 1/sqrt(8) = 0.35355.
  constexpr double kThreshold = 0.35355339059327373;
  constexpr double kStep = 1e-3;
  EXPECT_TRUE(CalcGeometricForceClosure(Tetrahedron(kThreshold + kStep)).force_closure);
  const GeometricResult below = CalcGeometricForceClosure(Tetrahedron(kThreshold - kStep));
  EXPECT_FALSE(below.force_closure);
  EXPECT_EQ(below.rejected_by, GeometricStep::kNoFrictionFan);
}

TEST(GeometricTest, RegularTetrahedronWithTinyFrictionHasNoFan) {
  // mu 0.1: theta = 5.7 deg. The thumb's axis still hits the opposite face's
  // centre (antipodal), but no cone reaches the first contact plane.
  const GeometricResult result = CalcGeometricForceClosure(Tetrahedron(0.1));
  EXPECT_FALSE(result.force_closure);
  EXPECT_TRUE(result.antipodal);
  EXPECT_EQ(result.rejected_by, GeometricStep::kNoFrictionFan);
  EXPECT_EQ(result.plane, 0);
  EXPECT_EQ(result.RejectedByName(), "friction_fan:P123");
}

TEST(GeometricTest, TinyFrictionAntipodalFiresOnlyThroughTheAxis) {
  // The cone's footprint (radius ~ 0.13 r) lies inside the opposite face: no
  // vertex is in the cone and no edge crosses it; only the axis ray decides.
  const Grasp grasp = Tetrahedron(0.1);
  const double cos2 = 1.0 / (1.0 + 0.1 * 0.1);
  EXPECT_EQ(CalcConeTriangleHit(grasp[0].p_OC, grasp[0].n_O, cos2, grasp[1].p_OC, grasp[2].p_OC,
                                grasp[3].p_OC),
            ConeTriangleHit::kAxis);
}

TEST(GeometricTest, FanMissingInSecondPlaneNamesThatPlane) {
  // Contacts 1 and 3 (P2, P4) have almost no friction: P124 keeps only the
  // thumb's fan. P123 passes first by two-point equilibrium of P1-P3 (mu 1:
  // theta = 45 deg > 35.26 deg), so the rejection must name P124.
  const GeometricResult result = CalcGeometricForceClosure(Tetrahedron({1.0, 0.05, 1.0, 0.05}));
  EXPECT_FALSE(result.force_closure);
  EXPECT_EQ(result.rejected_by, GeometricStep::kNoFrictionFan);
  EXPECT_EQ(result.plane, 1);
  EXPECT_EQ(result.RejectedByName(), "friction_fan:P124");
}

TEST(GeometricTest, TwoFansWithoutTwoPointEquilibriumIsNoEquilibrium) {
  // P4 has no fans; P124 has the fans of P1 and P2, whose edge is outside the
  // cones (35.26 deg > 30.96 deg), and three-point needs three fans.
  const GeometricResult result = CalcGeometricForceClosure(Tetrahedron({0.6, 0.6, 0.6, 0.05}));
  EXPECT_FALSE(result.force_closure);
  EXPECT_EQ(result.rejected_by, GeometricStep::kNoPlanarEquilibrium);
  EXPECT_EQ(result.plane, 1);
  EXPECT_EQ(result.RejectedByName(), "equilibrium:P124");
}

TEST(GeometricTest, CoplanarContactsAreRejectedFirst) {
  // Four points on a circle, normals to its centre: coplanar. With mu 1 the
  // thumb's cone does meet the triangle of the others, and the result says so.
  std::array<Vector3d, 4> p;
  std::array<Vector3d, 4> n;
  for (int i = 0; i < 4; ++i) {
    const double a = 2.0 * kPi * i / 4.0 + 0.3 * i;
    p[static_cast<std::size_t>(i)] = Vector3d(std::cos(a), std::sin(a), 0.0);
    n[static_cast<std::size_t>(i)] = -p[static_cast<std::size_t>(i)];
  }
  const GeometricResult result = CalcGeometricForceClosure(MakeGrasp(p, n, 1.0));
  EXPECT_FALSE(result.force_closure);
  EXPECT_TRUE(result.coplanar);
  EXPECT_TRUE(result.antipodal);
  EXPECT_EQ(result.rejected_by, GeometricStep::kCoplanar);
  EXPECT_EQ(result.plane, -1);
  EXPECT_EQ(result.RejectedByName(), "coplanar");
}

// Two coincident fingers make four points coplanar, but with a tolerance of 0
// rounding can still pass them (the triple product of (P3-P1) with itself is
// not exactly 0), and then a contact plane has no normal. Never a yes, never a
// failed assertion.
TEST(GeometricTest, CoincidentPointsWithZeroToleranceAreNeverAccepted) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  GeometricOptions exact_zero;
  exact_zero.coplanar_tolerance = 0.0;
  int past_coplanarity = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::array<Vector3d, 4> p, n;
    for (std::size_t i = 0; i < 3; ++i) {
      p[i] = Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      n[i] = -p[i];
    }
    p[3] = p[2];
    n[3] = n[2];
    const GeometricResult result = CalcGeometricForceClosure(MakeGrasp(p, n, 1.0), exact_zero);
    EXPECT_FALSE(result.force_closure) << "trial " << trial;
    past_coplanarity += result.coplanar ? 0 : 1;
  }
  EXPECT_GT(past_coplanarity, 0) << "no set reached the plane steps";
}

TEST(GeometricTest, CoplanarToleranceIsRelative) {
  // Lifting one point by h gives |triple| ~ h s^2; the verdict must not depend
  // on the grasp's scale.
  constexpr double kLift = 1e-6;
  for (const double scale : {1e-3, 1.0, 1e3}) {
    std::array<Vector3d, 4> p{Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0),
                              Vector3d(1, 1, kLift)};
    std::array<Vector3d, 4> n{Vector3d(1, 1, 0), Vector3d(-1, 1, 0), Vector3d(1, -1, 0),
                              Vector3d(-1, -1, 0)};
    for (Vector3d& x : p) x *= scale;
    GeometricOptions loose;
    loose.coplanar_tolerance = 1e-4;
    GeometricOptions tight;
    tight.coplanar_tolerance = 1e-8;
    EXPECT_TRUE(CalcGeometricForceClosure(MakeGrasp(p, n, 0.5), loose).coplanar) << scale;
    EXPECT_FALSE(CalcGeometricForceClosure(MakeGrasp(p, n, 0.5), tight).coplanar) << scale;
  }
}

TEST(GeometricTest, ThumbConeAwayFromTheFingersIsNotAntipodal) {
  Grasp grasp = Tetrahedron(0.6);
  grasp[0].n_O = -grasp[0].n_O;  // still unit
  const GeometricResult result = CalcGeometricForceClosure(grasp);
  EXPECT_FALSE(result.force_closure);
  EXPECT_FALSE(result.coplanar);
  EXPECT_FALSE(result.antipodal);
  EXPECT_EQ(result.rejected_by, GeometricStep::kNotAntipodal);
  EXPECT_EQ(result.plane, -1);
  EXPECT_EQ(result.RejectedByName(), "antipodal");
}

TEST(GeometricTest, AntipodalNeedsTheEdgeBranch) {
  // Apex at the origin, axis +z, mu 1 (theta 45 deg): the cone's footprint on
  // z = 1 is the unit disc. The edge x = 0.5 crosses the disc, the vertices are
  // far outside it and the axis point (0, 0, 1) is outside the triangle.
  const Vector3d apex = Vector3d::Zero();
  const Vector3d axis = Vector3d::UnitZ();
  const Vector3d a(0.5, -5.0, 1.0);
  const Vector3d b(0.5, 5.0, 1.0);
  const Vector3d c(5.0, 0.0, 1.0);
  constexpr double kCos2At45 = 0.5;
  EXPECT_EQ(CalcConeTriangleHit(apex, axis, kCos2At45, a, b, c), ConeTriangleHit::kEdge);
  // Moving the edge beyond the disc makes it a miss.
  const Vector3d shift(0.6, 0.0, 0.0);
  EXPECT_EQ(CalcConeTriangleHit(apex, axis, kCos2At45, a + shift, b + shift, c + shift),
            ConeTriangleHit::kNone);
  // The same geometry as a grasp: antipodal is reported true.
  const GeometricResult result = CalcGeometricForceClosure(
      MakeGrasp({apex, a, b, c}, {axis, -Vector3d::UnitZ(), -Vector3d::UnitZ(), -Vector3d::UnitZ()},
                1.0));
  EXPECT_TRUE(result.antipodal);
  EXPECT_NE(result.rejected_by, GeometricStep::kNotAntipodal);
}

TEST(GeometricTest, ConeTriangleBranches) {
  const Vector3d apex = Vector3d::Zero();
  const Vector3d axis = Vector3d::UnitZ();
  constexpr double kCos2At45 = 0.5;
  // A vertex inside.
  EXPECT_EQ(CalcConeTriangleHit(apex, axis, kCos2At45, Vector3d(0.1, 0, 1), Vector3d(5, 0, 1),
                                Vector3d(5, 1, 1)),
            ConeTriangleHit::kVertex);
  // Footprint inside a big triangle.
  EXPECT_EQ(CalcConeTriangleHit(apex, axis, kCos2At45, Vector3d(-10, -10, 1),
                                Vector3d(10, -10, 1), Vector3d(0, 10, 1)),
            ConeTriangleHit::kAxis);
  // The mirrored triangle is on the other nappe: a miss.
  EXPECT_EQ(CalcConeTriangleHit(apex, axis, kCos2At45, Vector3d(-10, -10, -1),
                                Vector3d(10, -10, -1), Vector3d(0, 10, -1)),
            ConeTriangleHit::kNone);
  // A segment (degenerate triangle) crossing the cone with both ends outside.
  EXPECT_EQ(CalcConeTriangleHit(apex, axis, kCos2At45, Vector3d(-3, 0.2, 1), Vector3d(3, 0.2, 1),
                                Vector3d(3, 0.2, 1)),
            ConeTriangleHit::kEdge);
  // A segment passing behind the apex (only the negative nappe): a miss.
  EXPECT_EQ(CalcConeTriangleHit(apex, axis, kCos2At45, Vector3d(-3, 0.2, -1),
                                Vector3d(3, 0.2, -1), Vector3d(0, 5, -1)),
            ConeTriangleHit::kNone);
}

TEST(GeometricTest, NotFourContacts) {
  const Grasp four = Tetrahedron(0.6);
  const std::array<Contact, 3> three{four[0], four[1], four[2]};
  const GeometricResult result = CalcGeometricForceClosure(Grasp(three));
  EXPECT_FALSE(result.force_closure);
  EXPECT_FALSE(result.antipodal);
  EXPECT_EQ(result.rejected_by, GeometricStep::kNotFourContacts);
  EXPECT_EQ(result.RejectedByName(), "not_four_contacts");
  const std::array<Contact, 5> five{four[0], four[1], four[2], four[3], four[0]};
  EXPECT_EQ(CalcGeometricForceClosure(Grasp(five)).rejected_by, GeometricStep::kNotFourContacts);
}

TEST(GeometricTest, RejectedByNames) {
  GeometricResult result;
  const std::array<std::pair<GeometricStep, const char*>, 4> plain{{
      {GeometricStep::kAccepted, "accepted"},
      {GeometricStep::kNotFourContacts, "not_four_contacts"},
      {GeometricStep::kCoplanar, "coplanar"},
      {GeometricStep::kNotAntipodal, "antipodal"},
  }};
  for (const auto& [step, name] : plain) {
    result.rejected_by = step;
    EXPECT_EQ(result.RejectedByName(), name);
  }
  const std::array<const char*, 3> planes{"P123", "P124", "P134"};
  for (int k = 0; k < 3; ++k) {
    result.plane = k;
    result.rejected_by = GeometricStep::kNoFrictionFan;
    EXPECT_EQ(result.RejectedByName(), std::string("friction_fan:") + planes[static_cast<std::size_t>(k)]);
    result.rejected_by = GeometricStep::kNoPlanarEquilibrium;
    EXPECT_EQ(result.RejectedByName(), std::string("equilibrium:") + planes[static_cast<std::size_t>(k)]);
  }
}

TEST(GeometricTest, BadOptionsThrowWithTheValue) {
  GeometricOptions options;
  options.coplanar_tolerance = -1.0;
  try {
    CalcGeometricForceClosure(Tetrahedron(0.6), options);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("coplanar_tolerance -1"), std::string::npos) << e.what();
  }
  options.coplanar_tolerance = std::nan("");
  EXPECT_THROW(ValidateGeometricOptions(options), std::invalid_argument);
  options.coplanar_tolerance = INFINITY;
  EXPECT_THROW(ValidateGeometricOptions(options), std::invalid_argument);
  options.coplanar_tolerance = 0.0;
  EXPECT_NO_THROW(ValidateGeometricOptions(options));
}

// ---------------------------------------------------------------------------
// Antipodal exactness against dense sampling of the triangle.

// Angle between d and the unit axis n, by atan2 (accurate near 0 and pi).
double AngleTo(const Vector3d& d, const Vector3d& n) { return std::atan2(d.cross(n).norm(), d.dot(n)); }

Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Vector3d v;
  do {
    v = Vector3d(normal(rng), normal(rng), normal(rng));
  } while (v.norm() < 1e-6);
  return v.normalized();
}

enum class Reference { kHit, kMiss, kTie };

// Samples the triangle on a barycentric grid of step 1/n. Every point of the
// triangle is within h = (longest edge)/n of a grid point, and moving by h at
// distance >= r from the apex turns the direction by at most asin(h/r); a grid
// margin larger than that decides, anything closer is a tie.
Reference SampledConeMeetsTriangle(const Vector3d& apex, const Vector3d& axis, double theta,
                                   const Vector3d& a, const Vector3d& b, const Vector3d& c,
                                   int n) {
  double h = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()}) / n;
  double min_margin = INFINITY;  // angle - theta
  double min_distance = INFINITY;
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; i + j <= n; ++j) {
      const Vector3d x = a + (b - a) * (static_cast<double>(i) / n) + (c - a) * (static_cast<double>(j) / n);
      const Vector3d d = x - apex;
      min_margin = std::min(min_margin, AngleTo(d, axis) - theta);
      min_distance = std::min(min_distance, d.norm());
    }
  }
  constexpr double kDecided = 1e-9;  // a sample clearly inside
  if (min_margin < -kDecided) return Reference::kHit;
  const double reach = h >= min_distance ? kPi : std::asin(h / min_distance);
  if (min_margin > 2.0 * reach) return Reference::kMiss;
  return Reference::kTie;
}

TEST(GeometricTest, AntipodalMatchesDenseSampling) {
  constexpr int kCases = 3000;
  constexpr int kGrid = 120;
  std::mt19937_64 rng(20240599);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int hits = 0, misses = 0, ties = 0;
  std::array<int, 4> branch{};
  for (int trial = 0; trial < kCases; ++trial) {
    const Vector3d apex = Vector3d::Zero();
    // Triangle of varied size and shape in front of the apex; the axis aims near
    // its centroid so that hits and misses are both common.
    const Vector3d centre = 2.0 * RandomUnit(rng);
    const double size = 0.2 + 2.0 * unit(rng);
    const Vector3d a = centre + size * RandomUnit(rng);
    const Vector3d b = centre + size * RandomUnit(rng);
    const Vector3d c = centre + size * RandomUnit(rng);
    const Vector3d axis = (centre.normalized() + 0.8 * RandomUnit(rng)).normalized();
    const double mu = 0.05 + 0.8 * unit(rng);
    const double theta = std::atan(mu);
    const ConeTriangleHit hit = CalcConeTriangleHit(apex, axis, 1.0 / (1.0 + mu * mu), a, b, c);
    const Reference expected = SampledConeMeetsTriangle(apex, axis, theta, a, b, c, kGrid);
    if (expected == Reference::kTie) {
      ++ties;
      continue;
    }
    ++branch[static_cast<std::size_t>(hit)];
    if (expected == Reference::kHit) {
      ++hits;
      EXPECT_NE(hit, ConeTriangleHit::kNone) << "trial " << trial;
    } else {
      ++misses;
      EXPECT_EQ(hit, ConeTriangleHit::kNone) << "trial " << trial;
    }
  }
  std::printf("antipodal vs sampling: %d hits, %d misses, %d ties skipped; branches vertex %d "
              "axis %d edge %d\n",
              hits, misses, ties, branch[1], branch[2], branch[3]);
  // The comparison must have exercised every branch and both answers.
  EXPECT_GT(hits, kCases / 10);
  EXPECT_GT(misses, kCases / 10);
  EXPECT_GT(branch[static_cast<std::size_t>(ConeTriangleHit::kVertex)], 0);
  EXPECT_GT(branch[static_cast<std::size_t>(ConeTriangleHit::kAxis)], 0);
  EXPECT_GT(branch[static_cast<std::size_t>(ConeTriangleHit::kEdge)], 0);
  EXPECT_LT(ties, kCases / 10);
}

// ---------------------------------------------------------------------------
// Property tests on random grasps.

// Random grasp families, thumb first, positions about the centroid, inward
// normals. The first two are the paper's Table 1 setups (sphere of radius 0.5 m,
// mu 0.4, fingers opposite the thumb; cylinder of diameter 0.6 m and height 1 m,
// mu 0.6, fingers on the side opposite the thumb); the third puts all four
// contacts anywhere on an ellipsoid with a different mu per contact, which
// reaches the three-point route far more often.
enum class Family { kSphere, kCylinder, kEllipsoid };

const char* FamilyName(Family family) {
  switch (family) {
    case Family::kSphere: return "sphere";
    case Family::kCylinder: return "cylinder";
    case Family::kEllipsoid: return "ellipsoid";
  }
  return "?";
}

Grasp RandomGrasp(Family family, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::array<Vector3d, 4> p;
  std::array<Vector3d, 4> n;
  std::array<double, 4> mu{};
  switch (family) {
    case Family::kSphere: {
      constexpr double kRadius = 0.5;
      // Thumb anywhere; the others on the hemisphere opposite it.
      const Vector3d thumb = RandomUnit(rng);
      p[0] = kRadius * thumb;
      for (std::size_t i = 1; i < 4; ++i) {
        Vector3d d = RandomUnit(rng);
        if (d.dot(thumb) > 0.0) d -= 2.0 * d.dot(thumb) * thumb;
        p[i] = kRadius * d;
      }
      for (std::size_t i = 0; i < 4; ++i) n[i] = -p[i];
      mu.fill(0.4);
      break;
    }
    case Family::kCylinder: {
      constexpr double kRadius = 0.3;
      constexpr double kHalfHeight = 0.5;
      const double a0 = 2.0 * kPi * unit(rng);
      for (std::size_t i = 0; i < 4; ++i) {
        const double a = i == 0 ? a0 : a0 + kPi + kPi * (unit(rng) - 0.5);
        const double z = kHalfHeight * (2.0 * unit(rng) - 1.0);
        p[i] = Vector3d(kRadius * std::cos(a), kRadius * std::sin(a), z);
        n[i] = Vector3d(-std::cos(a), -std::sin(a), 0.0);
      }
      mu.fill(0.6);
      break;
    }
    case Family::kEllipsoid: {
      const Vector3d axes(0.3, 0.5, 0.2);
      for (std::size_t i = 0; i < 4; ++i) {
        const Vector3d d = RandomUnit(rng);
        p[i] = axes.cwiseProduct(d);
        n[i] = -d.cwiseQuotient(axes);  // gradient of the implicit surface, inward
        mu[i] = 0.3 + 0.9 * unit(rng);
      }
      break;
    }
  }
  return MakeGrasp(p, n, mu);
}

// Independent reference for the soundness checks: linearised cones and a cone
// membership test by Lawson-Hanson non-negative least squares (a different
// algorithm from the solver's). The wrenches positively span R^6 iff they have
// rank 6 and -sum(w) is a non-negative combination of them (then sum of
// (1 + x_j) w_j = 0 is a strictly positive combination, and conversely).
using Wrench = Eigen::Matrix<double, 6, 1>;
using WrenchMatrix = Eigen::Matrix<double, 6, Eigen::Dynamic>;

// Edge wrenches of every contact's kEdges-sided pyramid whose edges make the
// angle atan(mu * scale) with the normal; torques divided by the largest
// contact distance. scale = 1/cos(pi/kEdges) circumscribes the true cone.
constexpr int kEdges = 64;
WrenchMatrix PyramidWrenches(const Grasp& grasp, double scale) {
  double length = 0.0;
  for (const Contact& c : grasp.contacts()) length = std::max(length, c.p_OC.norm());
  WrenchMatrix w(6, grasp.size() * kEdges);
  for (int i = 0; i < grasp.size(); ++i) {
    const Vector3d& n = grasp[i].n_O;
    const Vector3d t1 = n.unitOrthogonal();
    const Vector3d t2 = n.cross(t1);
    const double mu = grasp[i].mu * scale;
    for (int k = 0; k < kEdges; ++k) {
      const double a = 2.0 * kPi * k / kEdges;
      const Vector3d f = (n + mu * (std::cos(a) * t1 + std::sin(a) * t2)).normalized();
      w.col(i * kEdges + k) << f, grasp[i].p_OC.cross(f) / length;
    }
  }
  return w;
}

// Lawson-Hanson: the residual |A x - b| of min over x >= 0.
double NnlsResidual(const Eigen::MatrixXd& a, const Eigen::VectorXd& b) {
  constexpr double kGradientTol = 1e-12;
  const Eigen::Index n = a.cols();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  std::vector<bool> passive(static_cast<std::size_t>(n), false);
  for (int outer = 0; outer < 300; ++outer) {
    const Eigen::VectorXd grad = a.transpose() * (b - a * x);
    Eigen::Index best = -1;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (!passive[static_cast<std::size_t>(j)] && grad(j) > kGradientTol &&
          (best < 0 || grad(j) > grad(best))) {
        best = j;
      }
    }
    if (best < 0) break;
    passive[static_cast<std::size_t>(best)] = true;
    for (int inner = 0; inner < 300; ++inner) {
      std::vector<Eigen::Index> ids;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (passive[static_cast<std::size_t>(j)]) ids.push_back(j);
      }
      Eigen::MatrixXd ap(a.rows(), static_cast<Eigen::Index>(ids.size()));
      for (std::size_t k = 0; k < ids.size(); ++k) ap.col(static_cast<Eigen::Index>(k)) = a.col(ids[k]);
      const Eigen::VectorXd z = ap.colPivHouseholderQr().solve(b);
      double step = 1.0;
      for (std::size_t k = 0; k < ids.size(); ++k) {
        const double zk = z(static_cast<Eigen::Index>(k));
        const double xk = x(ids[k]);
        if (zk <= 0.0) step = std::min(step, xk / (xk - zk));
      }
      for (std::size_t k = 0; k < ids.size(); ++k) {
        x(ids[k]) += step * (z(static_cast<Eigen::Index>(k)) - x(ids[k]));
      }
      if (step >= 1.0) break;
      for (std::size_t k = 0; k < ids.size(); ++k) {
        if (x(ids[k]) <= 1e-15) {
          x(ids[k]) = 0.0;
          passive[static_cast<std::size_t>(ids[k])] = false;
        }
      }
    }
  }
  return (a * x - b).norm();
}

bool ReferencePositivelySpans(const WrenchMatrix& w) {
  constexpr double kRankTol = 1e-10;  // eigenvalue ratio of W W^T
  constexpr double kResidualTol = 1e-8;  // relative to the unit wrenches
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(w * w.transpose());
  if (!(eig.eigenvalues()(0) > kRankTol * eig.eigenvalues()(5))) return false;
  const Wrench b = -w.rowwise().sum();
  return NnlsResidual(w, b) <= kResidualTol * (1.0 + b.norm());
}

// A "no" here is a certain no for the true circular cones.
bool OuterReference(const Grasp& grasp) {
  return ReferencePositivelySpans(PyramidWrenches(grasp, 1.0 / std::cos(kPi / kEdges)));
}
// A "yes" here is a certain yes.
bool InnerReference(const Grasp& grasp) { return ReferencePositivelySpans(PyramidWrenches(grasp, 1.0)); }

TEST(GeometricTest, ReferenceSeparatesKnownCases) {
  // The reference itself: the tetrahedron closes with friction; four contacts
  // all pushing up (every force has f_z > 0) and two antipodal contacts (rank 5)
  // do not.
  EXPECT_TRUE(InnerReference(Tetrahedron(0.6)));
  EXPECT_TRUE(OuterReference(Tetrahedron(0.6)));
  Grasp up = Tetrahedron(0.6);
  for (int i = 0; i < 4; ++i) up[i].n_O = Vector3d::UnitZ();
  EXPECT_FALSE(OuterReference(up));
  const std::array<Contact, 2> pair{MakeContact(Vector3d(0, 0, 1), Vector3d(0, 0, -1), 1.0),
                                    MakeContact(Vector3d(0, 0, -1), Vector3d(0, 0, 1), 1.0)};
  EXPECT_FALSE(OuterReference(Grasp(pair)));
}

// Planar wrenches (f.e1, f.e2, moment about p_ref / length) of the two edges of
// each contact's fan in the plane of contacts ids, computed with the paper's own
// trigonometric formulas (eqs. 7-12), independently of the implementation.
std::vector<Vector3d> PaperFanWrenches(const Grasp& grasp, const std::array<int, 3>& ids) {
  const Vector3d& p1 = grasp[ids[0]].p_OC;
  const Vector3d& p2 = grasp[ids[1]].p_OC;
  const Vector3d& p3 = grasp[ids[2]].p_OC;
  const Vector3d n_k = (p2 - p1).cross(p3 - p2).normalized();          // eq. 7
  const Vector3d e1 = (p2 - p1).normalized();
  const Vector3d e2 = n_k.cross(e1);
  const double length = std::max({(p2 - p1).norm(), (p3 - p2).norm(), (p1 - p3).norm()});
  std::vector<Vector3d> out;
  for (const int id : ids) {
    const Contact& c = grasp[id];
    const double theta = std::atan(c.mu);
    const double lambda = std::acos(n_k.dot(c.n_O));                    // eq. 8
    const double phi = std::abs(kPi / 2.0 - lambda);                     // eq. 9
    if (!(phi < theta)) continue;
    const double alpha = std::asin(std::sqrt(std::pow(std::sin(theta), 2) -
                                             std::pow(std::cos(theta) * std::tan(phi), 2)));  // eq. 10
    const Vector3d n_s = (c.n_O - n_k * std::cos(lambda)) / std::sin(lambda);  // eq. 11
    for (const double sign : {1.0, -1.0}) {
      const Vector3d f = (n_s * std::cos(alpha) + sign * n_k.cross(n_s) * std::sin(alpha)).normalized();  // eq. 12
      out.emplace_back(f.dot(e1), f.dot(e2), (c.p_OC - p1).cross(f).dot(n_k) / length);
    }
  }
  return out;
}

TEST(GeometricTest, PrintedThreePointConditionCanAcceptAnOpenPlane) {
  // Found by random search: in plane P123 no pair is antipodal, all three fans
  // exist and the projected normals pass eqs. 25-26, yet the fans cannot balance
  // every in-plane wrench (the normals' lines of action are not concurrent and
  // the fans are too narrow to make up for it).
  const Grasp grasp = MakeGrasp(
      {Vector3d(1.0787386904378486, 1.2032819808140387, 0.67433215377534328),
       Vector3d(0.8340797949991543, -0.99859654373483686, -1.1708868542571362),
       Vector3d(-1.0490249532937985, 0.96007995104367483, -0.78878551503489946),
       Vector3d(-0.99508311873912803, -1.2494663704096522, 0.6232036675919852)},
      {Vector3d(-0.68911416752739552, -0.6280986420364234, -0.36140525727363909),
       Vector3d(-0.4017240119645703, 0.58641742922893147, 0.70337217524410289),
       Vector3d(0.62697836588400135, -0.66088541630389341, 0.41246647770486378),
       Vector3d(0.62978164378231771, 0.65124867950004883, -0.42337954438574904)},
      0.42489814959025551);
  GeometricOptions printed;
  printed.confirm_three_point = false;
  EXPECT_TRUE(CalcGeometricForceClosure(grasp, printed).force_closure);
  const GeometricResult confirmed = CalcGeometricForceClosure(grasp);
  EXPECT_FALSE(confirmed.force_closure);
  EXPECT_EQ(confirmed.RejectedByName(), "equilibrium:P123");
  // Independent evidence that P123 is not in planar force closure: with the
  // fans from the paper's formulas, -sum(w) is not a non-negative combination of
  // the six fan-edge wrenches w (Lawson-Hanson, far from rounding).
  const std::vector<Vector3d> fans = PaperFanWrenches(grasp, {0, 1, 2});
  ASSERT_EQ(fans.size(), 6u);
  Eigen::MatrixXd w(3, 6);
  for (int k = 0; k < 6; ++k) w.col(k) = fans[static_cast<std::size_t>(k)].normalized();
  const Eigen::VectorXd b = -w.rowwise().sum();
  constexpr double kClearlyOutside = 1e-4;
  EXPECT_GT(NnlsResidual(w, b), kClearlyOutside * b.norm());
  // Sanity of that evidence: the same check passes for the tetrahedron's P123.
  const std::vector<Vector3d> closed = PaperFanWrenches(Tetrahedron(0.6), {0, 1, 2});
  ASSERT_EQ(closed.size(), 6u);
  for (int k = 0; k < 6; ++k) w.col(k) = closed[static_cast<std::size_t>(k)].normalized();
  const Eigen::VectorXd b_closed = -w.rowwise().sum();
  EXPECT_LT(NnlsResidual(w, b_closed), 1e-10 * (1.0 + b_closed.norm()));
  // In 3-D this grasp happens to close all the same (the other planes' forces
  // help): the confirmation is conservative, as a sufficient test may be.
  EXPECT_TRUE(InnerReference(grasp));
}

TEST(GeometricTest, ExactPlanarCheckAcceptsWhereConcurrencyFails) {
  // Found by random search: in one plane the projected normal lines are far
  // from concurrent, so the cheap concurrency construction fails, yet the fans
  // close the plane; only the exact positive-span check accepts it.
  const Grasp grasp = MakeGrasp(
      {Vector3d(1.0523885181045485, 0.9265847570172725, 0.83799044954052104),
       Vector3d(0.90816324168823548, -0.85387528183619765, -0.61597608553885164),
       Vector3d(-1.3758795276386013, 0.97476462408992681, -0.98191166890407378),
       Vector3d(-0.98727739175832019, -0.92607414763586504, 0.83824091649676036)},
      {Vector3d(-0.49614637816226942, -0.64743475282081453, -0.57850411604094332),
       Vector3d(-0.76083344605874914, 0.43302325822049265, 0.48334596843097499),
       Vector3d(0.8207960985570083, -0.3617469702835846, 0.44207792761485054),
       Vector3d(0.5108133615305146, 0.75470723837408282, -0.41168761704435697)},
      0.65686655520104587);
  EXPECT_TRUE(CalcGeometricForceClosure(grasp).force_closure);
  EXPECT_TRUE(InnerReference(grasp));  // and it is force closure indeed
}

struct Tally {
  int sets = 0, antipodal = 0, geometric = 0, paper = 0;
  int paper_false_yes = 0;   // printed condition yes, confirmed no, outer reference no
  int confirm_removed = 0;   // paper yes, confirmed no
  int exact_yes = 0;         // ForceClosureSolver yes among all sets
  int inner_disagree = 0;    // geometric yes, inscribed-pyramid LP no (linearisation)
};

class GeometricPropertyTest : public ::testing::TestWithParam<Family> {};

TEST_P(GeometricPropertyTest, YesIsForceClosureAndConfirmationOnlyRemovesYeses) {
  constexpr int kSets = 3000;
  std::mt19937_64 rng(599 + static_cast<int>(GetParam()));
  GeometricOptions paper_options;
  paper_options.confirm_three_point = false;
  ForceClosureSolver solver;
  Tally tally;
  for (int trial = 0; trial < kSets; ++trial) {
    const Grasp grasp = RandomGrasp(GetParam(), rng);
    const GeometricResult result = CalcGeometricForceClosure(grasp);
    const GeometricResult paper = CalcGeometricForceClosure(grasp, paper_options);
    ++tally.sets;
    tally.antipodal += result.antipodal ? 1 : 0;
    tally.geometric += result.force_closure ? 1 : 0;
    tally.paper += paper.force_closure ? 1 : 0;
    const bool exact = solver.CalcForceClosure(grasp);
    tally.exact_yes += exact ? 1 : 0;
    // The confirmation can only turn yeses into noes; the earlier steps agree.
    if (result.force_closure) {
      EXPECT_TRUE(paper.force_closure) << "trial " << trial;
    }
    EXPECT_EQ(result.antipodal, paper.antipodal);
    EXPECT_EQ(result.coplanar, paper.coplanar);
    if (paper.force_closure && !result.force_closure) {
      ++tally.confirm_removed;
      EXPECT_EQ(result.rejected_by, GeometricStep::kNoPlanarEquilibrium);
    }
    if (result.force_closure) {
      // Soundness: a yes must be force closure, by the exact solver and by the
      // independent LP on circumscribed pyramids (a certain no if it fails).
      EXPECT_TRUE(exact) << "trial " << trial;
      EXPECT_TRUE(OuterReference(grasp)) << "trial " << trial;
      if (!InnerReference(grasp)) ++tally.inner_disagree;
    }
    if (paper.force_closure && !result.force_closure && !OuterReference(grasp)) {
      ++tally.paper_false_yes;
    }
  }
  std::printf("%s: %d sets, antipodal %d, geometric %d, exact %d; printed three-point "
              "condition: %d yes, %d removed by the confirmation, %d certainly not force "
              "closure; geometric yes but inscribed %d-pyramid no: %d\n",
              FamilyName(GetParam()), tally.sets, tally.antipodal, tally.geometric,
              tally.exact_yes, tally.paper, tally.confirm_removed, tally.paper_false_yes, kEdges,
              tally.inner_disagree);
  // Each family must produce yeses, or the soundness checks above are vacuous.
  EXPECT_GT(tally.geometric, kSets / 100);
}

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  q.normalize();
  return q.toRotationMatrix();
}

TEST_P(GeometricPropertyTest, InvariantUnderRigidMotion) {
  constexpr int kSets = 3000;
  std::mt19937_64 rng(1599 + static_cast<int>(GetParam()));
  std::uniform_real_distribution<double> offset(-2.0, 2.0);
  int yes = 0;
  for (int trial = 0; trial < kSets; ++trial) {
    const Grasp grasp = RandomGrasp(GetParam(), rng);
    const Eigen::Matrix3d R_WO = RandomRotation(rng);
    const Vector3d p_WO(offset(rng), offset(rng), offset(rng));
    Grasp moved = grasp;
    for (int i = 0; i < 4; ++i) {
      moved[i].p_OC = p_WO + R_WO * grasp[i].p_OC;
      moved[i].n_O = (R_WO * grasp[i].n_O).normalized();
    }
    const GeometricResult a = CalcGeometricForceClosure(grasp);
    const GeometricResult b = CalcGeometricForceClosure(moved);
    yes += a.force_closure ? 1 : 0;
    EXPECT_EQ(a.force_closure, b.force_closure) << "trial " << trial;
    EXPECT_EQ(a.coplanar, b.coplanar) << "trial " << trial;
    EXPECT_EQ(a.antipodal, b.antipodal) << "trial " << trial;
    EXPECT_EQ(a.rejected_by, b.rejected_by) << "trial " << trial;
    EXPECT_EQ(a.plane, b.plane) << "trial " << trial;
  }
  EXPECT_GT(yes, kSets / 100);
}

TEST_P(GeometricPropertyTest, InvariantUnderPermutingTheFingers) {
  // Permuting P2..P4 permutes the contact planes and the contacts within them:
  // the verdict must not change (the deciding plane may).
  constexpr int kSets = 3000;
  std::mt19937_64 rng(2599 + static_cast<int>(GetParam()));
  constexpr std::array<std::array<int, 3>, 5> kPermutations{
      {{1, 3, 2}, {2, 1, 3}, {2, 3, 1}, {3, 1, 2}, {3, 2, 1}}};
  int yes = 0;
  for (int trial = 0; trial < kSets; ++trial) {
    const Grasp grasp = RandomGrasp(GetParam(), rng);
    for (const GeometricOptions& options : {GeometricOptions{}, GeometricOptions{1e-9, false}}) {
      const GeometricResult a = CalcGeometricForceClosure(grasp, options);
      yes += a.force_closure ? 1 : 0;
      for (const auto& perm : kPermutations) {
        Grasp permuted = grasp;
        for (std::size_t i = 0; i < 3; ++i) permuted[static_cast<int>(i) + 1] = grasp[perm[i]];
        const GeometricResult b = CalcGeometricForceClosure(permuted, options);
        EXPECT_EQ(a.force_closure, b.force_closure) << "trial " << trial;
        EXPECT_EQ(a.coplanar, b.coplanar) << "trial " << trial;
        EXPECT_EQ(a.antipodal, b.antipodal) << "trial " << trial;
      }
    }
  }
  EXPECT_GT(yes, kSets / 100);
}

TEST_P(GeometricPropertyTest, MonotoneInFriction) {
  constexpr int kSets = 3000;
  std::mt19937_64 rng(3599 + static_cast<int>(GetParam()));
  int yes = 0;
  int gained = 0;
  for (int trial = 0; trial < kSets; ++trial) {
    const Grasp grasp = RandomGrasp(GetParam(), rng);
    Grasp doubled = grasp;
    for (int i = 0; i < 4; ++i) doubled[i].mu = 2.0 * grasp[i].mu;
    const GeometricResult a = CalcGeometricForceClosure(grasp);
    const GeometricResult b = CalcGeometricForceClosure(doubled);
    yes += a.force_closure ? 1 : 0;
    gained += !a.force_closure && b.force_closure ? 1 : 0;
    if (a.force_closure) {
      EXPECT_TRUE(b.force_closure) << "trial " << trial;
    }
    if (a.antipodal) {
      EXPECT_TRUE(b.antipodal) << "trial " << trial;
    }
  }
  EXPECT_GT(yes, kSets / 100);
  EXPECT_GT(gained, 0);  // more friction must also close grasps that were open
}

INSTANTIATE_TEST_SUITE_P(Families, GeometricPropertyTest,
                         ::testing::Values(Family::kSphere, Family::kCylinder,
                                           Family::kEllipsoid),
                         [](const ::testing::TestParamInfo<Family>& info) {
                           return std::string(FamilyName(info.param));
                         });

}  // namespace
}  // namespace grasp
