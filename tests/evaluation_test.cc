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
  EXPECT_THROW(EvaluateGrasps({}, options), std::invalid_argument);
}

}  // namespace
}  // namespace grasp
