#pragma once
// Batch evaluation: the paper's verdict, the exact verdict and the quality
// measures of many grasps in one call, optionally on several threads.

#include <cstdint>
#include <span>
#include <vector>

#include "grasp/contact.h"
#include "grasp/force_closure.h"
#include "grasp/geometric_test.h"

namespace grasp {

enum class EvaluationMethod {
  kGeometric,  ///< the paper's test only
  kExact,      ///< the exact test only
  kAll,        ///< both
};

struct EvaluationOptions {
  /// kGeometric takes the paper's yes as closure, so it needs circular cones
  /// (exact.cone_edges 0): the paper's test says nothing of linearised ones.
  EvaluationMethod method{EvaluationMethod::kAll};
  GeometricOptions geometric;
  ForceClosureOptions exact;
  bool quality{true};  ///< compute epsilon and min_mu of force-closure grasps
  int threads{1};      ///< >= 1 worker threads (no more are started than grasps)
};

/// Validates options (the cone model, the paper's test's options, the method
/// with the cone model). @throws std::invalid_argument naming the field and value.
void ValidateEvaluationOptions(const EvaluationOptions& options);

struct GraspEvaluation {
  // The paper's test (valid when `geometric_evaluated`).
  bool geometric_evaluated{false};
  GeometricResult geometric;
  // The exact test (valid when `exact_evaluated`).
  bool exact_evaluated{false};
  bool force_closure{false};
  // Quality of force-closure grasps (valid when `quality_evaluated`).
  bool quality_evaluated{false};
  GraspQuality quality;
};

/// Wall times of the two phases, in nanoseconds: the verdicts alone, and the
/// quality measures alone (neither counts parsing or output).
struct EvaluationTimings {
  std::int64_t classify_ns{0};
  std::int64_t quality_ns{0};
};

/// Evaluates every grasp. Each worker owns its ForceClosureSolver scratch, so no
/// heap allocation happens per grasp; results are in input order whatever the
/// thread count. @throws std::invalid_argument on bad options.
std::vector<GraspEvaluation> EvaluateGrasps(std::span<const Grasp> grasps,
                                            const EvaluationOptions& options,
                                            EvaluationTimings* timings = nullptr);

}  // namespace grasp
