// EvaluateGrasps: results in input order whatever the thread count, quality only
// for grasps known to be force closure, options validated.
#include "grasp/evaluation.h"

#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "expect_invalid.h"

namespace grasp {
namespace {

constexpr std::uint32_t kSeed = 7;
constexpr int kGrasps = 300;

// Four contacts on a unit sphere: thumb near the south pole, the others random on
// the northern half, so that a good share is force closure.
std::vector<Grasp> RandomSphereGrasps() {
  std::mt19937 rng(kSeed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<Grasp> grasps;
  for (int i = 0; i < kGrasps; ++i) {
    std::vector<Contact> contacts;
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector3d p(normal(rng), normal(rng), normal(rng));
      p.normalize();
      p.z() = k == 0 ? -std::abs(p.z()) - 1.0 : std::abs(p.z());
      p.normalize();
      contacts.push_back(MakeContact(p, -p, 0.4));
    }
    grasps.emplace_back(contacts);
  }
  return grasps;
}

TEST(EvaluationTest, ThreadCountDoesNotChangeResults) {
  const std::vector<Grasp> grasps = RandomSphereGrasps();
  EvaluationOptions one;
  one.exact.characteristic_length = 1.0;
  EvaluationOptions three = one;
  three.threads = 3;
  EvaluationTimings timings;
  const std::vector<GraspEvaluation> a = EvaluateGrasps(grasps, one, &timings);
  const std::vector<GraspEvaluation> b = EvaluateGrasps(grasps, three);
  ASSERT_EQ(a.size(), grasps.size());
  ASSERT_EQ(b.size(), grasps.size());
  int closed = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].force_closure, b[i].force_closure) << i;
    EXPECT_EQ(a[i].geometric.force_closure, b[i].geometric.force_closure) << i;
    EXPECT_EQ(a[i].quality_evaluated, a[i].force_closure) << i;
    if (a[i].force_closure) {
      ++closed;
      EXPECT_DOUBLE_EQ(a[i].quality.epsilon, b[i].quality.epsilon) << i;
      EXPECT_GT(a[i].quality.epsilon, 0.0) << i;
    }
    // The paper's test is sufficient: its yes is an exact yes.
    if (a[i].geometric.force_closure) {
      EXPECT_TRUE(a[i].force_closure) << i;
    }
  }
  EXPECT_GT(closed, 0);
  EXPECT_LT(closed, kGrasps);
  EXPECT_GT(timings.classify_ns, 0);  // hundreds of grasps take microseconds
  EXPECT_GT(timings.quality_ns, 0);   // some closed (above)
}

TEST(EvaluationTest, GeometricOnlyRunsMeasureTheGraspsItAccepts) {
  const std::vector<Grasp> grasps = RandomSphereGrasps();
  EvaluationOptions options;
  options.method = EvaluationMethod::kGeometric;
  options.exact.characteristic_length = 1.0;
  const std::vector<GraspEvaluation> results = EvaluateGrasps(grasps, options);
  for (const GraspEvaluation& r : results) {
    EXPECT_FALSE(r.exact_evaluated);
    EXPECT_TRUE(r.geometric_evaluated);
    EXPECT_EQ(r.quality_evaluated, r.geometric.force_closure);
  }
}

TEST(EvaluationTest, BadOptionsNameTheField) {
  EvaluationOptions options;
  options.threads = 0;
  try {
    ValidateEvaluationOptions(options);
    FAIL() << "threads 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("threads 0"), std::string::npos) << e.what();
  }
  options.threads = 1;
  options.exact.cone_edges = 2;
  using testing::ExpectInvalid;
  ExpectInvalid([&] { EvaluateGrasps({}, options); }, "cone_edges 2 must be 0 (exact cones) or between 3 and 64");
  // Refused up front on any thread count: thrown on a worker thread of its own,
  // it once terminated the process.
  const std::vector<Grasp> grasps = RandomSphereGrasps();
  options = EvaluationOptions{};
  options.threads = 2;
  options.geometric.coplanar_tolerance = std::nan("");
  ExpectInvalid([&] { EvaluateGrasps(grasps, options); }, "coplanar_tolerance nan is not a finite number >= 0");
  options.geometric.coplanar_tolerance = -1;
  ExpectInvalid([&] { ValidateEvaluationOptions(options); }, "coplanar_tolerance -1");
  // The paper's yes is no proof under linearised cones, so it cannot stand alone.
  options = EvaluationOptions{};
  options.method = EvaluationMethod::kGeometric;
  options.exact.cone_edges = 8;
  ExpectInvalid([&] { EvaluateGrasps(grasps, options); },
                "method geometric decides with circular friction cones; cone_edges 8 (linearised cones) needs "
                "method exact or all");
  options.method = EvaluationMethod::kAll;
  EXPECT_EQ(EvaluateGrasps(grasps, options).size(), grasps.size());
}

// More threads than grasps: each grasp once, in order, as on one thread.
TEST(EvaluationTest, MoreThreadsThanGraspsEvaluateEachOnce) {
  std::vector<Grasp> grasps = RandomSphereGrasps();
  grasps.resize(3);
  EvaluationOptions options;
  const std::vector<GraspEvaluation> one = EvaluateGrasps(grasps, options);
  options.threads = 1000;
  const std::vector<GraspEvaluation> many = EvaluateGrasps(grasps, options);
  ASSERT_EQ(many.size(), one.size());
  for (std::size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(many[i].force_closure, one[i].force_closure) << i;
    EXPECT_EQ(many[i].geometric.rejected_by, one[i].geometric.rejected_by) << i;
    EXPECT_EQ(many[i].quality.epsilon, one[i].quality.epsilon) << i;
  }
}

}  // namespace
}  // namespace grasp
