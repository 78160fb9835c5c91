#include "grasp/evaluation.h"
#include "grasp/internal/run_workers.h"

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace grasp {
namespace {

using Clock = std::chrono::steady_clock;

// Workers of `threads` that get at least one of `count` items (at least one).
std::size_t WorkerCount(std::size_t count, int threads) {
  return std::max<std::size_t>(1, std::min<std::size_t>(static_cast<std::size_t>(threads), count));
}

// Runs body(worker, begin, end) over [0, count) split into contiguous chunks,
// one per worker, on `threads` threads (the calling thread is worker 0).
template <typename Body>
void ParallelChunks(std::size_t count, int threads, Body&& body) {
  const std::size_t workers = WorkerCount(count, threads);
  const std::size_t chunk = workers == 1 ? count : (count + workers - 1) / workers;
  internal::RunWorkers(static_cast<int>(workers), [&](int w) {
    const std::size_t begin = std::min(count, static_cast<std::size_t>(w) * chunk);
    body(static_cast<std::size_t>(w), begin, std::min(count, begin + chunk));
  });
}

}  // namespace

void ValidateEvaluationOptions(const EvaluationOptions& options) {
  if (options.threads < 1) {
    throw std::invalid_argument("threads " + std::to_string(options.threads) +
                                " must be >= 1");
  }
  ValidateForceClosureOptions(options.exact);
  ValidateGeometricOptions(options.geometric);
  // A geometric-only run takes the paper's yes as closure, which holds for
  // circular cones only (see geometric_test.h).
  if (options.method == EvaluationMethod::kGeometric && options.exact.cone_edges != 0) {
    throw std::invalid_argument("method geometric decides with circular friction cones; cone_edges " +
                                std::to_string(options.exact.cone_edges) +
                                " (linearised cones) needs method exact or all");
  }
}

std::vector<GraspEvaluation> EvaluateGrasps(std::span<const Grasp> grasps,
                                            const EvaluationOptions& options,
                                            EvaluationTimings* timings) {
  ValidateEvaluationOptions(options);
  std::vector<GraspEvaluation> results(grasps.size());
  const bool run_geometric = options.method != EvaluationMethod::kExact;
  const bool run_exact = options.method != EvaluationMethod::kGeometric;

  // Solvers (and so their scratch) are built before the clock starts, one per
  // worker that has grasps to evaluate.
  std::vector<ForceClosureSolver> solvers;
  const std::size_t workers = WorkerCount(grasps.size(), options.threads);
  for (std::size_t w = 0; w < workers; ++w) solvers.emplace_back(options.exact);

  const Clock::time_point classify_start = Clock::now();
  ParallelChunks(grasps.size(), options.threads,
                 [&](std::size_t worker, std::size_t begin, std::size_t end) {
                   ForceClosureSolver& solver = solvers[worker];
                   for (std::size_t i = begin; i < end; ++i) {
                     GraspEvaluation& out = results[i];
                     if (run_geometric) {
                       out.geometric = CalcGeometricForceClosure(grasps[i], options.geometric);
                       out.geometric_evaluated = true;
                     }
                     if (run_exact) {
                       out.force_closure = solver.CalcForceClosure(grasps[i]);
                       out.exact_evaluated = true;
                     }
                   }
                 });
  const Clock::time_point classify_end = Clock::now();

  if (options.quality) {
    ParallelChunks(grasps.size(), options.threads,
                   [&](std::size_t worker, std::size_t begin, std::size_t end) {
                     ForceClosureSolver& solver = solvers[worker];
                     for (std::size_t i = begin; i < end; ++i) {
                       // Geometric-only runs still know their "yes" grasps are closed.
                       const bool closed = results[i].exact_evaluated
                                               ? results[i].force_closure
                                               : results[i].geometric.force_closure;
                       if (!closed) continue;
                       results[i].quality = solver.CalcQuality(grasps[i]);
                       results[i].quality_evaluated = true;
                     }
                   });
  }
  const Clock::time_point quality_end = Clock::now();
  if (timings != nullptr) {
    timings->classify_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(classify_end - classify_start)
            .count();
    timings->quality_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(quality_end - classify_end).count();
  }
  return results;
}

}  // namespace grasp
