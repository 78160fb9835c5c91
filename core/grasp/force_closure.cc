#include "grasp/force_closure.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "grasp/internal/epa_polytope.h"
#include "grasp/internal/gjk_containment.h"
#include "grasp/internal/wrench_space.h"

namespace grasp {

namespace internal {

struct ForceClosureScratch {
  WrenchSpace ws;
  GjkScratch gjk;
  EpaScratch epa;
  ForceClosureStats stats;
};

}  // namespace internal

namespace {

using internal::Containment;
using internal::Vector6d;

// A centroid this close to the origin (primitive wrenches have norm ~1) is the
// origin: it is interior whenever W is full-dimensional.
constexpr double kCentroidAtOrigin = 1e-12;
// The verdict's margin is kVerdictMargin * max(|c|, kMarginFloor) (see
// ContainNearOrigin); primitive wrenches have norm ~1.
constexpr double kMarginFloor = 1e-3;
// The epsilon search's second try after a degenerate stop (see epa_polytope.h).
constexpr double kEpaRetryTolerance = 1e-8;
// Escapes from flat simplices (see ContainWithEscape): step relative to |q| and
// nesting depth.
constexpr double kEscapeStep = 0.1;
constexpr int kMaxEscapes = 2;

// Runs the containment test of q = -kVerdictMargin * c (c the primitive centroid)
// on an already built wrench space; on kInside s->gjk holds a simplex around q.
// The iteration starts from the vertex of W furthest towards q, not from c: c lies
// on the line through q and the origin, and the origin lies in many hyperplanes
// spanned by primitive wrenches (two contacts' wrench subspaces share a line), so
// with c in the corral q too often falls on a 5-simplex and the iteration stalls.
Containment ContainWithEscape(internal::ForceClosureScratch* s, const Vector6d& q,
                              const Vector6d& c, int depth) {
  Vector6d start;
  internal::CalcSupport(s->ws, q - c, &start);
  const Containment result =
      internal::CalcContainment(s->ws, q, start, kMaxVerdictIterations, &s->gjk);
  if (result != Containment::kUndecided || !s->gjk.has_escape || depth >= kMaxEscapes) {
    return result;
  }
  // q fell into the relative interior of a flat simplex. q is inside W if the two
  // points q +- delta * escape are (convexity); if one is not, q is within delta
  // of the boundary and "no" is within the margin's meaning.
  const Vector6d escape = s->gjk.escape;
  const double delta = kEscapeStep * q.norm();
  for (const double sign : {1.0, -1.0}) {
    const Containment side = ContainWithEscape(s, q + sign * delta * escape, c, depth + 1);
    if (side != Containment::kInside) return side;
  }
  return Containment::kInside;
}

Containment ContainNearOrigin(internal::ForceClosureScratch* s, Vector6d* q) {
  const Vector6d c = internal::CalcPrimitiveCentroid(s->ws);
  const double c_norm = c.norm();
  Vector6d start;
  if (c_norm <= kCentroidAtOrigin) {
    // Only the epsilon search gets here (the verdict calls such a grasp closed):
    // any point of W near the origin serves as its start. Symmetric grasps
    // (antipodal pairs: many sets of primitive wrenches spanning hyperplanes
    // through the origin) can leave the first on flat simplices, above all with
    // linearised cones: then points along a direction off all such hyperplanes.
    internal::CalcSupport(s->ws, Vector6d::Unit(0), &start);
    *q = -kVerdictMargin * start;
    Containment around = ContainWithEscape(s, *q, c, 0);
    const Vector6d generic = Vector6d(1.0, 0.618, 0.382, 0.236, 0.146, 0.09).normalized();
    for (const double scale : {1e-6, 1e-3}) {
      if (around == Containment::kInside) break;
      *q = scale * generic;
      around = ContainWithEscape(s, *q, c, 0);
    }
    return around;
  }
  // q stays on the ray from c through the origin, but never nearer the origin
  // than kVerdictMargin * kMarginFloor: symmetric grasps (antipodal pairs) have
  // c ~ 1e-9, and q = -kVerdictMargin * c would sit at rounding level, where the
  // iteration stalls and answers "no" for grasps deep in closure.
  *q = -(kVerdictMargin * std::max(c_norm, kMarginFloor) / c_norm) * c;
  return ContainWithEscape(s, *q, c, 0);
}

// The verdict on an already built wrench space.
bool DecideForceClosure(internal::ForceClosureScratch* s) {
  ++s->stats.verdicts;
  if (!(internal::CalcRankRatio(s->ws) > kRankTolerance)) return false;
  const Vector6d c = internal::CalcPrimitiveCentroid(s->ws);
  // The origin is the centroid, interior since W is full-dimensional.
  if (c.norm() <= kCentroidAtOrigin) return true;
  Vector6d q;
  const Containment result = ContainNearOrigin(s, &q);
  if (result == Containment::kUndecided) ++s->stats.undecided;
  return result == Containment::kInside;
}

double LargestFriction(const Grasp& grasp) {
  double mu_max = 0.0;
  for (const Contact& c : grasp.contacts()) mu_max = std::max(mu_max, c.mu);
  return mu_max;
}

}  // namespace

void ValidateForceClosureOptions(const ForceClosureOptions& options) {
  if (options.cone_edges != 0 &&
      (options.cone_edges < 3 || options.cone_edges > kMaxConeEdges)) {
    std::ostringstream out;
    out << "cone_edges " << options.cone_edges
        << " must be 0 (exact cones) or between 3 and " << kMaxConeEdges;
    throw std::invalid_argument(out.str());
  }
  const double length = options.characteristic_length;
  if (!std::isfinite(length) ||
      (length > 0.0 && (length < kMinCharacteristicLength || length > kMaxCharacteristicLength))) {
    std::ostringstream out;
    out << "characteristic_length " << length << " m is not finite and within "
        << kMinCharacteristicLength << " to " << kMaxCharacteristicLength << " m (or <= 0 for automatic)";
    throw std::invalid_argument(out.str());
  }
}

ForceClosureSolver::ForceClosureSolver(const ForceClosureOptions& options)
    : options_(options) {
  ValidateForceClosureOptions(options_);
  scratch_ = std::make_unique<internal::ForceClosureScratch>();
}

void ForceClosureSolver::set_options(const ForceClosureOptions& options) {
  ValidateForceClosureOptions(options);
  options_ = options;
}

ForceClosureSolver::~ForceClosureSolver() = default;
ForceClosureSolver::ForceClosureSolver(ForceClosureSolver&&) noexcept = default;
ForceClosureSolver& ForceClosureSolver::operator=(ForceClosureSolver&&) noexcept = default;

const ForceClosureStats& ForceClosureSolver::stats() const { return scratch_->stats; }
void ForceClosureSolver::ResetStats() { scratch_->stats = ForceClosureStats{}; }

bool ForceClosureSolver::CalcForceClosure(const Grasp& grasp) {
  internal::ForceClosureScratch* s = scratch_.get();
  const double length =
      internal::CalcCharacteristicLength(grasp, options_.characteristic_length);
  internal::BuildWrenchSpace(grasp, options_.cone_edges, length, 0.0, &s->ws);
  return DecideForceClosure(s);
}

double ForceClosureSolver::CalcMinFriction(const Grasp& grasp) {
  if (!CalcForceClosure(grasp)) return std::numeric_limits<double>::quiet_NaN();
  internal::ForceClosureScratch* s = scratch_.get();
  const double length =
      internal::CalcCharacteristicLength(grasp, options_.characteristic_length);
  const auto closes_at = [&](double mu) {
    internal::BuildWrenchSpace(grasp, options_.cone_edges, length, mu, &s->ws);
    return DecideForceClosure(s);
  };
  // Bisection on log(mu): hi always closes, lo never does.
  double hi = LargestFriction(grasp);
  double lo = kMinFrictionFloor * hi;
  if (closes_at(lo)) return lo;
  // Closed at own friction implies closed at the common largest mu (monotone),
  // save for the margin; keep hi verified.
  if (!closes_at(hi)) return hi;
  while (hi > lo * (1.0 + kMinFrictionRelPrecision)) {
    const double mid = std::sqrt(lo * hi);
    if (closes_at(mid)) {
      hi = mid;
    } else {
      lo = mid;
    }
  }
  return hi;
}

double ForceClosureSolver::CalcEpsilon(const Grasp& grasp) {
  double upper = 0.0;
  return CalcEpsilonBounds(grasp, &upper);
}

GraspQuality ForceClosureSolver::CalcQuality(const Grasp& grasp) {
  GraspQuality quality;
  quality.epsilon = CalcEpsilonBounds(grasp, &quality.epsilon_upper);
  quality.min_mu = quality.epsilon > 0.0 || CalcForceClosure(grasp)
                       ? CalcMinFriction(grasp)
                       : std::numeric_limits<double>::quiet_NaN();
  return quality;
}

double ForceClosureSolver::CalcEpsilonUnlessBelow(const Grasp& grasp, double threshold,
                                                  bool* below, bool* closed) {
  double upper = 0.0;
  const double lower = CalcEpsilonBounds(grasp, &upper, threshold, below, closed);
  return *below ? upper : lower;
}

double ForceClosureSolver::CalcEpsilonBounds(const Grasp& grasp, double* upper, double stop_below,
                                             bool* below, bool* closed) {
  *upper = 0.0;
  if (below != nullptr) *below = false;
  internal::ForceClosureScratch* s = scratch_.get();
  const bool is_closed = CalcForceClosure(grasp);
  if (closed != nullptr) *closed = is_closed;
  if (!is_closed) return 0.0;
  ++s->stats.epsilons;
  // The expanding polytope starts from a 6-simplex of points of W around a point
  // near the origin. Not the origin itself: many 6-point sets of primitive
  // wrenches span hyperplanes through the origin, so a simplex found for the
  // origin often has it on a facet. The verdict's simplex serves (rerun here: the
  // centroid shortcut may have skipped it).
  Vector6d q;
  if (ContainNearOrigin(s, &q) != Containment::kInside) {
    ++s->stats.epsilon_capped;
    return 0.0;
  }
  std::array<Vector6d, 7> simplex;
  // (After an escape the simplex is around a point near q: gjk.target.)
  for (std::size_t i = 0; i < 7; ++i) simplex[i] = s->gjk.y[i] + s->gjk.target;
  const double rel_tol =
      options_.cone_edges == 0 ? kEpsilonRelTolExact : kEpsilonRelTolLinearised;
  internal::EpaResult epa =
      internal::CalcEpaDepth(s->ws, simplex, rel_tol, &s->epa, internal::kMaxEpaIterations, stop_below);
  if (!epa.converged && !epa.below) {
    // Stopped on degeneracy or capacity: once more with a coarser visibility
    // tolerance, which near-degenerate (symmetric) grasps need; the better
    // bracket is kept.
    const internal::EpaResult retry = internal::CalcEpaDepth(
        s->ws, simplex, rel_tol, &s->epa, internal::kMaxEpaIterations, stop_below, kEpaRetryTolerance);
    if (retry.converged || retry.below) {
      epa = retry;
    } else {  // both stopped: the tighter of each bound
      epa.lower = std::max(epa.lower, retry.lower);
      epa.upper = std::min(epa.upper, retry.upper);
    }
  }
  if (epa.below) {
    *below = true;  // stopped on purpose: not capped
  } else if (!epa.converged) {
    ++s->stats.epsilon_capped;
  }
  *upper = epa.upper;
  return epa.lower;
}

}  // namespace grasp
