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
  // min_mu's bisection decides one grasp at nearby frictions: each verdict's
  // containment test then starts from the last one's support directions (see
  // CalcContainmentFromLast). Off elsewhere, so that a verdict never depends on
  // what the solver decided before.
  bool warm_start{false};
  bool warm_seeded{false};  // a containment test of this bisection has run
};

}  // namespace internal

// The wrench space's edge tables hold every cone model the options accept.
static_assert(internal::kMaxWrenchConeEdges >= kMaxConeEdges);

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
// *in_hull (if not null) is set when q itself was found in the convex hull of
// points of W without a full simplex around it (GjkScratch::in_hull).
Containment ContainWithEscape(internal::ForceClosureScratch* s, const Vector6d& q,
                              const Vector6d& c, int depth, bool* in_hull = nullptr) {
  Containment result = Containment::kUndecided;
  if (depth == 0 && s->warm_start && s->warm_seeded) {
    result = internal::CalcContainmentFromLast(s->ws, q, kMaxVerdictIterations, &s->gjk);
  }
  if (result == Containment::kUndecided) {
    Vector6d start;
    const Vector6d direction = q - c;
    internal::CalcSupport(s->ws, direction, &start);
    result = internal::CalcContainment(s->ws, q, start, direction, kMaxVerdictIterations, &s->gjk);
  }
  if (depth == 0) s->warm_seeded = s->warm_start;
  if (in_hull != nullptr) *in_hull = result == Containment::kUndecided && s->gjk.in_hull;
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

// *in_hull (if not null) as ContainWithEscape's for the q returned.
Containment ContainNearOrigin(internal::ForceClosureScratch* s, Vector6d* q, bool* in_hull = nullptr) {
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
    Containment around = ContainWithEscape(s, *q, c, 0, in_hull);
    const Vector6d generic = Vector6d(1.0, 0.618, 0.382, 0.236, 0.146, 0.09).normalized();
    for (const double scale : {1e-6, 1e-3}) {
      if (around == Containment::kInside) break;
      *q = scale * generic;
      around = ContainWithEscape(s, *q, c, 0, in_hull);
    }
    return around;
  }
  // q stays on the ray from c through the origin, but never nearer the origin
  // than kVerdictMargin * kMarginFloor: symmetric grasps (antipodal pairs) have
  // c ~ 1e-9, and q = -kVerdictMargin * c would sit at rounding level, where the
  // iteration stalls and answers "no" for grasps deep in closure.
  *q = -(kVerdictMargin * std::max(c_norm, kMarginFloor) / c_norm) * c;
  return ContainWithEscape(s, *q, c, 0, in_hull);
}

// Seven affinely independent points of W (a full-dimensional W has them among
// its support points in +-e_i and a few generic directions), for an epsilon
// search whose verdict found q in W without a simplex around it.
bool BuildSimplex(const internal::WrenchSpace& ws, std::array<Vector6d, 7>* simplex) {
  std::array<Vector6d, 6> basis;  // orthonormal, of the differences to the first point
  int points = 0;
  Vector6d candidate;
  const auto consider = [&](const Vector6d& direction) {
    if (points == 7) return;
    internal::CalcSupport(ws, direction, &candidate);
    if (points == 0) {
      (*simplex)[0] = candidate;
      points = 1;
      return;
    }
    Vector6d d = candidate - (*simplex)[0];
    const double length = d.norm();
    for (int pass = 0; pass < 2; ++pass) {
      for (int j = 0; j < points - 1; ++j) d -= basis[static_cast<std::size_t>(j)].dot(d) * basis[static_cast<std::size_t>(j)];
    }
    const double off = d.norm();
    if (!(off > 1e-6 * length) || !(off > 1e-12)) return;
    basis[static_cast<std::size_t>(points - 1)] = d / off;
    (*simplex)[static_cast<std::size_t>(points++)] = candidate;
  };
  for (int i = 0; i < 6 && points < 7; ++i) {
    consider(Vector6d::Unit(i));
    consider(-Vector6d::Unit(i));
  }
  // Directions off the axes, should the axes' support points be degenerate.
  for (int k = 1; k <= 12 && points < 7; ++k) {
    Vector6d generic;
    for (int i = 0; i < 6; ++i) generic[i] = std::sin(1.7 * k * (i + 1) + 0.3 * k);
    consider(generic);
  }
  return points == 7;
}

// The verdict on an already built wrench space.
bool DecideForceClosure(internal::ForceClosureScratch* s) {
  ++s->stats.verdicts;
  if (!(internal::CalcRankRatio(s->ws) > kRankTolerance)) return false;
  const Vector6d c = internal::CalcPrimitiveCentroid(s->ws);
  // The origin is the centroid, interior since W is full-dimensional.
  if (c.norm() <= kCentroidAtOrigin) return true;
  Vector6d q;
  bool in_hull = false;
  const Containment result = ContainNearOrigin(s, &q, &in_hull);
  // q in the hull of points of W is q in W, which is what the verdict asks (see
  // force_closure.h): c is interior, so the origin, strictly between c and q, is.
  // The iteration stalls so near the origin when symmetric grasps (antipodal
  // pairs) put q in the relative interior of a flat simplex of primitive
  // wrenches, escapes or not: such grasps deep in closure were answered "no".
  if (result == Containment::kUndecided && !in_hull) ++s->stats.undecided;
  return result == Containment::kInside || in_hull;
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
  double lo = MinFrictionFloor(hi);
  if (closes_at(lo)) return lo;
  // Closed at own friction implies closed at the common largest mu (monotone),
  // save for the margin; keep hi verified (unless every contact has it: then it
  // is the wrench space just decided).
  const bool common_mu = std::all_of(grasp.contacts().begin(), grasp.contacts().end(),
                                     [hi](const Contact& c) { return c.mu == hi; });
  if (!common_mu && !closes_at(hi)) return hi;
  // From here on every verdict is of this grasp at a friction near the last.
  struct WarmStart {
    internal::ForceClosureScratch* s;
    explicit WarmStart(internal::ForceClosureScratch* scratch) : s(scratch) {
      s->warm_start = true;
      s->warm_seeded = false;  // seeded by the bisection's first test only
    }
    ~WarmStart() { s->warm_start = s->warm_seeded = false; }
  } warm(s);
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
                                                  bool* below, bool* closed,
                                                  std::chrono::steady_clock::time_point stop_at,
                                                  bool* timed_out) {
  double upper = 0.0;
  const double lower = CalcEpsilonBounds(grasp, &upper, threshold, below, closed, stop_at, timed_out);
  return *below ? upper : lower;
}

double ForceClosureSolver::CalcEpsilonBounds(const Grasp& grasp, double* upper, double stop_below,
                                             bool* below, bool* closed,
                                             std::chrono::steady_clock::time_point stop_at, bool* timed_out) {
  *upper = 0.0;
  if (below != nullptr) *below = false;
  if (timed_out != nullptr) *timed_out = false;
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
  bool in_hull = false;
  std::array<Vector6d, 7> simplex;
  if (ContainNearOrigin(s, &q, &in_hull) == Containment::kInside) {
    // (After an escape the simplex is around a point near q: gjk.target.)
    for (std::size_t i = 0; i < 7; ++i) simplex[i] = s->gjk.y[i] + s->gjk.target;
  } else if (!in_hull || !BuildSimplex(s->ws, &simplex)) {
    ++s->stats.epsilon_capped;
    return 0.0;
  }
  // (With a simplex of support points the polytope need not cover the origin
  // at first: its first expansions pull it over.)
  const double rel_tol =
      options_.cone_edges == 0 ? kEpsilonRelTolExact : kEpsilonRelTolLinearised;
  internal::EpaResult epa = internal::CalcEpaDepth(s->ws, simplex, rel_tol, &s->epa, internal::kMaxEpaIterations,
                                                   stop_below, internal::kEpaVisibleTolerance, stop_at);
  if (!epa.converged && !epa.below && !epa.timed_out) {
    // Stopped on degeneracy or capacity: once more with a coarser visibility
    // tolerance, which near-degenerate (symmetric) grasps need; the better
    // bracket is kept.
    const internal::EpaResult retry = internal::CalcEpaDepth(
        s->ws, simplex, rel_tol, &s->epa, internal::kMaxEpaIterations, stop_below, kEpaRetryTolerance, stop_at);
    if (retry.converged || retry.below) {
      epa = retry;
    } else {  // both stopped: the tighter of each bound
      epa.lower = std::max(epa.lower, retry.lower);
      epa.upper = std::min(epa.upper, retry.upper);
      epa.timed_out = retry.timed_out;
    }
  }
  if (epa.timed_out) {
    ++s->stats.epsilon_timed_out;
    if (timed_out != nullptr) *timed_out = true;
    *upper = epa.upper;
    return epa.lower;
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
