#include "grasp/force_closure.h"

#include <algorithm>
#include <chrono>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <new>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "grasp/internal/epa_polytope.h"
#include "grasp/internal/wrench_space.h"
#include "reference_lp.h"

// Counts heap allocations so that tests can check the solver's hot paths make none.
namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// GCC cannot see that this malloc pairs with the free below.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace grasp {
namespace {

using testing::ReferenceForceClosure;

constexpr double kPi = std::numbers::pi;

Contact C(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double mu) {
  return MakeContact(p, n, mu);
}

Grasp MakeGrasp(const std::vector<Contact>& contacts) { return Grasp(contacts); }

// Contacts on a sphere of radius r at the given unit directions, normals to the centre.
Grasp SphereGrasp(const std::vector<Eigen::Vector3d>& directions, double r, double mu) {
  std::vector<Contact> contacts;
  for (const Eigen::Vector3d& d : directions) {
    contacts.push_back(C(r * d.normalized(), -d, mu));
  }
  return MakeGrasp(contacts);
}

std::vector<Eigen::Vector3d> TetrahedronDirections() {
  return {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, -1, -1), Eigen::Vector3d(-1, 1, -1),
          Eigen::Vector3d(-1, -1, 1)};
}

// Three contacts 120 degrees apart on the equator of a sphere, normals tilted
// upwards (towards +z) by beta out of the equatorial plane.
Grasp TiltedEquatorGrasp(double beta, double mu) {
  std::vector<Contact> contacts;
  for (int i = 0; i < 3; ++i) {
    const double a = 2.0 * kPi * i / 3.0;
    const Eigen::Vector3d radial(std::cos(a), std::sin(a), 0.0);
    contacts.push_back(
        C(0.04 * radial, -std::cos(beta) * radial + std::sin(beta) * Eigen::Vector3d::UnitZ(), mu));
  }
  return MakeGrasp(contacts);
}

// Random grasp: k contacts around a 5 cm object, normals roughly towards the centre
// (spread controls how far they stray), mu in [mu_lo, mu_hi].
Grasp RandomGrasp(std::mt19937_64& rng, int k, double spread, double mu_lo = 0.2,
                  double mu_hi = 1.0) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<Contact> contacts;
  for (int i = 0; i < k; ++i) {
    Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    d.normalize();
    const double r = 0.05 * (0.5 + uni(rng));
    Eigen::Vector3d noise(gauss(rng), gauss(rng), gauss(rng));
    const Eigen::Vector3d n = -d + spread * noise;
    const double mu = mu_lo + (mu_hi - mu_lo) * uni(rng);
    contacts.push_back(C(r * d, n, mu));
  }
  return MakeGrasp(contacts);
}

Grasp Transformed(const Grasp& g, const Eigen::Isometry3d& x) {
  std::vector<Contact> contacts;
  for (const Contact& c : g.contacts()) {
    contacts.push_back(C(x * c.p_OC, x.linear() * c.n_O, c.mu));
  }
  return MakeGrasp(contacts);
}

Grasp Scaled(const Grasp& g, double mu_scale) {
  std::vector<Contact> contacts;
  for (const Contact& c : g.contacts()) contacts.push_back(C(c.p_OC, c.n_O, c.mu * mu_scale));
  return MakeGrasp(contacts);
}

// One solver per cone model, reused as a worker would.
ForceClosureSolver& SolverFor(int edges) {
  static std::map<int, ForceClosureSolver> solvers;
  auto it = solvers.find(edges);
  if (it == solvers.end()) {
    it = solvers.emplace(edges, ForceClosureSolver(ForceClosureOptions{.cone_edges = edges})).first;
  }
  return it->second;
}

bool Fc(const Grasp& g, int edges = 0) { return SolverFor(edges).CalcForceClosure(g); }

// ---------------------------------------------------------------- options

TEST(ForceClosureOptionsTest, RejectsBadConeEdgesNamingFieldAndValue) {
  for (int edges : {2, -1, 65}) {
    try {
      ForceClosureSolver solver(ForceClosureOptions{.cone_edges = edges});
      FAIL() << "cone_edges " << edges << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("cone_edges"), std::string::npos) << what;
      EXPECT_NE(what.find(std::to_string(edges)), std::string::npos) << what;
    }
  }
}

TEST(ForceClosureOptionsTest, RejectsNonFiniteOrOutOfRangeLength) {
  for (double length : {std::nan(""), std::numeric_limits<double>::infinity(), 1e300, 1e-300,
                        0.5 * kMinCharacteristicLength, 2.0 * kMaxCharacteristicLength}) {
    try {
      ValidateForceClosureOptions(ForceClosureOptions{.characteristic_length = length});
      FAIL() << "length " << length << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("characteristic_length"), std::string::npos) << what;
      std::ostringstream value;
      value << length;  // as the message prints it
      EXPECT_NE(what.find(value.str()), std::string::npos) << what;
    }
  }
}

TEST(ForceClosureOptionsTest, AcceptsValidOptions) {
  EXPECT_NO_THROW(ValidateForceClosureOptions({}));
  EXPECT_NO_THROW(ValidateForceClosureOptions({.cone_edges = 3}));
  EXPECT_NO_THROW(ValidateForceClosureOptions({.cone_edges = 64, .characteristic_length = 0.1}));
  EXPECT_NO_THROW(ValidateForceClosureOptions({.characteristic_length = -1.0}));
  EXPECT_NO_THROW(ValidateForceClosureOptions({.characteristic_length = kMinCharacteristicLength}));
  EXPECT_NO_THROW(ValidateForceClosureOptions({.characteristic_length = kMaxCharacteristicLength}));
}

// ---------------------------------------------------------------- hand-made cases

// Normals through the centre make the normal forces balance among themselves and
// friction supplies every torque, so the tetrahedron closes with ANY mu > 0 (the
// LP reference agrees); what shrinks with mu is the quality.
TEST(ForceClosureCasesTest, TetrahedronOnSphereClosesForAnyFriction) {
  for (double mu : {0.01, 0.1, 0.5, 2.0}) {
    const Grasp g = SphereGrasp(TetrahedronDirections(), 0.05, mu);
    EXPECT_TRUE(Fc(g)) << mu;
    EXPECT_TRUE(Fc(g, 8)) << mu;
    EXPECT_TRUE(ReferenceForceClosure(g, 8).force_closure) << mu;
  }
  ForceClosureSolver solver;
  const double eps_small = solver.CalcEpsilon(SphereGrasp(TetrahedronDirections(), 0.05, 0.05));
  const double eps_large = solver.CalcEpsilon(SphereGrasp(TetrahedronDirections(), 0.05, 0.5));
  EXPECT_GT(eps_small, 0.0);
  EXPECT_GT(eps_large, 2.0 * eps_small);
}

// The same tetrahedron with every normal turned away from the centre by beta, all
// about the same axis sense (a pinwheel): with mu < tan(beta) no cone contains the
// centre direction, and the grasp opens for small enough friction.
TEST(ForceClosureCasesTest, PinwheelTetrahedronNeedsFriction) {
  const double beta = 0.5;
  std::vector<Contact> contacts;
  for (const Eigen::Vector3d& d0 : TetrahedronDirections()) {
    const Eigen::Vector3d d = d0.normalized();
    const Eigen::Vector3d tangent = Eigen::Vector3d::UnitZ().cross(d).normalized();
    contacts.push_back(C(0.05 * d, -std::cos(beta) * d + std::sin(beta) * tangent, 0.05));
  }
  const Grasp g = MakeGrasp(contacts);
  EXPECT_FALSE(Fc(g));
  EXPECT_FALSE(ReferenceForceClosure(g, 16).force_closure);
  EXPECT_TRUE(Fc(g.WithFriction(1.0)));
  EXPECT_TRUE(ReferenceForceClosure(g.WithFriction(1.0), 16).force_closure);
}

TEST(ForceClosureCasesTest, TwoAntipodalContactsNeverCloseIn3d) {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  for (double mu : {0.3, 1.0, 10.0}) {
    const Grasp g = MakeGrasp({C(0.05 * x, -x, mu), C(-0.05 * x, x, mu)});
    EXPECT_FALSE(Fc(g)) << mu;
    EXPECT_FALSE(Fc(g, 16)) << mu;
    const testing::ReferenceVerdict ref = ReferenceForceClosure(g, 16);
    EXPECT_EQ(ref.rank, 5);  // no torque about the contact line
    EXPECT_FALSE(ref.force_closure);
  }
}

TEST(ForceClosureCasesTest, CoplanarEquatorContactsCanClose) {
  // Normals through the centre: closed for any friction.
  for (double mu : {0.05, 0.5}) {
    EXPECT_TRUE(Fc(TiltedEquatorGrasp(0.0, mu))) << mu;
    EXPECT_TRUE(ReferenceForceClosure(TiltedEquatorGrasp(0.0, mu), 8).force_closure) << mu;
  }
  // Tilted by beta: all forces push up unless the cones reach the horizontal, so
  // the grasp closes exactly when mu > tan(beta).
  const double beta = 0.3;
  EXPECT_FALSE(Fc(TiltedEquatorGrasp(beta, 0.99 * std::tan(beta))));
  EXPECT_TRUE(Fc(TiltedEquatorGrasp(beta, 1.01 * std::tan(beta))));
  EXPECT_FALSE(ReferenceForceClosure(TiltedEquatorGrasp(beta, 0.28), 16).force_closure);
  EXPECT_TRUE(ReferenceForceClosure(TiltedEquatorGrasp(beta, 0.36), 16).force_closure);
}

TEST(ForceClosureCasesTest, FaceDownContactsCannotResistAPull) {
  std::vector<Contact> contacts;
  for (int i = 0; i < 4; ++i) {
    const double a = 2.0 * kPi * i / 4.0;
    contacts.push_back(C(Eigen::Vector3d(0.03 * std::cos(a), 0.03 * std::sin(a), 0.02),
                         -Eigen::Vector3d::UnitZ(), 2.0));
  }
  const Grasp g = MakeGrasp(contacts);
  EXPECT_FALSE(Fc(g));
  EXPECT_FALSE(Fc(g, 32));
  EXPECT_FALSE(ReferenceForceClosure(g, 8).force_closure);
  ForceClosureSolver solver;
  EXPECT_EQ(solver.CalcEpsilon(g), 0.0);
  EXPECT_TRUE(std::isnan(solver.CalcMinFriction(g)));
}

TEST(ForceClosureCasesTest, TiltedEquatorMinFrictionIsTanBeta) {
  constexpr double kRelTol = 1e-3;  // well above the search's 1e-4 and the margin
  for (double beta : {0.2, 0.3, 0.6}) {
    ForceClosureSolver solver;
    const double min_mu = solver.CalcMinFriction(TiltedEquatorGrasp(beta, 1.0));
    EXPECT_NEAR(min_mu, std::tan(beta), kRelTol * std::tan(beta)) << beta;
  }
}

TEST(ForceClosureCasesTest, MinFrictionAtTheFloorWhenAnyFrictionCloses) {
  ForceClosureSolver solver;
  // 1e-4 of mu, unless that is below the smallest friction accepted: a min_mu
  // must be a friction coefficient one can give back.
  EXPECT_DOUBLE_EQ(solver.CalcMinFriction(SphereGrasp(TetrahedronDirections(), 0.05, 0.8)), kMinFriction);
  EXPECT_DOUBLE_EQ(solver.CalcMinFriction(SphereGrasp(TetrahedronDirections(), 0.05, 20.0)), kMinFrictionFloor * 20.0);
  const double at_least = solver.CalcMinFriction(SphereGrasp(TetrahedronDirections(), 0.05, kMinFriction));
  EXPECT_DOUBLE_EQ(at_least, kMinFriction);
}

// With one mu for every contact, the search does not decide that mu twice.
TEST(ForceClosureCasesTest, MinFrictionDecidesACommonMuOnce) {
  const Grasp common = TiltedEquatorGrasp(0.3, 1.0);
  ForceClosureSolver solver;
  solver.CalcMinFriction(common);
  const std::int64_t common_verdicts = solver.stats().verdicts;
  std::vector<Contact> contacts(common.contacts().begin(), common.contacts().end());
  contacts[0].mu = 0.9;  // the largest mu is then not every contact's
  solver.ResetStats();
  solver.CalcMinFriction(Grasp(contacts));
  EXPECT_EQ(solver.stats().verdicts, common_verdicts + 1);
}

// ---------------------------------------------------------------- support function

TEST(WrenchSpaceTest, SupportMatchesBruteForce) {
  constexpr double kTol = 1e-12;
  constexpr double kSampledTol = 1e-6;  // 4000 samples: gaps of (pi/4000)^2/2
  std::mt19937_64 rng(13);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Grasp g = RandomGrasp(rng, 2 + trial % 7, 0.6);
    const double length = testing::ReferenceLength(g);
    internal::Vector6d u;
    for (int r = 0; r < 6; ++r) u(r) = gauss(rng);
    for (int edges : {3, 4, 7, 32, 64}) {
      internal::WrenchSpace ws;
      internal::BuildWrenchSpace(g, edges, length, 0.0, &ws);
      internal::Vector6d s;
      const double h = internal::CalcSupport(ws, u, &s);
      double best = -1e300;
      for (const testing::Wrench& w : testing::EdgeWrenches(g, edges, length)) {
        best = std::max(best, u.dot(w));
      }
      EXPECT_NEAR(h, best, kTol) << edges;
      EXPECT_NEAR(u.dot(s), h, kTol);
    }
    if (trial % 5 != 0) continue;  // sampling the circles is slow
    internal::WrenchSpace ws;
    internal::BuildWrenchSpace(g, 0, length, 0.0, &ws);
    internal::Vector6d s;
    const double h = internal::CalcSupport(ws, u, &s);
    double sampled = -1e300;
    for (const testing::Wrench& w : testing::EdgeWrenches(g, 4000, length)) {
      sampled = std::max(sampled, u.dot(w));
    }
    EXPECT_GE(h, sampled - kTol);
    EXPECT_LE(h, sampled + kSampledTol * u.norm());
    EXPECT_NEAR(u.dot(s), h, kTol);
  }
}

// ---------------------------------------------------------------- properties

struct Disagreements {
  int total{0};
  int unexplained{0};
};

// The linearised verdict must equal the LP reference's; a disagreement is allowed
// only where a 0.1% change of friction flips the reference (the boundary).
TEST(ForceClosurePropertyTest, LinearisedVerdictMatchesLpReference) {
  constexpr double kBoundaryBand = 1e-3;  // relative change of mu
  constexpr int kMaxBoundaryCases = 4;    // of 3000
  std::mt19937_64 rng(20261213);
  std::uniform_int_distribution<int> contacts(2, 8);
  const std::vector<int> edge_counts = {3, 4, 8, 16};
  int fc = 0, total = 0;
  Disagreements d;
  for (int trial = 0; trial < 3000; ++trial) {
    const int k = trial % 3 == 0 ? contacts(rng) : 4;
    const int edges = edge_counts[static_cast<std::size_t>(trial) % edge_counts.size()];
    const Grasp g = RandomGrasp(rng, k, 0.6);
    ForceClosureSolver solver(ForceClosureOptions{.cone_edges = edges});
    const bool ours = solver.CalcForceClosure(g);
    const bool ref = ReferenceForceClosure(g, edges).force_closure;
    ++total;
    fc += ref ? 1 : 0;
    if (ours != ref) {
      ++d.total;
      const bool lo = ReferenceForceClosure(Scaled(g, 1.0 - kBoundaryBand), edges).force_closure;
      const bool hi = ReferenceForceClosure(Scaled(g, 1.0 + kBoundaryBand), edges).force_closure;
      if (lo == hi) ++d.unexplained;
    }
  }
  std::printf("linearised vs LP: %d grasps, %d force closure, %d boundary disagreements\n",
              total, fc, d.total);
  EXPECT_EQ(d.unexplained, 0);
  EXPECT_LE(d.total, kMaxBoundaryCases);
  // The sample must exercise both answers.
  EXPECT_GT(fc, total / 10);
  EXPECT_LT(fc, total * 9 / 10);
}

// Contacts on a cylinder's side have horizontal normals, so the horizontal cone
// edges' wrenches and the centroid all lie in the hyperplane f_z = 0: the
// containment iteration then lands on flat simplices and must escape them.
TEST(ForceClosurePropertyTest, StructuredCylinderGraspsMatchLpReference) {
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  int fc = 0, disagreements = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    std::vector<Contact> contacts;
    for (int i = 0; i < 4; ++i) {
      const double a = 2.0 * kPi * uni(rng);
      const double z = uni(rng) - 0.5;
      contacts.push_back(C(Eigen::Vector3d(0.3 * std::cos(a), 0.3 * std::sin(a), z),
                           Eigen::Vector3d(-std::cos(a), -std::sin(a), 0.0), 0.6));
    }
    const Grasp g = MakeGrasp(contacts);
    const int edges = trial % 2 == 0 ? 8 : 4;
    const bool ref = ReferenceForceClosure(g, edges).force_closure;
    fc += ref ? 1 : 0;
    if (Fc(g, edges) != ref) ++disagreements;
    // The epsilon search starts from the (possibly escaped) verdict simplex.
    if (ref && trial < 300) {
      constexpr double kRelTol = 1e-5;
      const double eps_ref = testing::QhullEpsilon(
          testing::EdgeWrenches(g, edges, testing::ReferenceLength(g)));
      EXPECT_NEAR(SolverFor(edges).CalcEpsilon(g), eps_ref, kRelTol * eps_ref) << trial;
    }
  }
  EXPECT_EQ(disagreements, 0);
  EXPECT_GT(fc, 300);
}

// Two antipodal pairs on perpendicular axes (a square), exact and perturbed by
// tiny noise: the primitive centroid is at or within ~noise of the origin, and
// many sets of primitive wrenches span hyperplanes through it. The verdict must
// not depend on the torque length L, and epsilon must match the Qhull reference
// (linearised) or the 64-edge bracket (exact), for every L and cone model.
TEST(ForceClosurePropertyTest, SymmetricAntipodalPairsCloseAtEveryLength) {
  constexpr double kRelTol = 1e-5;  // linearised: the search stops at 1e-6
  // Exact: a lower bound within 1e-3 of the truth, or, where these symmetric
  // cones exhaust the search's capacity (counted in epsilon_capped), within the
  // bracket it reached (measured: 0.12 % wide).
  constexpr double kExactRelTol = 5e-3;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const std::array<Eigen::Vector3d, 4> p = {Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d(-0.5, 0, 0),
                                            Eigen::Vector3d(0, 0.5, 0), Eigen::Vector3d(0, -0.5, 0)};
  int cases = 0;
  for (const double noise : {0.0, 1e-12, 1e-9, 1e-7}) {
    for (int draw = 0; draw < 2; ++draw) {
      std::vector<Contact> contacts;
      for (const Eigen::Vector3d& point : p) {
        const Eigen::Vector3d jitter_p(gauss(rng), gauss(rng), gauss(rng));
        const Eigen::Vector3d jitter_n(gauss(rng), gauss(rng), gauss(rng));
        contacts.push_back(C(point + noise * jitter_p, -point.normalized() + noise * jitter_n, 0.6));
      }
      const Grasp g = MakeGrasp(contacts);
      for (const double length : {0.5, 0.9, 1.0, 2.0}) {
        // The circular cones lie between inscribed pyramids and pyramids of
        // mu / cos(pi/N) (32 edges: hulls of 64 edges take Qhull seconds here).
        constexpr int kBracketEdges = 32;
        const double inner = testing::QhullEpsilon(
            testing::EdgeWrenches(g, kBracketEdges, testing::ReferenceLength(g, length)));
        const double outer = testing::QhullEpsilon(testing::EdgeWrenches(
            g, kBracketEdges, testing::ReferenceLength(g, length), 0.6 / std::cos(kPi / kBracketEdges)));
        for (const int edges : {0, 4, 8, 12}) {
          SCOPED_TRACE(::testing::Message() << "noise " << noise << " draw " << draw << " L " << length
                                            << " edges " << edges);
          ForceClosureSolver solver(ForceClosureOptions{.cone_edges = edges, .characteristic_length = length});
          ++cases;
          ASSERT_TRUE(solver.CalcForceClosure(g));
          const double epsilon = solver.CalcEpsilon(g);
          if (edges == 0) {
            EXPECT_GE(epsilon, inner * (1.0 - kExactRelTol));
            EXPECT_LE(epsilon, outer);
          } else {
            // (The LP reference cycles on such degenerate input; the hull decides.)
            const double ref =
                testing::QhullEpsilon(testing::EdgeWrenches(g, edges, testing::ReferenceLength(g, length)));
            EXPECT_GT(ref, 0.0);
            EXPECT_NEAR(epsilon, ref, kRelTol * ref);
          }
          if (edges > 0) {
            EXPECT_EQ(solver.stats().epsilon_capped, 0);
          }
        }
      }
    }
  }
  EXPECT_EQ(cases, 4 * 2 * 4 * 4);
}

// Two antipodal pairs, one of them offset along z: deep in closure (its
// three-contact subset alone closes), but with circular cones the points near
// the origin where the verdict tests containment lie on continuous families of
// hyperplanes spanned by primitive wrenches, and in most poses the verdict used
// to stall there and answer "no" (258 of 300 random rotations at mu 0.6, and with 16- and 32-edge pyramids too).
TEST(ForceClosurePropertyTest, OffsetAntipodalPairsCloseInEveryPose) {
  constexpr int kPoses = 100;
  constexpr int kQhullEvery = 50;  // the reference hull of 128 edges costs ~0.3 s
  constexpr double kExactRelTol = 5e-3;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const std::array<Eigen::Vector3d, 4> p = {Eigen::Vector3d(0.3, 0, 0), Eigen::Vector3d(-0.3, 0, 0),
                                            Eigen::Vector3d(0, 0.3, 0), Eigen::Vector3d(0, -0.3, 0.2)};
  const std::array<Eigen::Vector3d, 4> n = {Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(1, 0, 0),
                                            Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, 1, 0)};
  constexpr double kLength = 0.5;
  ForceClosureSolver solver(ForceClosureOptions{.cone_edges = 0, .characteristic_length = kLength});
  int closed = 0;
  for (const double mu : {0.6, 1.0}) {
    for (int pose = 0; pose < kPoses; ++pose) {
      const Eigen::Quaterniond q =
          pose == 0 ? Eigen::Quaterniond::Identity()
                    : Eigen::Quaterniond(gauss(rng), gauss(rng), gauss(rng), gauss(rng)).normalized();
      const Eigen::Matrix3d R = q.toRotationMatrix();
      std::vector<Contact> contacts;
      for (std::size_t i = 0; i < p.size(); ++i) contacts.push_back(C(R * p[i], R * n[i], mu));
      const Grasp g = MakeGrasp(contacts);
      SCOPED_TRACE(::testing::Message() << "mu " << mu << " pose " << pose);
      const Grasp subset = MakeGrasp({contacts[0], contacts[1], contacts[2]});
      ASSERT_TRUE(solver.CalcForceClosure(subset));
      const bool four = solver.CalcForceClosure(g);
      EXPECT_TRUE(four) << "a grasp holding a force-closure subset is force closure";
      closed += four ? 1 : 0;
      const double epsilon = solver.CalcEpsilon(g);
      EXPECT_GT(epsilon, 0.05);
      if (pose % kQhullEvery == 0) {
        // Between the inscribed 32-edge pyramids' epsilon (a lower bound, by Qhull)
        // and that plus 1 % (the circle lies within 1 - cos(pi/32) = 0.5 % of them).
        constexpr int kBracketEdges = 32;
        constexpr double kPyramidGap = 1e-2;
        const double inner =
            testing::QhullEpsilon(testing::EdgeWrenches(g, kBracketEdges, testing::ReferenceLength(g, kLength)));
        EXPECT_GE(epsilon, inner * (1.0 - kExactRelTol));
        EXPECT_LE(epsilon, inner * (1.0 + kPyramidGap));
      }
    }
  }
  EXPECT_EQ(closed, 2 * kPoses);
}

TEST(ForceClosurePropertyTest, ExactContainsLinearisedAndIsBracketedBy64Edges) {
  constexpr int kEdges = 64;
  constexpr int kMaxBoundaryCases = 3;  // of 2000
  const double circumscribe = 1.0 / std::cos(kPi / kEdges);
  std::mt19937_64 rng(7);
  int violations_inner = 0, boundary_outer = 0, exact_yes = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Grasp g = RandomGrasp(rng, 3 + trial % 4, 0.6);
    const bool exact = Fc(g);
    exact_yes += exact ? 1 : 0;
    for (int edges : {4, 16, kEdges}) {
      if (Fc(g, edges) && !exact) ++violations_inner;
    }
    // Pyramids with mu / cos(pi/N) contain the circular cones.
    if (exact && !Fc(Scaled(g, circumscribe), kEdges)) ++boundary_outer;
  }
  std::printf("exact yes %d of 2000, outer-bracket boundary cases %d\n", exact_yes,
              boundary_outer);
  EXPECT_EQ(violations_inner, 0);
  EXPECT_LE(boundary_outer, kMaxBoundaryCases);
  EXPECT_GT(exact_yes, 200);
}

TEST(ForceClosurePropertyTest, InvariantUnderRigidMotionAndPermutation) {
  constexpr int kMaxBoundaryCases = 3;  // of 1500 per model
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  int changed_exact = 0, changed_linear = 0, fc = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    const Grasp g = RandomGrasp(rng, 3 + trial % 5, 0.6);
    Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
    x.linear() = Eigen::Quaterniond(uni(rng), uni(rng), uni(rng), uni(rng))
                     .normalized()
                     .toRotationMatrix();
    x.translation() = Eigen::Vector3d(uni(rng), uni(rng), uni(rng)) * 0.02;
    std::vector<Contact> permuted(g.contacts().begin(), g.contacts().end());
    std::shuffle(permuted.begin(), permuted.end(), rng);
    const Grasp p = MakeGrasp(permuted);
    const bool base = Fc(g);
    fc += base ? 1 : 0;
    if (Fc(Transformed(p, x)) != base) ++changed_exact;
    // Linearised pyramids turn with the tangent basis, so only translations and
    // permutations leave them unchanged.
    Eigen::Isometry3d shift = Eigen::Isometry3d::Identity();
    shift.translation() = x.translation();
    if (Fc(Transformed(p, shift), 8) != Fc(g, 8)) ++changed_linear;
  }
  std::printf("verdict changes: exact %d, linearised %d of 1500\n", changed_exact,
              changed_linear);
  EXPECT_LE(changed_exact, kMaxBoundaryCases);
  EXPECT_LE(changed_linear, kMaxBoundaryCases);
  EXPECT_GT(fc, 100);
}

TEST(ForceClosurePropertyTest, MonotoneInFriction) {
  std::mt19937_64 rng(5);
  int violations = 0, flips = 0;
  const std::vector<double> scales = {0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.5, 4.0};
  for (int trial = 0; trial < 600; ++trial) {
    const Grasp g = RandomGrasp(rng, 4, 0.5, 0.1, 0.6);
    for (int edges : {0, 8}) {
      bool previous = false;
      for (double s : scales) {
        const bool now = Fc(Scaled(g, s), edges);
        if (previous && !now) ++violations;
        if (!previous && now) ++flips;
        previous = now;
      }
    }
  }
  EXPECT_EQ(violations, 0);
  EXPECT_GT(flips, 100);  // the scales do cross the boundary often
}

TEST(ForceClosurePropertyTest, FewUndecidedVerdicts) {
  std::mt19937_64 rng(11);
  for (int edges : {0, 32}) {
    ForceClosureSolver solver(ForceClosureOptions{.cone_edges = edges});
    for (int trial = 0; trial < 3000; ++trial) solver.CalcForceClosure(RandomGrasp(rng, 4, 0.6));
    std::printf("cone_edges %d: %lld undecided of %lld\n", edges,
                static_cast<long long>(solver.stats().undecided),
                static_cast<long long>(solver.stats().verdicts));
    EXPECT_EQ(solver.stats().verdicts, 3000);
    EXPECT_LE(solver.stats().undecided, 3) << edges;
  }
}

// ---------------------------------------------------------------- epsilon

TEST(ForceClosureEpsilonTest, MatchesQhullOnLinearisedCones) {
  constexpr double kRelTol = 1e-5;  // the search stops at 1e-6; Qhull rounds too
  std::mt19937_64 rng(3);
  int compared = 0;
  for (int trial = 0; trial < 150; ++trial) {
    const int edges = 4 + trial % 3;
    const Grasp g = RandomGrasp(rng, 3 + trial % 2, 0.4);
    ForceClosureSolver solver(ForceClosureOptions{.cone_edges = edges});
    const GraspQuality q = solver.CalcQuality(g);
    const double ref = testing::QhullEpsilon(
        testing::EdgeWrenches(g, edges, testing::ReferenceLength(g)));
    ASSERT_FALSE(std::isnan(ref));
    if (!solver.CalcForceClosure(g)) {
      EXPECT_EQ(q.epsilon, 0.0);
      EXPECT_LT(ref, 1e-6);
      continue;
    }
    ++compared;
    EXPECT_NEAR(q.epsilon, ref, kRelTol * ref) << trial;
    EXPECT_LE(q.epsilon, q.epsilon_upper);
  }
  EXPECT_GT(compared, 30);
}

TEST(ForceClosureEpsilonTest, ExactConesBracketedAndRotationInvariant) {
  constexpr double kRelTol = 2.5e-3;  // two lower bounds within 1e-3 of the truth
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  int compared = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Grasp g = RandomGrasp(rng, 4, 0.4);
    ForceClosureSolver exact;
    const GraspQuality q = exact.CalcQuality(g);
    if (q.epsilon == 0.0) continue;
    ++compared;
    EXPECT_LE(q.epsilon, q.epsilon_upper);
    EXPECT_LE(q.epsilon_upper - q.epsilon, kEpsilonRelTolExact * q.epsilon * (1 + 1e-9));
    // The inscribed 64-edge polytope lies inside the exact hull.
    ForceClosureSolver linear(ForceClosureOptions{.cone_edges = 64});
    EXPECT_LE(linear.CalcEpsilon(g), q.epsilon_upper * (1 + 1e-9));
    EXPECT_GT(linear.CalcEpsilon(g), 0.95 * q.epsilon);
    Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
    x.linear() = Eigen::Quaterniond(uni(rng), uni(rng), uni(rng), uni(rng))
                     .normalized()
                     .toRotationMatrix();
    EXPECT_NEAR(exact.CalcEpsilon(Transformed(g, x)), q.epsilon, kRelTol * q.epsilon);
  }
  EXPECT_GT(compared, 30);
}

// Symmetric grasps (two antipodal pairs at right angles, contacts on a cube's
// face centres) grow polytopes of many near-coplanar facets; searches on them
// once stopped at the polytope's capacity in 40 % of cases, up to 1.4 % below
// the truth. Each must now reach its tolerance: the exact pyramid value (Qhull)
// with linearised cones, a bracket within kEpsilonRelTolExact with exact ones,
// and no search stopped on capacity.
TEST(ForceClosureEpsilonTest, SymmetricGraspsReachTheirTolerance) {
  constexpr double kQhullRelTol = 1e-5;  // as MatchesQhullOnLinearisedCones
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uni(-1.0, 1.0), friction(0.2, 1.2);
  const std::vector<std::vector<Eigen::Vector3d>> layouts = {
      {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}},
      {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}},
      {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}}};
  ForceClosureSolver exact;
  // 24 edges: the fewest that stopped short before (29 of 300 such grasps).
  constexpr int kEdges = 24;
  ForceClosureSolver linear(ForceClosureOptions{.cone_edges = kEdges});
  for (int trial = 0; trial < 30; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    const Eigen::Matrix3d R =
        Eigen::Quaterniond(uni(rng), uni(rng), uni(rng), uni(rng)).normalized().toRotationMatrix();
    const double mu = friction(rng);
    std::vector<Contact> contacts;
    for (const Eigen::Vector3d& p : layouts[static_cast<std::size_t>(trial % 3)]) contacts.push_back(MakeContact(R * p, -(R * p), mu));
    const Grasp g(contacts);
    exact.ResetStats();
    const GraspQuality q = exact.CalcQuality(g);
    EXPECT_EQ(exact.stats().epsilon_capped, 0);
    ASSERT_GT(q.epsilon, 0.0);
    EXPECT_LE(q.epsilon_upper - q.epsilon, kEpsilonRelTolExact * q.epsilon * (1 + 1e-9));
    linear.ResetStats();
    const double eps_linear = linear.CalcEpsilon(g);
    EXPECT_EQ(linear.stats().epsilon_capped, 0);
    EXPECT_LE(eps_linear, q.epsilon_upper * (1 + 1e-9));  // the pyramids lie inside the cones
    if (trial % 3 != 0) continue;  // Qhull: four contacts only (its time grows fast with points)
    const double ref = testing::QhullEpsilon(testing::EdgeWrenches(g, kEdges, testing::ReferenceLength(g)));
    EXPECT_NEAR(eps_linear, ref, kQhullRelTol * ref);
  }
}

TEST(ForceClosureEpsilonTest, UnlessBelowProvesOrComputesEpsilon) {
  // Thresholds around the true epsilon: below it the answer must be a bound under
  // the threshold (and above the true value); above it, CalcEpsilon's value.
  constexpr double kBoundSlack = 1e-9;
  std::mt19937_64 rng(23);
  int proved = 0, computed = 0;
  for (int trial = 0; trial < 150; ++trial) {
    const Grasp g = RandomGrasp(rng, 4, 0.4);
    ForceClosureSolver solver;
    const GraspQuality q = solver.CalcQuality(g);
    if (q.epsilon == 0.0) continue;
    for (const double factor : {0.5, 0.999, 1.05, 2.0}) {
      const double threshold = factor * q.epsilon;
      bool below = true;
      const double value = solver.CalcEpsilonUnlessBelow(g, threshold, &below);
      if (below) {
        ++proved;
        EXPECT_LT(value, threshold) << trial;
        EXPECT_GE(value, q.epsilon * (1 - kEpsilonRelTolExact) - kBoundSlack) << trial;
        // Only a threshold above the lower bound can be proved.
        EXPECT_GT(factor, 1.0 - kEpsilonRelTolExact) << trial;
      } else {
        ++computed;
        EXPECT_EQ(value, q.epsilon) << trial << " " << factor;
      }
    }
    // Without a threshold it is CalcEpsilon.
    bool below = true;
    EXPECT_EQ(solver.CalcEpsilonUnlessBelow(g, 0.0, &below), q.epsilon);
    EXPECT_FALSE(below);
  }
  EXPECT_GT(proved, 50);
  EXPECT_GT(computed, 50);
}

// A deadline already passed stops a search that needs more than one look at the
// clock: what it returns is then a lower bound of epsilon; a far deadline
// changes nothing.
TEST(ForceClosureEpsilonTest, UnlessBelowStopsAtItsDeadline) {
  constexpr double kBoundSlack = 1e-12;
  std::mt19937_64 rng(29);
  const auto past = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  const auto far = std::chrono::steady_clock::now() + std::chrono::hours(1);
  int stopped = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const Grasp g = RandomGrasp(rng, 4, 0.4);
    ForceClosureSolver solver;
    const double epsilon = solver.CalcEpsilon(g);
    if (epsilon == 0.0) continue;
    bool below = true, closed = false, timed_out = true;
    EXPECT_EQ(solver.CalcEpsilonUnlessBelow(g, 0.0, &below, &closed, far, &timed_out), epsilon) << trial;
    EXPECT_FALSE(timed_out) << trial;
    const double value = solver.CalcEpsilonUnlessBelow(g, 0.0, &below, &closed, past, &timed_out);
    EXPECT_TRUE(closed) << trial;
    EXPECT_FALSE(below) << trial;
    if (timed_out) {
      ++stopped;
      EXPECT_LE(value, epsilon + kBoundSlack) << trial;
      EXPECT_GE(value, 0.0) << trial;
    } else {
      EXPECT_EQ(value, epsilon) << trial;  // converged before its first look at the clock
    }
  }
  EXPECT_GT(stopped, 20);
}

TEST(ForceClosureEpsilonTest, CharacteristicLengthScalesTorques) {
  // A longer L shrinks torques; epsilon can only fall or stay.
  const Grasp g = SphereGrasp(TetrahedronDirections(), 0.05, 0.5);
  ForceClosureSolver auto_length;
  ForceClosureSolver long_length(ForceClosureOptions{.characteristic_length = 0.5});
  EXPECT_LT(long_length.CalcEpsilon(g), auto_length.CalcEpsilon(g));
  EXPECT_GT(long_length.CalcEpsilon(g), 0.0);
}

// ---------------------------------------------------------------- min_mu

TEST(ForceClosureMinFrictionTest, BracketsTheBoundary) {
  std::mt19937_64 rng(23);
  int checked = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Grasp g = RandomGrasp(rng, 3 + trial % 3, 0.5);
    for (int edges : {0, 16}) {
      ForceClosureSolver solver(ForceClosureOptions{.cone_edges = edges});
      const double min_mu = solver.CalcMinFriction(g);
      if (!solver.CalcForceClosure(g)) {
        EXPECT_TRUE(std::isnan(min_mu));
        continue;
      }
      ++checked;
      double mu_max = 0.0;
      for (const Contact& c : g.contacts()) mu_max = std::max(mu_max, c.mu);
      EXPECT_LE(min_mu, mu_max);
      EXPECT_TRUE(solver.CalcForceClosure(g.WithFriction(min_mu * (1 + 1e-3))));
      if (min_mu > MinFrictionFloor(mu_max)) {
        EXPECT_FALSE(solver.CalcForceClosure(g.WithFriction(min_mu * (1 - 1e-2))));
      }
    }
  }
  EXPECT_GT(checked, 100);
}

// The bisection's verdicts start from the last one's support directions; a
// reference bisection of cold verdicts, each by a fresh solver on the grasp at
// that friction, must find the same boundary. One solver serves every grasp:
// what it decided before must not carry over.
TEST(ForceClosureMinFrictionTest, WarmStartedVerdictsMatchColdOnes) {
  constexpr double kRelTol = 1e-3;  // the verdict margin's size, above the search's 1e-4
  std::mt19937_64 rng(31);
  int checked = 0, identical = 0;
  ForceClosureSolver exact_solver(ForceClosureOptions{.cone_edges = 0});
  ForceClosureSolver pyramid_solver(ForceClosureOptions{.cone_edges = 8});
  for (int trial = 0; trial < 150; ++trial) {
    const Grasp g = RandomGrasp(rng, 3 + trial % 3, 0.5, 0.6, 0.6);  // one mu: as the bisection
    for (int edges : {0, 8}) {
      const ForceClosureOptions options{.cone_edges = edges};
      ForceClosureSolver& solver = edges == 0 ? exact_solver : pyramid_solver;
      const double min_mu = solver.CalcMinFriction(g);
      if (std::isnan(min_mu)) continue;
      const auto cold_closes = [&](double mu) { return ForceClosureSolver(options).CalcForceClosure(g.WithFriction(mu)); };
      double hi = 0.6;
      double lo = MinFrictionFloor(hi);
      if (cold_closes(lo)) {
        hi = lo;
      } else {
        while (hi > lo * (1.0 + kMinFrictionRelPrecision)) {
          const double mid = std::sqrt(lo * hi);
          (cold_closes(mid) ? hi : lo) = mid;
        }
      }
      ++checked;
      if (min_mu == hi) ++identical;
      EXPECT_NEAR(min_mu, hi, kRelTol * hi) << "trial " << trial << " cone_edges " << edges;
    }
  }
  EXPECT_GT(checked, 100);
  EXPECT_GE(identical, checked * 9 / 10);
}

TEST(ForceClosureMinFrictionTest, LinearisedNeedsMoreFrictionThanExact) {
  std::mt19937_64 rng(29);
  int checked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Grasp g = RandomGrasp(rng, 4, 0.5);
    ForceClosureSolver exact;
    ForceClosureSolver linear(ForceClosureOptions{.cone_edges = 8});
    const double mu_lin = linear.CalcMinFriction(g);
    if (std::isnan(mu_lin)) continue;
    ++checked;
    const double mu_exact = exact.CalcMinFriction(g);
    EXPECT_LE(mu_exact, mu_lin * (1 + 1e-3));
    // The 8-edge pyramid with mu / cos(pi/8) contains the circular cone.
    EXPECT_LE(mu_lin, mu_exact / std::cos(kPi / 8) * (1 + 1e-3));
  }
  EXPECT_GT(checked, 30);
}

// ---------------------------------------------------------------- allocation

TEST(ForceClosureSolverTest, HotCallsDoNotAllocate) {
  std::mt19937_64 rng(31);
  std::vector<Grasp> grasps;
  for (int i = 0; i < 50; ++i) grasps.push_back(RandomGrasp(rng, 4, 0.4));
  for (int edges : {0, 32}) {
    ForceClosureSolver solver(ForceClosureOptions{.cone_edges = edges});
    int fc = 0;
    const long before = g_allocations.load();
    for (const Grasp& g : grasps) {
      fc += solver.CalcForceClosure(g) ? 1 : 0;
      solver.CalcQuality(g);
    }
    EXPECT_EQ(g_allocations.load() - before, 0) << edges;
    EXPECT_GT(fc, 0);
  }
}

TEST(ForceClosureSolverTest, DegenerateGraspsAreNotForceClosure) {
  ForceClosureSolver solver;
  // An empty grasp (default constructed) and contacts all at the reference point
  // (no torques at all) are answered, not crashed on.
  EXPECT_FALSE(solver.CalcForceClosure(Grasp()));
  EXPECT_EQ(solver.CalcEpsilon(Grasp()), 0.0);
  const Grasp at_origin = MakeGrasp({C(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 1.0),
                                     C(Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitX(), 1.0),
                                     C(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), 1.0)});
  EXPECT_FALSE(solver.CalcForceClosure(at_origin));
  EXPECT_TRUE(std::isnan(solver.CalcMinFriction(at_origin)));
}

// A long-lived solver's expanding polytope wraps its 32-bit round stamp after
// ~4e9 rounds; a run across the wrap must give what a fresh scratch gives.
TEST(ForceClosureEpsilonTest, PolytopeRunAcrossTheStampWrapMatchesAFreshOne) {
  std::mt19937_64 rng(41);
  int compared = 0;
  for (int trial = 0; trial < 40 && compared < 10; ++trial) {
    const Grasp g = RandomGrasp(rng, 4, 0.3);
    ForceClosureSolver solver;
    if (!solver.CalcForceClosure(g)) continue;
    internal::WrenchSpace ws;
    internal::BuildWrenchSpace(g, 0, internal::CalcCharacteristicLength(g, 0.0), 0.0, &ws);
    // A start simplex: support points towards the vertices of a regular simplex.
    std::array<internal::Vector6d, 7> simplex;
    for (int k = 0; k < 7; ++k) {
      const internal::Vector6d u =
          k < 6 ? internal::Vector6d(internal::Vector6d::Unit(k)) : internal::Vector6d(-internal::Vector6d::Ones());
      internal::CalcSupport(ws, u, &simplex[static_cast<std::size_t>(k)]);
    }
    internal::EpaScratch fresh, wrapping;
    wrapping.stamp = std::numeric_limits<std::uint32_t>::max() - 2;  // wraps in the third round
    const internal::EpaResult a = internal::CalcEpaDepth(ws, simplex, kEpsilonRelTolExact, &fresh);
    const internal::EpaResult b = internal::CalcEpaDepth(ws, simplex, kEpsilonRelTolExact, &wrapping);
    if (fresh.iterations < 4) continue;  // too short to cross the wrap
    ++compared;
    EXPECT_LT(wrapping.stamp, 100u);  // it did wrap
    EXPECT_EQ(a.converged, b.converged);
    EXPECT_EQ(a.lower, b.lower);
    EXPECT_EQ(a.upper, b.upper);
    EXPECT_EQ(fresh.iterations, wrapping.iterations);
  }
  EXPECT_GE(compared, 5);
}

// set_options keeps the scratch: results are those of a solver built with the
// new options.
TEST(ForceClosureSolverTest, SetOptionsGivesWhatANewSolverGives) {
  std::mt19937_64 rng(43);
  ForceClosureSolver reused;
  for (int trial = 0; trial < 30; ++trial) {
    const Grasp g = RandomGrasp(rng, 4, 0.3);
    const ForceClosureOptions options{.cone_edges = (trial % 3) * 8, .characteristic_length = trial % 2 ? 0.0 : 0.2};
    reused.set_options(options);
    ForceClosureSolver fresh(options);
    EXPECT_EQ(reused.CalcForceClosure(g), fresh.CalcForceClosure(g)) << trial;
    const GraspQuality a = reused.CalcQuality(g), b = fresh.CalcQuality(g);
    EXPECT_EQ(a.epsilon, b.epsilon) << trial;
    EXPECT_EQ(a.epsilon_upper, b.epsilon_upper) << trial;
    EXPECT_TRUE(a.min_mu == b.min_mu || (std::isnan(a.min_mu) && std::isnan(b.min_mu))) << trial;
  }
  EXPECT_THROW(reused.set_options(ForceClosureOptions{.cone_edges = 2}), std::invalid_argument);
}

TEST(ForceClosureSolverTest, MovedSolverKeepsWorking) {
  ForceClosureSolver a(ForceClosureOptions{.cone_edges = 8});
  ForceClosureSolver b = std::move(a);
  EXPECT_EQ(b.options().cone_edges, 8);
  EXPECT_TRUE(b.CalcForceClosure(SphereGrasp(TetrahedronDirections(), 0.05, 0.5)));
}

}  // namespace
// The README states where a pyramid's edges lie, so that users can rebuild the
// same polytope: checked against that text, written out independently here
// (ties of |n_i| included: y before z before x).
TEST(WrenchSpaceTest, PyramidEdgesFollowTheDocumentedRule) {
  constexpr double kTol = 1e-14;
  constexpr int kEdges = 5;
  constexpr double kMu = 0.4;
  const std::vector<Eigen::Vector3d> normals = {
      Eigen::Vector3d(0, 0, 1),  Eigen::Vector3d(1, 0, 0),      Eigen::Vector3d(0, -1, 0),
      Eigen::Vector3d(0.6, 0.8, 0), Eigen::Vector3d(1, 1, 1).normalized(), Eigen::Vector3d(-0.2, 0.3, -0.9).normalized()};
  std::vector<Contact> contacts;
  for (std::size_t i = 0; i < normals.size(); ++i) {
    contacts.push_back(MakeContact(Eigen::Vector3d(0.1 * static_cast<double>(i), 0.0, 0.0), normals[i], kMu));
  }
  const Grasp grasp(contacts);
  internal::WrenchSpace ws;
  internal::BuildWrenchSpace(grasp, kEdges, 1.0, 0.0, &ws);
  const double t = std::atan(kMu);
  for (std::size_t i = 0; i < normals.size(); ++i) {
    const Eigen::Vector3d& n = normals[i];
    const Eigen::Vector3d m = n.cwiseAbs();
    // The axis of smallest |n_i|, y before z before x on ties.
    Eigen::Vector3d a = Eigen::Vector3d::UnitX();
    if (m.y() <= m.z() && m.y() <= m.x()) {
      a = Eigen::Vector3d::UnitY();
    } else if (m.z() <= m.x()) {
      a = Eigen::Vector3d::UnitZ();
    }
    const Eigen::Vector3d e1 = n.cross(a).normalized();
    const Eigen::Vector3d e2 = n.cross(e1);
    for (int k = 0; k < kEdges; ++k) {
      const double phi = 2.0 * std::acos(-1.0) * k / kEdges;
      const Eigen::Vector3d expected = std::cos(t) * n + std::sin(t) * (std::cos(phi) * e1 + std::sin(phi) * e2);
      EXPECT_LT((ws.EdgeForce(static_cast<int>(i), k) - expected).norm(), kTol) << "normal " << i << ", edge " << k;
    }
  }
}

}  // namespace grasp
