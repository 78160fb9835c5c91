#include "grasp/planner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <new>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "grasp/force_closure.h"
#include "grasp/object_model.h"
#include "grasp/workspace_json.h"
#include "expect_invalid.h"

// Counts heap allocations so that a test can show that the per-set loop does
// not allocate (the count must not grow with the number of sets).
namespace {
std::atomic<long long> g_allocations{0};
}  // namespace

// GCC pairs the replaced operator delete with its own view of operator new and
// warns that free() meets a "new" pointer; both are malloc/free here.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace grasp {
namespace {

using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
// Samples lie on the surface up to rounding.
constexpr double kSurfaceTol = 1e-9;
// Region membership is re-checked independently with this slack (metres/radians).
constexpr double kRegionTol = 1e-9;
// The planner's epsilon must equal a fresh solver's on the same contacts.
constexpr double kEpsilonTol = 1e-9;
// min_mu is a bisection result; it must not exceed the request's mu by more.
constexpr double kFrictionTol = 1e-9;
constexpr double kFrameTol = 1e-12;

std::shared_ptr<const ObjectModel> Sphere(int samples = 4000, std::uint64_t seed = 7) {
  return ObjectModel::MakeSphere(0.5, SamplingOptions{samples, seed});
}

PlanRequest FourAnywhere(double mu = 0.5, std::int64_t sets = 3000) {
  PlanRequest request;
  request.fingers = MakeUnconstrainedFingers(4);
  request.mu = mu;
  request.max_sets = sets;
  request.top_k = 10;
  request.seed = 42;
  return request;
}

// Independent restatement of a region (not RegionContains).
bool InRegion(const FingerRegion& region, const Vector3d& p_P, const Vector3d& n_P) {
  if (region.shape == FingerRegion::Shape::kBox) {
    for (int i = 0; i < 3; ++i) {
      if (p_P[i] < region.box_min_P[i] - kRegionTol || p_P[i] > region.box_max_P[i] + kRegionTol) {
        return false;
      }
    }
  } else if (region.shape == FingerRegion::Shape::kSphere) {
    if ((p_P - region.center_P).norm() > region.radius + kRegionTol) return false;
  }
  if (region.has_approach) {
    const double cosine = n_P.dot(region.approach_P.normalized());
    const double angle = std::acos(std::clamp(cosine, -1.0, 1.0));
    if (angle > region.approach_angle + 1e-7) return false;
  }
  return true;
}

// Every property a returned grasp must have, checked against independent code.
void ExpectValidGrasps(const ObjectModel& object, const PlanRequest& request,
                       const PlanResult& result) {
  ASSERT_LE(result.grasps.size(), static_cast<std::size_t>(request.top_k));
  const ObjectReport& report = object.report();
  ForceClosureOptions options = request.exact;
  if (!(options.characteristic_length > 0.0)) options.characteristic_length = report.characteristic_length;
  ForceClosureSolver solver(options);
  const Eigen::Matrix3d R_PO = request.X_PO.linear();
  for (std::size_t g = 0; g < result.grasps.size(); ++g) {
    const PlannedGrasp& planned = result.grasps[g];
    SCOPED_TRACE("grasp rank " + std::to_string(planned.rank));
    EXPECT_EQ(planned.rank, static_cast<int>(g) + 1);
    ASSERT_EQ(planned.contacts.size(), request.fingers.size());
    std::vector<Contact> contacts;
    for (std::size_t f = 0; f < planned.contacts.size(); ++f) {
      const PlannedContact& c = planned.contacts[f];
      EXPECT_EQ(c.finger, request.fingers[f].finger);
      EXPECT_LT(object.CalcDistanceToSurface(c.p_OC), kSurfaceTol);
      EXPECT_NEAR(c.n_O.norm(), 1.0, kFrameTol);
      EXPECT_LT((c.p_PC - (R_PO * c.p_OC + request.X_PO.translation())).norm(), kFrameTol);
      EXPECT_LT((c.n_P - R_PO * c.n_O).norm(), kFrameTol);
      EXPECT_TRUE(InRegion(request.fingers[f], c.p_PC, c.n_P)) << "finger " << c.finger;
      ASSERT_GE(c.sample, 0);
      ASSERT_LT(static_cast<std::size_t>(c.sample), object.samples().size());
      EXPECT_EQ(c.triangle, object.samples()[static_cast<std::size_t>(c.sample)].triangle);
      contacts.push_back(MakeContact(c.p_OC - report.p_OCentroid, c.n_O, request.mu));
    }
    const Grasp grasp(contacts);
    EXPECT_TRUE(solver.CalcForceClosure(grasp));
    EXPECT_GT(planned.epsilon, 0.0);
    EXPECT_NEAR(planned.epsilon, solver.CalcEpsilon(grasp), kEpsilonTol);
    EXPECT_GT(planned.min_mu, 0.0);
    EXPECT_LE(planned.min_mu, request.mu + kFrictionTol);
    if (g > 0) {
      // Ranked by epsilon (ties, within 1e-9, broken by min_mu).
      EXPECT_LE(planned.epsilon, result.grasps[g - 1].epsilon + 1e-9);
    }
    if (request.method == Method::kGeometric) {
      EXPECT_TRUE(planned.geometric);
    }
  }
}

using testing::ExpectInvalid;

// A closed icosphere of radius r as OBJ text, outward winding (the loader
// orients triangles itself).
std::string IcosphereObj(double r, int subdivisions) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vector3d> v = {{-1, t, 0}, {1, t, 0},  {-1, -t, 0}, {1, -t, 0},
                             {0, -1, t}, {0, 1, t},  {0, -1, -t}, {0, 1, -t},
                             {t, 0, -1}, {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (Vector3d& p : v) p.normalize();
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      const auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      v.push_back((v[static_cast<std::size_t>(a)] + v[static_cast<std::size_t>(b)]).normalized());
      const int index = static_cast<int>(v.size()) - 1;
      midpoint.emplace(key, index);
      return index;
    };
    std::vector<Eigen::Vector3i> next;
    for (const Eigen::Vector3i& tri : f) {
      const int a = mid(tri[0], tri[1]), b = mid(tri[1], tri[2]), c = mid(tri[2], tri[0]);
      next.push_back({tri[0], a, c});
      next.push_back({tri[1], b, a});
      next.push_back({tri[2], c, b});
      next.push_back({a, b, c});
    }
    f = next;
  }
  std::ostringstream out;
  out.precision(17);
  for (const Vector3d& p : v) out << "v " << r * p.x() << " " << r * p.y() << " " << r * p.z() << "\n";
  for (const Eigen::Vector3i& tri : f) out << "f " << tri[0] + 1 << " " << tri[1] + 1 << " " << tri[2] + 1 << "\n";
  return out.str();
}

// ---------------------------------------------------------------------------

TEST(PlannerTest, SphereGraspsAreForceClosureOnTheSurface) {
  const auto sphere = Sphere();
  const PlanRequest request = FourAnywhere();
  const PlanResult result = Plan(*sphere, request);
  ASSERT_EQ(result.grasps.size(), 10u);
  ExpectValidGrasps(*sphere, request, result);
  const PlanStats& s = result.stats;
  EXPECT_EQ(s.sets, request.max_sets);
  EXPECT_EQ(s.force_closure, s.geometric + s.exact);
  EXPECT_GT(s.geometric, 0);
  EXPECT_GT(s.cheap_rejected, 0);
  EXPECT_LE(s.cheap_rejected + s.force_closure, s.sets);
  EXPECT_LE(s.unique, s.force_closure);
  EXPECT_GE(s.total_ms, s.classify_ms);
}

// A scratch kept across plans (as graspd's workers keep one each) changes
// nothing: each plan equals a fresh one, whatever came before (other cone
// models, lengths, thread counts).
TEST(PlannerTest, AReusedScratchGivesWhatAFreshOneGives) {
  const auto sphere = Sphere();
  PlanScratch scratch;
  EXPECT_EQ(scratch.solver_count(), 0);
  for (const int round : {0, 1, 2, 3, 4}) {
    PlanRequest request = FourAnywhere(0.5, round == 2 ? 5000 : 1500);
    request.seed = 7 + static_cast<std::uint64_t>(round);
    request.exact.cone_edges = round % 2 == 1 ? 8 : 0;
    request.exact.characteristic_length = round == 3 ? 0.4 : 0.0;
    request.threads = round == 2 ? 2 : 1;
    const PlanResult fresh = Plan(*sphere, request);
    const PlanResult reused = Plan(*sphere, request, &scratch);
    SCOPED_TRACE("round " + std::to_string(round));
    ASSERT_FALSE(fresh.grasps.empty());
    EXPECT_EQ(reused.stats.threads, fresh.stats.threads);
    EXPECT_EQ(reused.stats.exact, fresh.stats.exact);
    ASSERT_EQ(reused.grasps.size(), fresh.grasps.size());
    for (std::size_t g = 0; g < fresh.grasps.size(); ++g) {
      EXPECT_EQ(reused.grasps[g].set, fresh.grasps[g].set);
      EXPECT_EQ(reused.grasps[g].epsilon, fresh.grasps[g].epsilon);
      EXPECT_EQ(reused.grasps[g].min_mu, fresh.grasps[g].min_mu);
    }
  }
  EXPECT_EQ(scratch.solver_count(), 2);  // round 2's two threads
}

TEST(PlannerTest, PoseAndRegionsAreRespected) {
  const auto sphere = Sphere();
  PlanRequest request = FourAnywhere(0.6, 3000);
  // Object moved and turned in the planning frame.
  request.X_PO = Eigen::Translation3d(0.1, -0.2, 0.3) *
                 Eigen::AngleAxisd(0.7, Vector3d(1, 2, 3).normalized());
  const Vector3d c_P = request.X_PO.translation();
  // Thumb on top (box), index in a sphere at the bottom, middle with an approach
  // cone from +x (its inward normal points along -x), ring anywhere on the bottom half.
  request.fingers[0].shape = FingerRegion::Shape::kBox;
  request.fingers[0].box_min_P = c_P + Vector3d(-0.3, -0.3, 0.3);
  request.fingers[0].box_max_P = c_P + Vector3d(0.3, 0.3, 0.6);
  request.fingers[1].shape = FingerRegion::Shape::kSphere;
  request.fingers[1].center_P = c_P + Vector3d(0.2, 0.0, -0.45);
  request.fingers[1].radius = 0.3;
  request.fingers[2].has_approach = true;
  request.fingers[2].approach_P = Vector3d(-2, 0, 0);  // any length
  request.fingers[2].approach_angle = 60.0 * kPi / 180.0;
  request.fingers[3].shape = FingerRegion::Shape::kBox;
  request.fingers[3].box_min_P = c_P + Vector3d(-1, -1, -1);
  request.fingers[3].box_max_P = c_P + Vector3d(1, 1, 0);
  const PlanResult result = Plan(*sphere, request);
  ASSERT_FALSE(result.grasps.empty());
  ExpectValidGrasps(*sphere, request, result);
}

// Only the approach direction's direction matters, at any finite scale (a plain
// norm overflows at 1e200 and underflows at 1e-200).
TEST(PlannerTest, ApproachDirectionsOfAnyLengthAgree) {
  const auto sphere = Sphere();
  PlanRequest request = FourAnywhere(0.6, 2000);
  request.fingers[0].has_approach = true;
  request.fingers[0].approach_angle = 1.0;
  request.fingers[0].approach_P = Vector3d(0, 0, -1);
  const PlanResult reference = Plan(*sphere, request);
  ASSERT_FALSE(reference.grasps.empty());
  ExpectValidGrasps(*sphere, request, reference);
  for (const double scale : {1e200, 1e-200, 1e-310}) {
    SCOPED_TRACE("scale " + std::to_string(scale));
    request.fingers[0].approach_P = Vector3d(0, 0, -scale);
    const PlanResult scaled = Plan(*sphere, request);
    ASSERT_EQ(scaled.grasps.size(), reference.grasps.size());
    for (std::size_t g = 0; g < reference.grasps.size(); ++g) EXPECT_EQ(scaled.grasps[g].set, reference.grasps[g].set);
  }
  // Even where the length itself exceeds the largest double.
  request.fingers[0].approach_P = Vector3d(0, -1, -1);
  const PlanResult diagonal = Plan(*sphere, request);
  request.fingers[0].approach_P = Vector3d(0, -1.5e308, -1.5e308);
  const PlanResult huge = Plan(*sphere, request);
  ASSERT_FALSE(diagonal.grasps.empty());
  ASSERT_EQ(huge.grasps.size(), diagonal.grasps.size());
  for (std::size_t g = 0; g < diagonal.grasps.size(); ++g) EXPECT_EQ(huge.grasps[g].set, diagonal.grasps[g].set);
}

TEST(PlannerTest, SameSeedSameGraspsAcrossThreadCounts) {
  const auto sphere = Sphere();
  PlanRequest request = FourAnywhere(0.5, 10000);
  request.top_k = 20;
  std::vector<PlanResult> results;
  for (const int threads : {1, 2, 4, 1}) {
    request.threads = threads;
    results.push_back(Plan(*sphere, request));
    EXPECT_EQ(results.back().stats.threads, threads);  // 10,000 sets: enough for 4
  }
  const PlanResult& reference = results[0];
  ASSERT_FALSE(reference.grasps.empty());
  for (std::size_t r = 1; r < results.size(); ++r) {
    SCOPED_TRACE("run " + std::to_string(r));
    const PlanResult& other = results[r];
    EXPECT_EQ(other.stats.sets, reference.stats.sets);
    EXPECT_EQ(other.stats.cheap_rejected, reference.stats.cheap_rejected);
    EXPECT_EQ(other.stats.geometric, reference.stats.geometric);
    EXPECT_EQ(other.stats.exact, reference.stats.exact);
    EXPECT_EQ(other.stats.unique, reference.stats.unique);
    ASSERT_EQ(other.grasps.size(), reference.grasps.size());
    for (std::size_t g = 0; g < reference.grasps.size(); ++g) {
      EXPECT_EQ(other.grasps[g].set, reference.grasps[g].set);
      EXPECT_EQ(other.grasps[g].epsilon, reference.grasps[g].epsilon);
      EXPECT_EQ(other.grasps[g].min_mu, reference.grasps[g].min_mu);
      for (std::size_t f = 0; f < reference.grasps[g].contacts.size(); ++f) {
        EXPECT_EQ(other.grasps[g].contacts[f].sample, reference.grasps[g].contacts[f].sample);
      }
    }
  }
  // A different seed draws different sets.
  request.seed = 43;
  request.threads = 2;
  const PlanResult other_seed = Plan(*sphere, request);
  ASSERT_FALSE(other_seed.grasps.empty());
  EXPECT_NE(other_seed.grasps[0].contacts[0].sample, reference.grasps[0].contacts[0].sample);
}

TEST(PlannerTest, SmallSearchesUseOneThreadPer2048Sets) {
  const auto sphere = Sphere(500);
  for (const auto& [sets, expected] : std::vector<std::pair<std::int64_t, int>>{{1000, 1}, {4096, 2}, {5000, 2}}) {
    PlanRequest request = FourAnywhere(0.5, sets);
    request.threads = 4;
    EXPECT_EQ(Plan(*sphere, request).stats.threads, expected) << sets << " sets";
  }
}

TEST(PlannerTest, EmptyRegionNamesTheFinger) {
  const auto sphere = Sphere();
  PlanRequest request = FourAnywhere();
  request.fingers[1].shape = FingerRegion::Shape::kSphere;
  request.fingers[1].center_P = Vector3d(5, 5, 5);
  request.fingers[1].radius = 0.1;
  ExpectInvalid([&] { Plan(*sphere, request); }, "finger 'index' region contains no surface sample");
  ExpectInvalid([&] { ValidatePlanRequest(*sphere, request); }, "finger 'index'");
  EXPECT_NO_THROW(ValidatePlanRequestFields(request));  // needs the object's samples
  request.mu = -0.5;
  ExpectInvalid([&] { ValidatePlanRequestFields(request); }, "mu");
  request.mu = 0.5;
  // A region that contains points but no normal within the approach cone is empty too.
  request = FourAnywhere();
  request.fingers[2].has_approach = true;
  request.fingers[2].approach_P = Vector3d(0, 0, 1);
  request.fingers[2].approach_angle = 0.0;
  ExpectInvalid([&] { Plan(*sphere, request); }, "finger 'middle' region contains no surface sample");
  ExpectInvalid([&] { Plan(*sphere, request); },
                "lie in its region but none has its inward normal within 0 deg of the approach direction");
  // The top cap's inward normals point down: none within 30 deg of up (said as 30,
  // not as 29.999999999999996).
  request.fingers[2].shape = FingerRegion::Shape::kBox;
  request.fingers[2].box_min_P = Vector3d(-1, -1, 0.45);
  request.fingers[2].box_max_P = Vector3d(1, 1, 1);
  request.fingers[2].approach_angle = 30.0 * kPi / 180.0;
  ExpectInvalid([&] { Plan(*sphere, request); },
                "lie in its box but none has its inward normal within 30 deg of the approach direction");
  // A box far from the object says nothing of the approach.
  request.fingers[2].shape = FingerRegion::Shape::kBox;
  request.fingers[2].box_min_P = Vector3d(5, 5, 5);
  request.fingers[2].box_max_P = Vector3d(6, 6, 6);
  try {
    Plan(*sphere, request);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).find("approach"), std::string::npos) << e.what();
  }
}

TEST(PlannerTest, BadRequestsNameTheField) {
  const auto sphere = Sphere(500);
  const auto plan = [&](const PlanRequest& request) { return [&, request] { Plan(*sphere, request); }; };
  PlanRequest r = FourAnywhere();
  r.mu = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(plan(r), "mu nan");
  r.mu = -1;
  ExpectInvalid(plan(r), "mu -1");
  // So little friction that rounding would decide (closed at 1e-12, epsilon 0).
  r.mu = 1e-12;
  ExpectInvalid(plan(r), "mu 1e-12 is not a friction coefficient in [1e-04, 1000]");
  r.mu = kMinFriction;
  EXPECT_NO_THROW(Plan(*sphere, r));
  // Finger names are printed and sent over DDS: the names' rule, locally too.
  PlanRequest named = FourAnywhere();
  named.fingers[2].finger = "mid\xe2\x80\xae" "dle";
  ExpectInvalid(plan(named), "plan request: finger 2 name \"mid\\u{202E}dle\": invisible format character U+202E");
  named.fingers[2].finger = std::string(kMaxFingerNameBytes + 1, 'm');
  ExpectInvalid(plan(named), "33 bytes long, more than the limit of 32");
  r = FourAnywhere();
  r.fingers.resize(1);
  ExpectInvalid(plan(r), "fingers: 1 given");
  r.fingers = MakeUnconstrainedFingers(5);
  r.fingers.push_back(FingerRegion{});
  r.fingers.back().finger = "sixth";
  ExpectInvalid(plan(r), "fingers: 6 given");
  r = FourAnywhere();
  // A rotation matrix from a quaternion that is not unit is not orthonormal.
  r.X_PO.linear() = Eigen::Quaterniond(1.0, 0.2, 0.0, 0.0).toRotationMatrix();
  ExpectInvalid(plan(r), "X_PO rotation");
  r = FourAnywhere();
  r.max_sets = 0;
  ExpectInvalid(plan(r), "max_sets 0");
  r = FourAnywhere();
  r.top_k = 0;
  ExpectInvalid(plan(r), "top_k 0");
  r = FourAnywhere();
  r.threads = 0;
  ExpectInvalid(plan(r), "threads 0");
  r = FourAnywhere();
  r.time_budget_ms = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(plan(r), "time_budget_ms");
  // A pose far beyond kMaxCoordinate would round contacts in P to 1e-4 m or worse.
  r = FourAnywhere();
  r.X_PO.translation() = Vector3d(1e300, 0, 0);
  ExpectInvalid(plan(r), "X_PO translation");
  r.X_PO.translation() = Vector3d(0, -2e6, 0);
  ExpectInvalid(plan(r), "has a coordinate beyond 1e+06 m");
  r.X_PO.translation() = Vector3d(0, 0, 1e6);  // at the limit: accepted
  EXPECT_NO_THROW(plan(r)());
  r = FourAnywhere();
  r.fingers[2].finger = "index";
  ExpectInvalid(plan(r), "finger 2 'index': name is also used by finger 1");
  r = FourAnywhere();
  r.fingers[3].shape = FingerRegion::Shape::kSphere;
  r.fingers[3].radius = -0.5;
  ExpectInvalid(plan(r), "finger 3 'ring': sphere radius -0.5");
  // Squared distances would overflow: every sample would be "inside".
  r.fingers[3].center_P = Vector3d(1e300, 0, 0);
  r.fingers[3].radius = 1e200;
  ExpectInvalid(plan(r), "finger 3 'ring': sphere center [1e+300, 0, 0] / radius 1e+200 has a value beyond 1e+06 m");
  r.fingers[3].center_P = Vector3d::Zero();
  r.fingers[3].radius = 2e6;
  ExpectInvalid(plan(r), "has a value beyond 1e+06 m");
  r.fingers[3].radius = 1e6;  // at the limit: accepted
  EXPECT_NO_THROW(plan(r)());
  r = FourAnywhere();
  r.fingers[0].shape = FingerRegion::Shape::kBox;
  r.fingers[0].box_min_P = Vector3d(1, 0, 0);
  ExpectInvalid(plan(r), "finger 0 'thumb': box min");
  r = FourAnywhere();
  r.fingers[1].has_approach = true;
  r.fingers[1].approach_P = Vector3d::Zero();
  ExpectInvalid(plan(r), "finger 1 'index': approach direction");
  r = FourAnywhere();
  r.fingers.resize(3);
  r.method = Method::kGeometric;
  ExpectInvalid(plan(r), "method geometric needs 4 or 5 fingers");
  r = FourAnywhere();
  r.exact.cone_edges = 2;
  EXPECT_THROW(Plan(*sphere, r), std::invalid_argument);
  r = FourAnywhere();
  r.method = Method::kGeometric;
  r.exact.cone_edges = 8;
  ExpectInvalid(plan(r), "plan request: method geometric decides with circular friction cones; exact.cone_edges 8 "
                         "(linearised cones) needs method exact");
  r = FourAnywhere();
  r.geometric.coplanar_tolerance = -1;
  ExpectInvalid(plan(r), "coplanar_tolerance -1 is not a finite number >= 0");
  r.geometric.coplanar_tolerance = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(plan(r), "coplanar_tolerance nan");
  ExpectInvalid([] { MakeUnconstrainedFingers(6); }, "fingers: 6 requested");
  ExpectInvalid([] { ParseMethod("fast"); }, "method 'fast'");
  EXPECT_EQ(ParseMethod("geometric"), Method::kGeometric);
  EXPECT_EQ(std::string(MethodName(ParseMethod("exact"))), "exact");
}

// The paper's sphere case: radius 50 cm, mu 0.4, the thumb's contact fixed (a
// small cap) and the three other fingers on the opposite half.
TEST(PlannerTest, PaperSphereCaseFindsGrasps) {
  const auto sphere = ObjectModel::MakeSphere(0.5, SamplingOptions{20000, 3});
  PlanRequest request = FourAnywhere(0.4, 10000);
  request.fingers[0].shape = FingerRegion::Shape::kSphere;
  request.fingers[0].center_P = Vector3d(0, 0, 0.5);
  request.fingers[0].radius = 0.05;
  for (int f = 1; f < 4; ++f) {
    request.fingers[static_cast<std::size_t>(f)].shape = FingerRegion::Shape::kBox;
    request.fingers[static_cast<std::size_t>(f)].box_min_P = Vector3d(-1, -1, -1);
    request.fingers[static_cast<std::size_t>(f)].box_max_P = Vector3d(1, 1, 0);
  }
  for (const Method method : {Method::kExact, Method::kGeometric}) {
    SCOPED_TRACE(MethodName(method));
    request.method = method;
    const PlanResult result = Plan(*sphere, request);
    ASSERT_EQ(result.grasps.size(), 10u);
    ExpectValidGrasps(*sphere, request, result);
    EXPECT_EQ(result.stats.sets, 10000);
    EXPECT_GT(result.stats.antipodal, 0);
    EXPECT_GT(result.stats.geometric, 0);
    if (method == Method::kGeometric) {
      // Only sets with two fingers on one spot (the three on the lower half
      // overlap): about 1 in 3,000 here.
      EXPECT_LT(result.stats.cheap_rejected, 20);
      EXPECT_EQ(result.stats.exact, 0);
      EXPECT_LE(result.stats.geometric, result.stats.antipodal);
    }
  }
}

// The paper's cylinder: diameter 60 cm, height 1 m, mu 0.6, fingers anywhere.
TEST(PlannerTest, PaperCylinderCaseFindsGrasps) {
  const auto cylinder = ObjectModel::MakeCylinder(0.3, 1.0, SamplingOptions{20000, 5});
  const PlanRequest request = FourAnywhere(0.6, 10000);
  const PlanResult result = Plan(*cylinder, request);
  ASSERT_EQ(result.grasps.size(), 10u);
  ExpectValidGrasps(*cylinder, request, result);
  EXPECT_GT(result.stats.exact, 0);  // the exact test finds what the paper's misses
}

// Analytic and meshed spheres of the same radius: both find force-closure
// grasps with the same mu, with similar quality. The best epsilon of a random
// search is an extreme order statistic, so the mean over the top 10 is
// compared; facets (1280 triangles, normals off by up to ~4 deg) and sampling
// move it by a few per cent; kSimilarity allows 15%.
TEST(PlannerTest, AnalyticAndMeshedSpheresAgree) {
  constexpr double kSimilarity = 0.15;
  const auto analytic = Sphere(20000, 11);
  const auto meshed = ObjectModel::LoadMeshFromMemory(IcosphereObj(0.5, 3), "obj",
                                                      LengthUnit::kMetre, SamplingOptions{20000, 11});
  ASSERT_EQ(meshed->report().triangles, 1280);
  PlanRequest request = FourAnywhere(0.5, 5000);
  request.classify_all = true;  // complete force-closure counts, compared below
  const PlanResult a = Plan(*analytic, request);
  const PlanResult m = Plan(*meshed, request);
  ASSERT_EQ(a.grasps.size(), 10u);
  ASSERT_EQ(m.grasps.size(), 10u);
  ExpectValidGrasps(*analytic, request, a);
  ExpectValidGrasps(*meshed, request, m);
  double mean_a = 0, mean_m = 0;
  for (int g = 0; g < 10; ++g) {
    mean_a += a.grasps[static_cast<std::size_t>(g)].epsilon / 10;
    mean_m += m.grasps[static_cast<std::size_t>(g)].epsilon / 10;
  }
  EXPECT_NEAR(mean_m / mean_a, 1.0, kSimilarity) << "analytic " << mean_a << " meshed " << mean_m;
  // And the fraction of force-closure sets is alike too.
  const double fa = static_cast<double>(a.stats.force_closure) / static_cast<double>(a.stats.sets);
  const double fm = static_cast<double>(m.stats.force_closure) / static_cast<double>(m.stats.sets);
  EXPECT_NEAR(fm / fa, 1.0, kSimilarity) << "analytic " << fa << " meshed " << fm;
}

TEST(PlannerTest, FiveFingersUseTheExactTest) {
  const auto sphere = Sphere();
  PlanRequest request = FourAnywhere(0.5, 2000);
  request.fingers = MakeUnconstrainedFingers(5);
  const PlanResult result = Plan(*sphere, request);
  ASSERT_EQ(result.grasps.size(), 10u);
  ExpectValidGrasps(*sphere, request, result);
  EXPECT_EQ(result.grasps[0].contacts[4].finger, "little");
  EXPECT_GT(result.stats.geometric, 0);  // some four-finger subset accepted
  request.method = Method::kGeometric;
  const PlanResult geometric = Plan(*sphere, request);
  ExpectValidGrasps(*sphere, request, geometric);
  EXPECT_EQ(geometric.stats.force_closure, geometric.stats.geometric);
}

// The paper's yes is a proof for circular cones only: with 3-edge pyramids some
// of the sets it accepts are open (57 of 508 on this box at 20,000 sets, which
// were once returned with epsilon 0). Every grasp returned, down to the last of
// a long list, must close under the pyramids, whether the exact test runs on
// every set or only on those that rank.
TEST(PlannerTest, LinearisedConesGiveThePapersYesTheExactTest) {
  const auto box = ObjectModel::MakeBox(Vector3d(0.08, 0.06, 0.04), SamplingOptions{4000, 7});
  for (const bool classify_all : {true, false}) {
    SCOPED_TRACE(classify_all ? "classify_all" : "lazy");
    PlanRequest request = FourAnywhere(0.5, 6000);
    request.exact.cone_edges = 3;
    request.top_k = 2000;
    request.seed = 3;
    request.classify_all = classify_all;
    const PlanResult result = Plan(*box, request);
    // Not cut by top_k: every closed set (near-duplicates merged) is returned, so
    // an open one taken for closed would be too.
    ASSERT_LT(result.grasps.size(), static_cast<std::size_t>(request.top_k));
    ExpectValidGrasps(*box, request, result);  // closure, epsilon and min_mu under the pyramids
    const PlanStats& s = result.stats;
    EXPECT_GT(s.geometric, 0);
    EXPECT_EQ(s.force_closure, s.exact);
    EXPECT_TRUE(std::any_of(result.grasps.begin(), result.grasps.end(),
                            [](const PlannedGrasp& g) { return g.geometric; }));
  }
  // With circular cones the same yes decides: no exact test for those sets.
  PlanRequest circular = FourAnywhere(0.5, 6000);
  circular.seed = 3;
  circular.classify_all = true;
  const PlanStats s = Plan(*box, circular).stats;
  EXPECT_EQ(s.force_closure, s.geometric + s.exact);
}

TEST(PlannerTest, TwoAndThreeFingers) {
  const auto sphere = Sphere();
  PlanRequest request = FourAnywhere(0.5, 1000);
  request.fingers = MakeUnconstrainedFingers(2);
  // Two point contacts cannot resist torque about the line joining them.
  PlanResult result = Plan(*sphere, request);
  EXPECT_TRUE(result.grasps.empty());
  EXPECT_EQ(result.stats.cheap_rejected, 1000);
  // Three contacts with enough friction can close a sphere.
  request.fingers = MakeUnconstrainedFingers(3);
  request.mu = 1.0;
  request.max_sets = 5000;
  result = Plan(*sphere, request);
  ASSERT_FALSE(result.grasps.empty());
  ExpectValidGrasps(*sphere, request, result);
  EXPECT_EQ(result.stats.geometric, 0);  // the paper's test is for four contacts
}

TEST(PlannerTest, NearDuplicatesAreMerged) {
  // Few samples and many sets: the same contacts are drawn again and again.
  const auto sphere = Sphere(20);
  PlanRequest request = FourAnywhere(0.5, 4000);
  request.top_k = 100000;  // all of them
  const PlanResult result = Plan(*sphere, request);
  ASSERT_FALSE(result.grasps.empty());
  EXPECT_LT(result.stats.unique, result.stats.force_closure);
  // unique is counted in draw order, the returned grasps are merged in quality
  // order: both are maximal sets of mutually distinct grasps, of similar size.
  EXPECT_LT(result.grasps.size(), static_cast<std::size_t>(result.stats.force_closure));
  EXPECT_NEAR(static_cast<double>(result.grasps.size()), static_cast<double>(result.stats.unique),
              0.1 * static_cast<double>(result.stats.unique));
  const double tolerance = kDuplicateFraction * sphere->report().characteristic_length;
  for (std::size_t a = 0; a < result.grasps.size(); ++a) {
    for (std::size_t b = a + 1; b < result.grasps.size(); ++b) {
      bool close = true;
      for (std::size_t f = 0; f < 4; ++f) {
        close = close && (result.grasps[a].contacts[f].p_OC - result.grasps[b].contacts[f].p_OC).norm() <= tolerance;
      }
      EXPECT_FALSE(close) << "ranks " << a + 1 << " and " << b + 1;
    }
  }
}

TEST(PlannerTest, TimeBudgetStopsTheSearch) {
  const auto sphere = Sphere(500);
  PlanRequest request = FourAnywhere(0.5, std::int64_t{1} << 40);  // never reached
  request.time_budget_ms = 20.0;
  request.threads = 2;
  const PlanResult result = Plan(*sphere, request);
  EXPECT_LT(result.stats.sets, request.max_sets);
  EXPECT_TRUE(result.stats.search_cut);
  EXPECT_FALSE(result.stats.exhaustive);
  ExpectValidGrasps(*sphere, request, result);
}

TEST(PlannerTest, CancelBeforeStartDrawsNothing) {
  const auto sphere = Sphere(500);
  PlanRequest request = FourAnywhere();
  const std::atomic<bool> cancel{true};
  request.cancel = &cancel;
  const PlanResult result = Plan(*sphere, request);
  EXPECT_TRUE(result.stats.cancelled);
  EXPECT_EQ(result.stats.sets, 0);
  EXPECT_TRUE(result.stats.search_cut);
  EXPECT_TRUE(result.grasps.empty());
}

TEST(PlannerTest, CancelFromAnotherThreadStopsAnUnboundedPlan) {
  const auto sphere = Sphere(500);
  // No time budget and a set budget never reached: only the cancel ends it (a
  // broken cancel shows as this test's CTest timeout).
  PlanRequest request = FourAnywhere(0.5, std::int64_t{1} << 40);
  request.threads = 2;
  std::atomic<bool> cancel{false};
  request.cancel = &cancel;
  std::thread canceller([&cancel] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    cancel.store(true);
  });
  const PlanResult result = Plan(*sphere, request);
  canceller.join();
  EXPECT_TRUE(result.stats.cancelled);
  EXPECT_GT(result.stats.sets, 0);
  EXPECT_LT(result.stats.sets, request.max_sets);
  ExpectValidGrasps(*sphere, request, result);
}

TEST(PlannerTest, UncancelledPlanSaysSo) {
  const auto sphere = Sphere(500);
  PlanRequest request = FourAnywhere(0.5, 500);
  const std::atomic<bool> cancel{false};
  request.cancel = &cancel;
  const PlanResult result = Plan(*sphere, request);
  EXPECT_FALSE(result.stats.cancelled);
  EXPECT_EQ(result.stats.sets, 500);
  EXPECT_FALSE(result.stats.search_cut);
  EXPECT_FALSE(result.stats.exhaustive);
}

// The samples of each finger's region (the planner's own region test, checked
// against its definition by RegionContainsMatchesItsDefinition); X_PO identity.
std::vector<std::vector<int>> CandidatesOf(const ObjectModel& object, const PlanRequest& request) {
  std::vector<std::vector<int>> candidates(request.fingers.size());
  for (std::size_t f = 0; f < request.fingers.size(); ++f) {
    for (std::size_t s = 0; s < object.samples().size(); ++s) {
      const SurfaceSample& sample = object.samples()[s];
      if (RegionContains(request.fingers[f], sample.p_OS, sample.n_O)) candidates[f].push_back(static_cast<int>(s));
    }
  }
  return candidates;
}

// Brute force over every combination of the candidates, with the planner's
// rules: two fingers on one spot are no grasp; the paper's test or the exact
// test closes it. Counts the closed sets and, if `best_epsilon`, finds the
// largest epsilon among them.
std::int64_t CountClosedCombinations(const ObjectModel& object, const PlanRequest& request,
                                     const std::vector<std::vector<int>>& candidates, double* best_epsilon) {
  const ObjectReport& report = object.report();
  ForceClosureOptions options = request.exact;
  options.characteristic_length = report.characteristic_length;
  ForceClosureSolver solver(options);
  const double separation = kDuplicateFraction * report.characteristic_length;
  std::int64_t distinct = 1;
  for (const std::vector<int>& list : candidates) distinct *= static_cast<std::int64_t>(list.size());
  std::int64_t closed = 0;
  if (best_epsilon != nullptr) *best_epsilon = 0.0;
  for (std::int64_t combination = 0; combination < distinct; ++combination) {
    std::int64_t rest = combination;
    std::vector<Contact> contacts;
    for (const std::vector<int>& list : candidates) {
      const std::int64_t size = static_cast<std::int64_t>(list.size());
      const SurfaceSample& sample = object.samples()[static_cast<std::size_t>(list[static_cast<std::size_t>(rest % size)])];
      rest /= size;
      contacts.push_back(MakeContact(sample.p_OS - report.p_OCentroid, sample.n_O, request.mu));
    }
    bool coincident = false;
    for (std::size_t i = 0; i < contacts.size(); ++i) {
      for (std::size_t j = i + 1; j < contacts.size(); ++j) {
        coincident = coincident || (contacts[i].p_OC - contacts[j].p_OC).norm() < separation;
      }
    }
    if (coincident) continue;
    const Grasp grasp(contacts);
    if (CalcGeometricForceClosure(grasp, request.geometric).force_closure || solver.CalcForceClosure(grasp)) {
      ++closed;
      if (best_epsilon != nullptr) *best_epsilon = std::max(*best_epsilon, solver.CalcEpsilon(grasp));
    }
  }
  return closed;
}

// Regions that allow at most max_sets distinct sets: each is drawn once,
// whatever the seed and the thread count. So the counts and the best grasp are
// those of a brute force over every combination; max_sets random draws (here
// three times as many) would repeat sets and miss some.
TEST(PlannerTest, SmallRegionsAreSearchedExhaustively) {
  const auto sphere = Sphere(4000);
  // Four regions around the circle of latitude atan(mu): the inward normals
  // there tilt down by the friction angle, so whether the cones can push the
  // sphere up depends on each contact's latitude (about half the sets close).
  constexpr double kMu = 0.3;
  PlanRequest request = FourAnywhere(kMu, 0);
  std::vector<Vector3d> corners;
  for (const Vector3d& corner : {Vector3d(1, 0, kMu), Vector3d(-1, 0, kMu), Vector3d(0, 1, kMu), Vector3d(0, -1, kMu)}) {
    corners.push_back(0.5 * corner.normalized());
  }
  for (std::size_t f = 0; f < 4; ++f) {
    request.fingers[f].shape = FingerRegion::Shape::kSphere;
    request.fingers[f].center_P = corners[f];
    request.fingers[f].radius = 0.04;
  }
  const std::vector<std::vector<int>> candidates = CandidatesOf(*sphere, request);
  std::int64_t distinct = 1;
  for (const std::vector<int>& list : candidates) {
    ASSERT_GE(list.size(), 2u);
    ASSERT_LE(list.size(), 12u);
    distinct *= static_cast<std::int64_t>(list.size());
  }
  request.top_k = 1;
  request.classify_all = true;  // every set's verdict, to count them
  double best_epsilon = 0.0;
  const std::int64_t closed = CountClosedCombinations(*sphere, request, candidates, &best_epsilon);
  ASSERT_GT(closed, 0);
  ASSERT_LT(closed, distinct);  // a count that could be reached by accident is no test

  for (const std::int64_t max_sets : {3 * distinct, distinct}) {
    for (const std::uint64_t seed : {42, 7}) {
      SCOPED_TRACE("max_sets " + std::to_string(max_sets) + ", seed " + std::to_string(seed));
      request.max_sets = max_sets;
      request.seed = seed;
      const PlanResult result = Plan(*sphere, request);
      EXPECT_TRUE(result.stats.exhaustive);
      EXPECT_EQ(result.stats.distinct_sets, distinct);
      EXPECT_FALSE(result.stats.search_cut);
      EXPECT_EQ(result.stats.sets, distinct);
      EXPECT_EQ(result.stats.force_closure, closed);
      ASSERT_EQ(result.grasps.size(), 1u);
      EXPECT_NEAR(result.grasps[0].epsilon, best_epsilon, kEpsilonTol);
      ExpectValidGrasps(*sphere, request, result);
    }
  }
  // One set fewer than the regions allow: drawn at random, as many as asked.
  request.max_sets = distinct - 1;
  const PlanResult drawn = Plan(*sphere, request);
  EXPECT_FALSE(drawn.stats.exhaustive);
  EXPECT_EQ(drawn.stats.distinct_sets, 0);
  EXPECT_FALSE(drawn.stats.search_cut);
  EXPECT_EQ(drawn.stats.sets, distinct - 1);
  // Cancelled before it starts: an exhaustive search cut at 0 sets.
  request.max_sets = distinct;
  const std::atomic<bool> cancel{true};
  request.cancel = &cancel;
  const PlanResult cancelled = Plan(*sphere, request);
  EXPECT_TRUE(cancelled.stats.exhaustive);
  EXPECT_TRUE(cancelled.stats.search_cut);
  EXPECT_EQ(cancelled.stats.sets, 0);

  // Enough distinct sets for two threads (one per 2048 sets): they share the
  // work items of one bijection, and every set is still drawn once.
  request.cancel = nullptr;
  request.fingers[0].radius = 0.1;
  const std::vector<std::vector<int>> wider = CandidatesOf(*sphere, request);
  std::int64_t wider_distinct = 1;
  for (const std::vector<int>& list : wider) wider_distinct *= static_cast<std::int64_t>(list.size());
  ASSERT_GT(wider_distinct, 4096);
  ASSERT_LT(wider_distinct, 100000);
  const std::int64_t wider_closed = CountClosedCombinations(*sphere, request, wider, nullptr);
  request.max_sets = 2 * wider_distinct;
  request.threads = 2;
  const PlanResult two = Plan(*sphere, request);
  EXPECT_EQ(two.stats.threads, 2);
  EXPECT_TRUE(two.stats.exhaustive);
  EXPECT_EQ(two.stats.sets, wider_distinct);
  EXPECT_EQ(two.stats.force_closure, wider_closed);
  request.threads = 1;
  const PlanResult one = Plan(*sphere, request);
  ASSERT_EQ(one.grasps.size(), 1u);
  ASSERT_EQ(two.grasps.size(), 1u);
  EXPECT_EQ(one.grasps[0].set, two.grasps[0].set);
  EXPECT_EQ(one.grasps[0].epsilon, two.grasps[0].epsilon);
}

// A finger pinned to one sample each: the one set is drawn once, not a million
// times (whose ranking of copies used to take seconds, past any deadline).
TEST(PlannerTest, OneSamplePerFingerIsOneSet) {
  const auto sphere = Sphere(4000);
  PlanRequest request = FourAnywhere(0.5, 1000000);
  std::vector<int> pinned;
  for (const Vector3d& corner : {Vector3d(1, 1, 1), Vector3d(1, -1, -1), Vector3d(-1, 1, -1), Vector3d(-1, -1, 1)}) {
    const Vector3d target = 0.5 * corner.normalized();
    int nearest = 0;
    for (std::size_t s = 0; s < sphere->samples().size(); ++s) {
      if ((sphere->samples()[s].p_OS - target).norm() <
          (sphere->samples()[static_cast<std::size_t>(nearest)].p_OS - target).norm()) {
        nearest = static_cast<int>(s);
      }
    }
    pinned.push_back(nearest);
  }
  for (std::size_t f = 0; f < 4; ++f) {
    request.fingers[f].shape = FingerRegion::Shape::kSphere;
    request.fingers[f].center_P = sphere->samples()[static_cast<std::size_t>(pinned[f])].p_OS;
    request.fingers[f].radius = 1e-6;
  }
  ASSERT_EQ(CandidatesOf(*sphere, request), (std::vector<std::vector<int>>{{pinned[0]}, {pinned[1]}, {pinned[2]}, {pinned[3]}}));
  const PlanResult result = Plan(*sphere, request);
  EXPECT_TRUE(result.stats.exhaustive);
  EXPECT_EQ(result.stats.distinct_sets, 1);
  EXPECT_FALSE(result.stats.search_cut);
  EXPECT_EQ(result.stats.sets, 1);
  ASSERT_EQ(result.grasps.size(), 1u);  // the tetrahedron's corners close with mu 0.5
  for (std::size_t f = 0; f < 4; ++f) EXPECT_EQ(result.grasps[0].contacts[f].sample, pinned[f]);
  ExpectValidGrasps(*sphere, request, result);
}

// Three fingers: no set is accepted by the paper's test, so every grasp needs the
// exact test, which the lazy ranking runs after the budget is spent.
TEST(PlannerTest, TinyTimeBudgetStillTestsAndRanksThreeFingers) {
  const auto sphere = Sphere(500);
  PlanRequest request = FourAnywhere(1.0, std::int64_t{1} << 40);
  request.fingers = MakeUnconstrainedFingers(3);
  request.time_budget_ms = 1e-6;
  const PlanResult result = Plan(*sphere, request);
  EXPECT_EQ(result.stats.geometric, 0);
  EXPECT_GT(result.stats.exact, 0);
  EXPECT_FALSE(result.grasps.empty());
  ExpectValidGrasps(*sphere, request, result);
}

// Three fingers in balls on a box: most sets that pass the cheap rejections are
// open. A budget spent before the search still tests every set it drew (the
// first work item), as testing every set in the search did, so it finds the same
// grasp.
TEST(PlannerTest, SpentBudgetStillTestsTheFirstWorkItem) {
  const auto box = ObjectModel::MakeBox(Vector3d(0.06, 0.08, 0.1), SamplingOptions{270, 3});
  PlanRequest request;
  const std::vector<Vector3d> centers = {Vector3d(0.0026, 0.0400, -0.0016), Vector3d(0.0274, 0.0121, -0.0500),
                                         Vector3d(0.0300, 0.0377, -0.0379)};
  const std::vector<double> radii = {0.0253, 0.0133, 0.0056};
  request.fingers = MakeUnconstrainedFingers(3);
  for (std::size_t f = 0; f < 3; ++f) {
    request.fingers[f].shape = FingerRegion::Shape::kSphere;
    request.fingers[f].center_P = centers[f];
    request.fingers[f].radius = radii[f];
  }
  request.mu = 1.9268;
  request.exact.cone_edges = 4;
  request.top_k = 1;
  request.max_sets = 3000;
  request.seed = 13909522999102955453ULL;
  request.time_budget_ms = 1e-6;
  const PlanResult lazy = Plan(*box, request);
  request.classify_all = true;
  const PlanResult all = Plan(*box, request);
  EXPECT_EQ(lazy.stats.sets, all.stats.sets);  // the first work item only
  ASSERT_GT(all.stats.exact, 0);
  ASSERT_EQ(all.grasps.size(), 1u);
  // The 64 sets with the highest bounds are open here: a first version stopped
  // testing there and returned nothing.
  ASSERT_EQ(lazy.grasps.size(), 1u);
  EXPECT_EQ(lazy.grasps[0].set, all.grasps[0].set);
  ExpectValidGrasps(*box, request, lazy);
}

TEST(PlannerTest, TinyTimeBudgetStillSearchesAFirstChunk) {
  const auto sphere = Sphere(500);
  PlanRequest request = FourAnywhere(0.5, std::int64_t{1} << 40);
  request.time_budget_ms = 1e-6;  // spent before the search starts
  const PlanResult result = Plan(*sphere, request);
  EXPECT_GE(result.stats.sets, 256);  // one work item
  EXPECT_LT(result.stats.sets, 100000);
  EXPECT_FALSE(result.grasps.empty());
  ExpectValidGrasps(*sphere, request, result);
}

// Overlapping regions can draw two fingers on one spot: such sets are never
// returned (they are three contacts, not four). Index and middle share a ball
// holding a few samples (a user's workspace, where every grasp returned used
// to put both on one sample).
TEST(PlannerTest, NoGraspPutsTwoFingersOnOneSpot) {
  const auto sphere = ObjectModel::MakeSphere(0.1, SamplingOptions{2000, 1});
  PlanRequest request = FourAnywhere(0.5, 10000);
  request.top_k = 3;
  const std::array<Vector3d, 4> centers = {Vector3d(0.1, 0, 0), Vector3d(-0.1, 0, 0), Vector3d(-0.1, 0, 0),
                                           Vector3d(0, 0.1, 0)};
  const double separation = kDuplicateFraction * sphere->report().characteristic_length;
  std::size_t returned = 0;
  for (const double shared_radius : {0.006, 0.008, 0.01}) {
    const std::array<double, 4> radii = {0.03, shared_radius, shared_radius, 0.03};
    for (std::size_t f = 0; f < 4; ++f) {
      request.fingers[f].shape = FingerRegion::Shape::kSphere;
      request.fingers[f].center_P = centers[f];
      request.fingers[f].radius = radii[f];
    }
    const PlanResult result = Plan(*sphere, request);
    EXPECT_GT(result.stats.cheap_rejected, 0) << shared_radius;
    returned += result.grasps.size();
    for (const PlannedGrasp& g : result.grasps) {
      EXPECT_GE((g.contacts[1].p_OC - g.contacts[2].p_OC).norm(), separation)
          << "radius " << shared_radius << ", set " << g.set << ": index and middle on one spot";
    }
  }
  EXPECT_GT(returned, 0u);
}

// Two antipodal pairs on a cylinder (caps, then sides): each epsilon search takes
// milliseconds, so a hard limit often falls inside one. The search then stops at
// the limit; the grasps returned are only those fully evaluated, with the
// epsilon an unlimited solver computes for them.
TEST(PlannerTest, HardLimitStopsAnEpsilonSearchAndReturnsOnlyFullEpsilons) {
  const auto cylinder = ObjectModel::MakeCylinder(0.3, 1.0, SamplingOptions{20000, 5});
  PlanRequest request = FourAnywhere(0.5, 1000);
  const Vector3d centers[] = {{0, 0, 0.5}, {0, 0, -0.5}, {0.3, 0, 0}, {-0.3, 0, 0}};
  for (int f = 0; f < 4; ++f) {
    request.fingers[static_cast<std::size_t>(f)].shape = FingerRegion::Shape::kSphere;
    request.fingers[static_cast<std::size_t>(f)].center_P = centers[f];
    request.fingers[static_cast<std::size_t>(f)].radius = 0.06;
  }
  ForceClosureOptions exact;
  exact.characteristic_length = cylinder->report().characteristic_length;
  ForceClosureSolver solver(exact);
  PlanScratch scratch;
  std::size_t returned = 0;
  int cut = 0;
  // Limits as fractions of this machine's unlimited plan (~40 ms), which spends
  // most of its ranking in such searches. On a loaded machine a sweep can miss
  // every search (plans slower than the reference): then a fresh reference and
  // sweep, a few times at most.
  constexpr int kSweeps = 3;
  const auto stopped = [&] { return scratch.solver_count() > 0 ? scratch.solver_stats(0).epsilon_timed_out : 0; };
  for (int sweep = 0; sweep < kSweeps && (sweep == 0 || stopped() == 0); ++sweep) {
    double reference_ms = std::numeric_limits<double>::infinity();
    for (int run = 0; run < 3; ++run) {  // the least disturbed of three
      const PlanResult unlimited = Plan(*cylinder, request, &scratch);
      ASSERT_FALSE(unlimited.stats.limit_cut);
      reference_ms = std::min(reference_ms, unlimited.stats.total_ms);
    }
    EXPECT_EQ(stopped(), 0) << "an unlimited plan stopped a search";
    for (int twentieths = 1; twentieths < 20; ++twentieths) {
      request.hard_limit_ms = 0.05 * twentieths * reference_ms;
      const PlanResult result = Plan(*cylinder, request, &scratch);
      cut += result.stats.limit_cut ? 1 : 0;
      returned += result.grasps.size();
      for (const PlannedGrasp& planned : result.grasps) {
        // The contacts as the planner builds them (no renormalised normal): a
        // symmetric grasp's epsilon moves by 1e-8 with rounding in its input.
        std::vector<Contact> contacts;
        for (const PlannedContact& c : planned.contacts) {
          const SurfaceSample& sample = cylinder->samples()[static_cast<std::size_t>(c.sample)];
          Contact contact;
          contact.p_OC = sample.p_OS - cylinder->report().p_OCentroid;
          contact.n_O = sample.n_O;
          contact.mu = request.mu;
          contacts.push_back(contact);
        }
        EXPECT_EQ(planned.epsilon, solver.CalcEpsilon(Grasp(contacts))) << request.hard_limit_ms << " ms, rank " << planned.rank;
      }
    }
    request.hard_limit_ms = 0.0;
  }
  EXPECT_GT(cut, 0);
  EXPECT_GT(returned, 0u);  // some grasps were evaluated in time
  // Some limit fell inside an epsilon search, which stopped there.
  EXPECT_GT(stopped(), 0);
}

// A hard limit alone still gets grasps evaluated: three small regions with
// approach cones on a small sphere, in a posed frame (a new user's hand), where
// every drawn set needs the exact test and most are open. The ranking used to
// spend the whole limit refining the bounds of 40,000 sets and evaluate none.
TEST(PlannerTest, HardLimitAloneStillEvaluatesGrasps) {
  const Workspace workspace = ParseWorkspaceText(R"({
    "pose": {"position": [0.2, -0.1, 0.5], "orientation": [0.965926, 0.149429, 0.149429, 0.149429]},
    "fingers": [
      {"name": "thumb", "sphere": {"center": [0.245534, -0.083333, 0.487799], "radius": 0.015},
       "approach": {"direction": [-0.910684, -0.333333, 0.244017], "angle_deg": 25}},
      {"name": "index", "sphere": {"center": [0.166667, -0.0689, 0.520534], "radius": 0.015},
       "approach": {"direction": [0.666667, -0.622008, -0.410684], "angle_deg": 25}},
      {"name": "middle", "box": {"min": [0.172799, -0.162767, 0.476667], "max": [0.202799, -0.132767, 0.506667]},
       "approach": {"direction": [0.244017, 0.955342, 0.166667], "angle_deg": 25}}]})");
  const auto ball = ObjectModel::MakeSphere(0.05, SamplingOptions{20000, 1});
  PlanRequest request = FourAnywhere(0.5, 200000);
  request.fingers = workspace.fingers;
  request.X_PO = workspace.X_PO;
  request.top_k = 4;
  request.seed = 1;
  request.hard_limit_ms = 100.0;
  const PlanResult result = Plan(*ball, request);
  ASSERT_FALSE(result.grasps.empty()) << "sets " << result.stats.sets << ", exact " << result.stats.exact;
  // The limit cut the plan: the ranking, or (on a loaded machine, whose slow
  // search paces itself to the limit) the search, whose fewer sets then rank in time.
  EXPECT_TRUE(result.stats.limit_cut || result.stats.search_cut)
      << "total " << result.stats.total_ms << " ms, sets " << result.stats.sets;
  ForceClosureOptions exact;
  exact.characteristic_length = ball->report().characteristic_length;
  ForceClosureSolver solver(exact);
  for (const PlannedGrasp& planned : result.grasps) {
    std::vector<Contact> contacts;
    for (const PlannedContact& c : planned.contacts) {
      contacts.push_back(MakeContact(c.p_OC - ball->report().p_OCentroid, c.n_O, request.mu));
    }
    EXPECT_NEAR(planned.epsilon, solver.CalcEpsilon(Grasp(contacts)), kEpsilonTol) << "rank " << planned.rank;
    EXPECT_GT(planned.epsilon, 0.0);
  }
}

// A hard limit (a service's deadline) does not insist on a first top_k: spent
// before the search, it returns the first chunk's count and no grasp, and says
// the limit cut the ranking, where a soft budget ranks a first top_k. A soft
// budget under a spent limit is cut too. Unspent, a limit changes nothing.
TEST(PlannerTest, HardLimitReturnsOnlyWhatIsEvaluatedInTime) {
  const auto sphere = Sphere(500);
  PlanRequest request = FourAnywhere(0.5, std::int64_t{1} << 40);
  request.top_k = 20;
  request.time_budget_ms = 1e-6;
  const PlanResult soft = Plan(*sphere, request);
  EXPECT_FALSE(soft.stats.limit_cut);
  request.time_budget_ms = 0.0;
  request.hard_limit_ms = 1e-6;
  const PlanResult hard = Plan(*sphere, request);
  EXPECT_EQ(hard.stats.sets, soft.stats.sets);  // the first work item, drawn whatever the budget
  EXPECT_GE(soft.grasps.size(), 10u);
  EXPECT_TRUE(hard.grasps.empty());
  EXPECT_TRUE(hard.stats.limit_cut);
  // The near-duplicate count (seconds with 1e5 closed sets) is given up, not run
  // past the limit or budget; it says so.
  EXPECT_GT(hard.stats.force_closure, 0);
  EXPECT_EQ(hard.stats.unique, -1);
  EXPECT_EQ(soft.stats.unique, -1);
  request.time_budget_ms = 1e9;  // soft and roomy, under a spent limit
  const PlanResult both = Plan(*sphere, request);
  EXPECT_TRUE(both.grasps.empty());
  EXPECT_TRUE(both.stats.limit_cut);
  request.max_sets = 3000;
  request.time_budget_ms = 0.0;
  request.hard_limit_ms = 1e9;
  const PlanResult roomy = Plan(*sphere, request);
  EXPECT_FALSE(roomy.stats.limit_cut);
  EXPECT_GT(roomy.stats.unique, 0);
  EXPECT_LE(roomy.stats.unique, roomy.stats.force_closure);
  request.hard_limit_ms = 0.0;
  const PlanResult reference = Plan(*sphere, request);
  ASSERT_EQ(roomy.grasps.size(), reference.grasps.size());
  ASSERT_FALSE(reference.grasps.empty());
  for (std::size_t g = 0; g < reference.grasps.size(); ++g) {
    EXPECT_EQ(roomy.grasps[g].set, reference.grasps[g].set);
    EXPECT_EQ(roomy.grasps[g].epsilon, reference.grasps[g].epsilon);
    EXPECT_EQ(roomy.grasps[g].min_mu, reference.grasps[g].min_mu);
  }
  request.hard_limit_ms = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid([&] { Plan(*sphere, request); }, "hard_limit_ms is NaN");
}

TEST(PlannerTest, AllocationsDoNotGrowWithSets) {
  const auto sphere = Sphere(2000);
  PlanRequest request = FourAnywhere(0.5, 1000);
  const auto count = [&](std::int64_t sets) {
    request.max_sets = sets;
    const long long before = g_allocations.load();
    const PlanResult result = Plan(*sphere, request);
    EXPECT_EQ(result.stats.sets, sets);
    return g_allocations.load() - before;
  };
  count(500);  // warm-up of lazily allocated state
  const long long small = count(500);
  const long long large = count(5000);
  // 4,500 more sets (thousands of them force closure): only the growth of the
  // result vectors (logarithmic) may add allocations.
  EXPECT_LT(large - small, 200) << "small " << small << " large " << large;
}

// A unit vector uniform on the sphere (rejection from the cube).
Vector3d RandomUnit(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Vector3d v;
  do {
    v = Vector3d(uniform(rng), uniform(rng), uniform(rng));
  } while (v.norm() < 1e-3 || v.norm() > 1.0);
  return v.normalized();
}

// Property test of the cheap rejection against the exact test: it must never
// reject a force-closure grasp, and it must reject something.
TEST(PlannerTest, CheapRejectionIsNecessary) {
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> friction(0.1, 1.2);
  const auto random_unit = [&] { return RandomUnit(rng); };
  ForceClosureSolver solver;
  int rejected = 0, closure = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int n = 2 + trial % 4;  // 2..5 contacts
    std::vector<Contact> contacts;
    for (int i = 0; i < n; ++i) {
      // Points on a unit sphere, normals scattered around the inward normal.
      const Vector3d p = random_unit();
      const Vector3d normal = -p + 0.6 * random_unit();
      contacts.push_back(MakeContact(p, normal, friction(rng)));
    }
    const Grasp grasp(contacts);
    const bool cheap = internal::IsCheaplyNotForceClosure(grasp);
    const bool exact = solver.CalcForceClosure(grasp);
    rejected += cheap ? 1 : 0;
    closure += exact ? 1 : 0;
    EXPECT_FALSE(cheap && exact) << "trial " << trial << " rejected a force-closure grasp";
  }
  EXPECT_GT(rejected, 300);
  EXPECT_GT(closure, 100);
  // All four normals along +z: no force can push along -z.
  std::vector<Contact> same;
  for (const Vector3d& p : {Vector3d(1, 0, 0), Vector3d(0, 1, 0), Vector3d(-1, 0, 0), Vector3d(0, -1, 0)}) {
    same.push_back(MakeContact(p, Vector3d(0, 0, 1), 0.5));
  }
  EXPECT_TRUE(internal::IsCheaplyNotForceClosure(Grasp(same)));
}

// The search's pacing: a timed bound that measured a preemption (milliseconds
// for a microsecond's work) used to stand for every set found, and a 1 s search
// stopped after 16 ms. Such a sample counts for at most kMaxRatio times the
// fastest timed before it; the first only sets the fastest.
TEST(PlannerTest, BoundCostEstimateIsNotMovedByOnePreemptedSample) {
  constexpr std::int64_t kRatio = internal::BoundCostEstimate::kMaxRatio;
  internal::BoundCostEstimate estimate;
  EXPECT_EQ(estimate.count(), 0);
  EXPECT_EQ(estimate.mean_ns(), 0.0);
  estimate.Add(600);  // the first: nothing to compare it to
  EXPECT_EQ(estimate.count(), 0);
  estimate.Add(500);
  estimate.Add(700);
  EXPECT_EQ(estimate.count(), 2);
  EXPECT_DOUBLE_EQ(estimate.mean_ns(), 600.0);
  estimate.Add(5'000'000);  // preempted: counts as kRatio x the fastest (500)
  EXPECT_DOUBLE_EQ(estimate.mean_ns(), (500.0 + 700.0 + kRatio * 500.0) / 3.0);
  // A preempted first sample is no worse: the next one is its own.
  internal::BoundCostEstimate late;
  late.Add(3'000'000);
  late.Add(400);
  EXPECT_DOUBLE_EQ(late.mean_ns(), 400.0);
  late.Add(0);  // no measurement: ignored, and does not become the fastest
  late.Add(-5);
  EXPECT_EQ(late.count(), 1);
  late.Add(2'000'000);
  EXPECT_DOUBLE_EQ(late.mean_ns(), (400.0 + kRatio * 400.0) / 2.0);

  // Threads adding at once lose no sample, and the cap holds for each.
  internal::BoundCostEstimate shared;
  shared.Add(1000);
  constexpr int kThreads = 4, kEach = 20000;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&shared, t] {
      for (int i = 0; i < kEach; ++i) shared.Add(i % 100 == 0 ? 1'000'000 + t : 1000 + (i % 7));
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(shared.count(), kThreads * kEach);
  EXPECT_LE(shared.mean_ns(), 1006.0 + kRatio * 1000.0 / 100.0 + 1.0);
  EXPECT_GE(shared.mean_ns(), 1000.0);
}

// The cheap bound must never be below the solver's epsilon, with exact or
// linearised cones, and must not be useless either.
TEST(PlannerTest, EpsilonUpperBoundBoundsEpsilon) {
  constexpr double kLength = 0.7;
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  const auto random_unit = [&] { return RandomUnit(rng); };
  for (const int edges : {0, 8}) {
    ForceClosureOptions options;
    options.cone_edges = edges;
    options.characteristic_length = kLength;
    ForceClosureSolver solver(options);
    int closed = 0, aimed_below = 0, improved = 0;
    double ratio_sum = 0.0;
    for (int trial = 0; trial < 400; ++trial) {
      const int n = 3 + trial % 3;
      std::vector<Contact> contacts;
      for (int i = 0; i < n; ++i) {
        const Vector3d p = 0.5 * random_unit();
        contacts.push_back(MakeContact(p, -p + 0.3 * random_unit(), 0.3 + 0.5 * (uniform(rng) + 1.0)));
      }
      const Grasp grasp(contacts);
      if (!solver.CalcForceClosure(grasp)) continue;
      ++closed;
      const double epsilon = solver.CalcEpsilon(grasp);
      const double coarse = internal::CalcEpsilonUpperBound(grasp, kLength, 0);
      const double fine = internal::CalcEpsilonUpperBound(grasp, kLength, 150);
      EXPECT_GE(fine, epsilon) << "trial " << trial << " edges " << edges;
      EXPECT_LE(fine, coarse);
      // More starts: the first descent is the same, the others can only lower it.
      const double restarted = internal::CalcEpsilonUpperBound(
          grasp, kLength, 150, -std::numeric_limits<double>::infinity(), 5);
      EXPECT_GE(restarted, epsilon) << "trial " << trial << " edges " << edges;
      EXPECT_LE(restarted, fine);
      improved += restarted < fine * (1.0 - 1e-6) ? 1 : 0;
      const double aimed_restarted = internal::CalcEpsilonUpperBound(grasp, kLength, 150, 1.1 * epsilon, 5);
      EXPECT_GE(aimed_restarted, epsilon);
      // Aiming at a level (Polyak steps, stopping below it) still gives a valid
      // bound, and one below the level when epsilon is well below it.
      const double early = internal::CalcEpsilonUpperBound(grasp, kLength, 150, 2.0 * epsilon);
      EXPECT_GE(early, epsilon);
      aimed_below += early < 2.0 * epsilon ? 1 : 0;
      ratio_sum += fine / epsilon;
    }
    ASSERT_GT(closed, 50) << "edges " << edges;
    if (edges == 0) {
      EXPECT_GT(aimed_below, closed / 2);
      // The restarts escape local minima of h on the sphere for some grasps.
      EXPECT_GT(improved, closed / 4) << improved << " of " << closed;
    }
    // With exact cones, on average within a small factor of epsilon (about 1.5
    // here); linearised cones have a smaller W than the circles the bound uses.
    if (edges == 0) {
      EXPECT_LT(ratio_sum / closed, 3.0);
    }
  }
}

// The ranking resumes a set's bound where its last turn left it: in pieces, the
// descent takes exactly the steps it takes in one go.
TEST(PlannerTest, EpsilonUpperBoundResumesWhereItStopped) {
  constexpr double kLength = 0.7;
  constexpr int kIterations = 40;
  constexpr int kStarts = 4;
  std::mt19937_64 rng(5);
  int compared = 0;
  for (int trial = 0; trial < 100; ++trial) {
    std::vector<Contact> contacts;
    for (int i = 0; i < 4; ++i) {
      const Vector3d p = 0.5 * RandomUnit(rng);
      contacts.push_back(MakeContact(p, -p + 0.3 * RandomUnit(rng), 0.6));
    }
    const Grasp grasp(contacts);
    const double whole = internal::CalcEpsilonUpperBound(
        grasp, kLength, kIterations, -std::numeric_limits<double>::infinity(), kStarts);
    internal::UpperBoundSearch search;
    internal::StartEpsilonUpperBound(grasp, kLength, kStarts, &search);
    double pieces = 0.0;
    int calls = 0;
    while (!search.done()) {
      pieces = internal::ContinueEpsilonUpperBound(
          grasp, kLength, kIterations, -std::numeric_limits<double>::infinity(), 7 + trial % 5, &search);
      ++calls;
    }
    EXPECT_EQ(pieces, whole) << "trial " << trial;
    EXPECT_GT(calls, kStarts) << "trial " << trial;  // really in pieces
    // A spent search stays where it is.
    EXPECT_EQ(internal::ContinueEpsilonUpperBound(grasp, kLength, kIterations, 0.0, 100, &search), whole);
    ++compared;
  }
  EXPECT_EQ(compared, 100);
}

// Finger i confined to a ball of radius `radius_factor` merging tolerances
// around centers_O[i] (so near-duplicates abound when the balls are small).
void ConfineFingersToBalls(const ObjectModel& object, const std::vector<Vector3d>& centers_O,
                           double radius_factor, PlanRequest* request) {
  request->fingers = MakeUnconstrainedFingers(static_cast<int>(centers_O.size()));
  const double radius = radius_factor * kDuplicateFraction * object.report().characteristic_length;
  for (std::size_t f = 0; f < centers_O.size(); ++f) {
    request->fingers[f].shape = FingerRegion::Shape::kSphere;
    request->fingers[f].center_P = centers_O[f];
    request->fingers[f].radius = radius;
  }
}

// The surface points of the given samples.
std::vector<Vector3d> SamplePoints(const ObjectModel& object, const std::vector<int>& samples) {
  std::vector<Vector3d> points;
  for (const int s : samples) points.push_back(object.samples()[static_cast<std::size_t>(s)].p_OS);
  return points;
}

// Lazy evaluation returns the grasps that ranking every force-closure set by
// epsilon would: compare with a brute-force greedy pass over all of them, on
// both primitives, for one and several grasps, four and five fingers, and with
// near-duplicates by the hundred.
TEST(PlannerTest, LazyRankingMatchesBruteForce) {
  struct Case {
    const char* name;
    std::shared_ptr<const ObjectModel> object;
    int fingers, top_k;
    bool caps;  // fingers confined to small caps at a tetrahedron's corners
    std::int64_t sets{600};
  };
  const auto cylinder = ObjectModel::MakeCylinder(0.3, 1.0, SamplingOptions{3000, 3});
  const std::vector<Case> cases = {
      {"sphere, 4 fingers, top 8", Sphere(3000), 4, 8, false},
      {"cylinder, 4 fingers, top 1", cylinder, 4, 1, false},
      {"cylinder, 5 fingers, top 3", cylinder, 5, 3, false},
      // Caps of radius 3 merging tolerances on a dense sampling: many sets are
      // near-duplicates, so the merging skips grasps among the best and keeps
      // some below the top_k-th epsilon evaluated.
      {"sphere caps, 4 fingers, top 20", Sphere(100000), 4, 20, true},
      // 20 samples: sets repeat and merge, and the top_k-th epsilon evaluated rises
      // above bounds that must still be refined (this once looped for ever).
      {"sphere of 20 samples, 4000 sets, top 100", Sphere(20), 4, 100, false, 4000},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    PlanRequest request = FourAnywhere(0.5, c.sets);
    request.fingers = MakeUnconstrainedFingers(c.fingers);
    request.top_k = c.top_k;
    if (c.caps) {
      std::vector<Vector3d> corners;
      for (const Vector3d& corner : {Vector3d(1, 1, 1), Vector3d(1, -1, -1), Vector3d(-1, 1, -1),
                                     Vector3d(-1, -1, 1)}) {
        corners.push_back(0.5 * corner.normalized());
      }
      ConfineFingersToBalls(*c.object, corners, 3.0, &request);
    }
    const PlanResult result = Plan(*c.object, request);
    ASSERT_EQ(result.grasps.size(), static_cast<std::size_t>(c.top_k));
    // Brute force: every set given the exact test, and with top_k beyond the
    // number of sets, every force-closure set is evaluated and the greedy
    // merging runs over all of them.
    request.top_k = 100000;
    request.classify_all = true;
    const PlanResult all = Plan(*c.object, request);
    EXPECT_EQ(all.stats.epsilons, all.stats.force_closure);
    EXPECT_EQ(all.stats.unverified, 0);
    EXPECT_LT(result.stats.epsilons, all.stats.force_closure);  // the point of it
    if (c.caps) {
      // (The paper's test accepts these sets, so none waits for the exact test.)
      EXPECT_LT(all.stats.unique, all.stats.force_closure - 20);  // merging at work
    } else {
      EXPECT_GT(result.stats.unverified, 0);  // the point of the lazy exact test
    }
    ASSERT_GE(all.grasps.size(), static_cast<std::size_t>(c.top_k));
    for (std::size_t g = 0; g < static_cast<std::size_t>(c.top_k); ++g) {
      EXPECT_EQ(result.grasps[g].epsilon, all.grasps[g].epsilon) << "rank " << g + 1;
      EXPECT_EQ(result.grasps[g].set, all.grasps[g].set) << "rank " << g + 1;
    }
  }
}

// The lazy ranking against brute force (top_k beyond the number of sets) on
// random requests: objects, friction, finger counts and balls, cone models,
// budgets of sets and top_k all drawn from a fixed seed.
TEST(PlannerTest, LazyRankingMatchesBruteForceOnRandomRequests) {
  constexpr int kRequests = 40;
  std::mt19937_64 rng(2024);
  const auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
  const auto integer = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  int compared = 0, ranked = 0;
  for (int trial = 0; trial < kRequests; ++trial) {
    const SamplingOptions sampling{integer(300, 3000), static_cast<std::uint64_t>(integer(1, 1000))};
    std::shared_ptr<const ObjectModel> object;
    switch (trial % 3) {
      case 0: object = ObjectModel::MakeSphere(0.05, sampling); break;
      case 1: object = ObjectModel::MakeCylinder(0.03, 0.1, sampling); break;
      default: object = ObjectModel::MakeBox(Vector3d(0.06, 0.08, 0.1), sampling); break;
    }
    PlanRequest request;
    const int fingers = integer(3, 5);
    if (trial % 2 == 0) {
      std::vector<int> centers;
      for (int f = 0; f < fingers; ++f) centers.push_back(integer(0, sampling.count - 1));
      ConfineFingersToBalls(*object, SamplePoints(*object, centers), uniform(1.0, 10.0), &request);
    } else {
      request.fingers = MakeUnconstrainedFingers(fingers);
    }
    request.mu = uniform(0.2, 1.0);
    request.max_sets = integer(50, 800);
    request.top_k = integer(1, 20);
    request.seed = rng();
    request.exact.cone_edges = std::array<int, 3>{0, 8, 12}[static_cast<std::size_t>(trial % 3)];
    SCOPED_TRACE("trial " + std::to_string(trial));
    const std::size_t top_k = static_cast<std::size_t>(request.top_k);
    const PlanResult lazy = Plan(*object, request);
    request.top_k = 100000;
    request.classify_all = true;
    const PlanResult all = Plan(*object, request);
    ASSERT_EQ(lazy.grasps.size(), std::min(top_k, all.grasps.size()));
    for (std::size_t g = 0; g < lazy.grasps.size(); ++g) {
      EXPECT_EQ(lazy.grasps[g].set, all.grasps[g].set) << "rank " << g + 1;
      EXPECT_EQ(lazy.grasps[g].epsilon, all.grasps[g].epsilon) << "rank " << g + 1;
      EXPECT_EQ(lazy.grasps[g].min_mu, all.grasps[g].min_mu) << "rank " << g + 1;
    }
    // The lazy funnel brackets the complete one: its exact "yes" sets are some of
    // all of them, the rest are among the unverified, and sets rejected by a
    // negative epsilon bound are exact "no"s of the complete count.
    EXPECT_EQ(all.stats.unverified, 0);
    EXPECT_EQ(lazy.stats.sets, all.stats.sets);
    EXPECT_EQ(lazy.stats.geometric, all.stats.geometric);
    EXPECT_LE(lazy.stats.exact, all.stats.exact);
    EXPECT_LE(all.stats.exact, lazy.stats.exact + lazy.stats.unverified);
    EXPECT_GE(lazy.stats.cheap_rejected, all.stats.cheap_rejected);
    // With linearised cones the paper's yes decides nothing: its sets go down the
    // funnel with the rest.
    const std::int64_t paper_closed = request.exact.cone_edges == 0 ? lazy.stats.geometric : 0;
    EXPECT_EQ(lazy.stats.force_closure, paper_closed + lazy.stats.exact);
    EXPECT_LE(paper_closed + lazy.stats.cheap_rejected + lazy.stats.exact + lazy.stats.unverified, lazy.stats.sets);
    ++compared;
    ranked += lazy.grasps.empty() ? 0 : 1;
  }
  EXPECT_EQ(compared, kRequests);
  EXPECT_GT(ranked, kRequests / 2);  // most requests found grasps to compare
}

// Twin sets (the same contacts drawn twice) have the same epsilon: the lower set
// index comes first, as in the brute force, also when the other twin's epsilon
// is known first (found by a random search, linearised cones).
TEST(PlannerTest, LazyRankingBreaksEpsilonTiesBySetLikeBruteForce) {
  const auto sphere = ObjectModel::MakeSphere(0.05, SamplingOptions{1166, 19});
  PlanRequest request;
  ConfineFingersToBalls(*sphere, SamplePoints(*sphere, {350, 986, 1125, 714}), 8.8435036145347041, &request);
  request.mu = 0.75325987981065046;
  request.max_sets = 658;
  request.top_k = 8;
  request.seed = 4030476156471835860ULL;
  request.exact.cone_edges = 12;
  const PlanResult lazy = Plan(*sphere, request);
  request.top_k = 100000;
  const PlanResult all = Plan(*sphere, request);
  ASSERT_EQ(lazy.grasps.size(), 8u);
  ASSERT_GE(all.grasps.size(), 8u);
  for (std::size_t g = 0; g < 8; ++g) {
    EXPECT_EQ(lazy.grasps[g].set, all.grasps[g].set) << "rank " << g + 1;
    EXPECT_EQ(lazy.grasps[g].epsilon, all.grasps[g].epsilon) << "rank " << g + 1;
  }
}

TEST(PlannerTest, RegionContainsMatchesItsDefinition) {
  FingerRegion box;
  box.shape = FingerRegion::Shape::kBox;
  box.box_min_P = Vector3d(0, 0, 0);
  box.box_max_P = Vector3d(1, 1, 1);
  EXPECT_TRUE(RegionContains(box, Vector3d(1, 0.5, 0), Vector3d::UnitX()));  // closed
  EXPECT_FALSE(RegionContains(box, Vector3d(1.001, 0.5, 0.5), Vector3d::UnitX()));
  FingerRegion ball;
  ball.shape = FingerRegion::Shape::kSphere;
  ball.center_P = Vector3d(0, 0, 1);
  ball.radius = 0.5;
  EXPECT_TRUE(RegionContains(ball, Vector3d(0, 0.3, 1.3), Vector3d::UnitX()));
  EXPECT_FALSE(RegionContains(ball, Vector3d(0, 0.4, 1.4), Vector3d::UnitX()));
  ball.has_approach = true;
  ball.approach_P = Vector3d(0, 0, -3);
  ball.approach_angle = 30.0 * kPi / 180.0;
  const Vector3d inside = Eigen::AngleAxisd(29.0 * kPi / 180.0, Vector3d::UnitX()) * Vector3d(0, 0, -1);
  const Vector3d outside = Eigen::AngleAxisd(31.0 * kPi / 180.0, Vector3d::UnitX()) * Vector3d(0, 0, -1);
  EXPECT_TRUE(RegionContains(ball, Vector3d(0, 0, 1), inside));
  EXPECT_FALSE(RegionContains(ball, Vector3d(0, 0, 1), outside));
}

}  // namespace
}  // namespace grasp
