#pragma once
// Does a point q lie in W (the hull of a grasp's unit primitive wrenches)?
// Wolfe's minimum-norm-point iteration (a GJK in R^6) on W - q, driven by the
// support function. Header-only, no heap allocation.

#include <array>
#include <cmath>

#include "grasp/internal/wrench_space.h"

namespace grasp::internal {

enum class Containment {
  kInside,     // a full 6-simplex of points of W contains q (all weights > 0)
  kOutside,    // a hyperplane strictly separates q from W (certificate)
  kUndecided,  // iteration cap or no progress: q is (numerically) on W's boundary
};

/// Corral of at most 7 points of W - q, their weights, and the small
/// least-squares workspace. Reused across calls.
struct GjkScratch {
  static constexpr int kMaxPoints = 7;
  std::array<Vector6d, kMaxPoints> y;    // corral points, shifted by -target
  // The support direction behind each corral point, so that a next call on a
  // nearby W (min_mu's bisection) can start from the same directions.
  std::array<Vector6d, kMaxPoints> direction;
  Vector6d target{Vector6d::Zero()};      // q of the last call
  std::array<double, kMaxPoints> lambda;  // weights of the current point x
  std::array<double, kMaxPoints> alpha;   // affine minimiser's weights
  int size{0};
  int iterations{0};  // major iterations of the last call
  // Set on kUndecided when q lies (numerically) in the relative interior of the
  // corral's lower-dimensional simplex, so that Wolfe's iteration has no direction
  // to follow: a unit vector orthogonal to the corral's span. Moving q slightly
  // along +-escape leaves the structured hyperplane of primitive wrenches it fell in.
  bool has_escape{false};
  Vector6d escape{Vector6d::Zero()};
  // Set on kUndecided when the iteration stalled with q within rounding
  // (1e-12 of the points' scale) of the corral's convex hull: q is then in W,
  // though no full simplex around it was found.
  bool in_hull{false};
  // Gram-Schmidt factors of the differences y_j - y_0; the first `factored`
  // columns are current (appending a point keeps them, removing one may not).
  std::array<Vector6d, kMaxPoints - 1> q_cols;
  double r[kMaxPoints - 1][kMaxPoints - 1];
  int factored{0};
};

namespace gjk_detail {

// Affine minimum-norm point of the corral: weights alpha (sum 1) minimising
// |sum alpha_j y_j|, written to g->alpha, the point to *z. False when the corral is
// numerically affinely dependent.
inline bool SolveAffineMinNorm(GjkScratch* g, Vector6d* z) {
  const int m = g->size;
  const Vector6d& y0 = g->y[0];
  if (m == 1) {
    g->alpha[0] = 1.0;
    *z = y0;
    return true;
  }
  // Factor D = [y_1 - y_0, ..., y_{m-1} - y_0] = Q R (Gram-Schmidt, twice for
  // stability), continuing from the columns still current.
  for (int j = g->factored; j < m - 1; ++j) {
    Vector6d d = g->y[static_cast<std::size_t>(j + 1)] - y0;
    const double d_norm = d.norm();
    for (int pass = 0; pass < 2; ++pass) {
      for (int i = 0; i < j; ++i) {
        const double proj = g->q_cols[static_cast<std::size_t>(i)].dot(d);
        if (pass == 0) {
          g->r[i][j] = proj;
        } else {
          g->r[i][j] += proj;
        }
        d -= proj * g->q_cols[static_cast<std::size_t>(i)];
      }
    }
    const double rjj = d.norm();
    // A direction this short relative to its edge is lost in rounding.
    if (!(rjj > 1e-10 * d_norm) || !(d_norm > 0.0)) {
      g->factored = j;
      return false;
    }
    g->r[j][j] = rjj;
    g->q_cols[static_cast<std::size_t>(j)] = d / rjj;
  }
  g->factored = m - 1;
  // a = -R^{-1} Q^T y0
  double a[GjkScratch::kMaxPoints - 1];
  for (int i = m - 2; i >= 0; --i) {
    double t = -g->q_cols[static_cast<std::size_t>(i)].dot(y0);
    for (int j = i + 1; j < m - 1; ++j) t -= g->r[i][j] * a[j];
    a[i] = t / g->r[i][i];
  }
  double sum = 0.0;
  Vector6d point = y0;
  for (int j = 0; j < m - 1; ++j) {
    g->alpha[static_cast<std::size_t>(j + 1)] = a[j];
    sum += a[j];
    point += a[j] * (g->y[static_cast<std::size_t>(j + 1)] - y0);
  }
  g->alpha[0] = 1.0 - sum;
  *z = point;
  return true;
}

// A unit vector orthogonal to the span of the corral (whose affine hull contains
// the shifted q = 0): the basis vector with the largest component off the span.
inline bool FindEscape(GjkScratch* g) {
  std::array<Vector6d, GjkScratch::kMaxPoints> basis;
  int rank = 0;
  double scale = 0.0;
  for (int i = 0; i < g->size; ++i) scale = std::max(scale, g->y[static_cast<std::size_t>(i)].norm());
  for (int i = 0; i < g->size; ++i) {
    Vector6d v = g->y[static_cast<std::size_t>(i)];
    for (int pass = 0; pass < 2; ++pass) {
      for (int j = 0; j < rank; ++j) v -= basis[static_cast<std::size_t>(j)].dot(v) * basis[static_cast<std::size_t>(j)];
    }
    const double norm = v.norm();
    if (norm > 1e-9 * scale) basis[static_cast<std::size_t>(rank++)] = v / norm;
  }
  if (rank >= 6) return false;
  double best = 0.0;
  for (int k = 0; k < 6; ++k) {
    Vector6d v = Vector6d::Unit(k);
    for (int pass = 0; pass < 2; ++pass) {
      for (int j = 0; j < rank; ++j) v -= basis[static_cast<std::size_t>(j)].dot(v) * basis[static_cast<std::size_t>(j)];
    }
    const double norm = v.norm();
    if (norm > best) {
      best = norm;
      g->escape = v / norm;
    }
  }
  return best > 0.0;
}

inline void RemovePoint(GjkScratch* g, int i) {
  const int last = g->size - 1;
  const std::size_t ii = static_cast<std::size_t>(i);
  const std::size_t ll = static_cast<std::size_t>(last);
  g->y[ii] = g->y[ll];
  g->direction[ii] = g->direction[ll];
  g->lambda[ii] = g->lambda[ll];
  g->alpha[ii] = g->alpha[ll];
  g->size = last;
  // Column j holds y_{j+1} - y_0: those from point i on changed (all if y_0 did).
  g->factored = std::min(g->factored, std::max(i - 1, 0));
}

// Wolfe's iteration from the corral g->y[0..size) with convex weights g->lambda.
// With minor_first the first major step is skipped: the corral is a seed whose
// weights need not be its minimum-norm point's yet.
inline Containment Iterate(const WrenchSpace& ws, const Vector6d& q, int max_iterations, bool minor_first,
                           GjkScratch* g) {
  Vector6d x = Vector6d::Zero();
  for (int i = 0; i < g->size; ++i) x += g->lambda[static_cast<std::size_t>(i)] * g->y[static_cast<std::size_t>(i)];
  Vector6d s;
  for (int iter = 0; iter < max_iterations; ++iter) {
    g->iterations = iter + 1;
    if (!(minor_first && iter == 0)) {
      const double xx = x.squaredNorm();
      CalcSupport(ws, -x, &s);
      const Vector6d y_new = s - q;
      const double xy = x.dot(y_new);
      // min over W - q of x.y is positive: the hyperplane x.y = 0 separates.
      if (xy > 0.0) return Containment::kOutside;
      // No progress possible: x is (numerically) the closest point yet x.y_new <= 0,
      // so q is within rounding of W's boundary.
      if (xx - xy <= 1e-15 * (xx + y_new.squaredNorm()) || xx == 0.0) {
        g->in_hull = xx <= 1e-24 * y_new.squaredNorm();
        if (g->size < GjkScratch::kMaxPoints && g->in_hull) g->has_escape = FindEscape(g);
        return Containment::kUndecided;
      }
      if (g->size == GjkScratch::kMaxPoints) return Containment::kUndecided;  // not reached
      const std::size_t m = static_cast<std::size_t>(g->size);
      g->y[m] = y_new;
      g->direction[m] = -x;
      g->lambda[m] = 0.0;
      g->size += 1;
    }
    // Minor cycle: move to the affine minimiser, dropping points that would get
    // a non-positive weight.
    for (;;) {
      Vector6d z;
      if (!SolveAffineMinNorm(g, &z)) return Containment::kUndecided;
      bool all_positive = true;
      for (int i = 0; i < g->size; ++i) {
        if (!(g->alpha[static_cast<std::size_t>(i)] > 0.0)) all_positive = false;
      }
      if (all_positive) {
        for (int i = 0; i < g->size; ++i) {
          g->lambda[static_cast<std::size_t>(i)] = g->alpha[static_cast<std::size_t>(i)];
        }
        x = z;
        if (g->size == GjkScratch::kMaxPoints) return Containment::kInside;
        break;
      }
      // Largest step from x towards z keeping all weights >= 0.
      double theta = 1.0;
      int blocking = -1;
      for (int i = 0; i < g->size; ++i) {
        const double al = g->alpha[static_cast<std::size_t>(i)];
        const double la = g->lambda[static_cast<std::size_t>(i)];
        if (!(al > 0.0)) {
          const double denom = la - al;
          const double t = denom > 0.0 ? la / denom : 0.0;
          if (blocking < 0 || t < theta) {
            theta = t;
            blocking = i;
          }
        }
      }
      x.setZero();
      for (int i = 0; i < g->size; ++i) {
        const std::size_t ii = static_cast<std::size_t>(i);
        g->lambda[ii] = theta * g->alpha[ii] + (1.0 - theta) * g->lambda[ii];
      }
      g->lambda[static_cast<std::size_t>(blocking)] = 0.0;
      for (int i = g->size - 1; i >= 0; --i) {
        if (!(g->lambda[static_cast<std::size_t>(i)] > 0.0)) RemovePoint(g, i);
      }
      // Renormalise against drift and recompute x from the kept points.
      double sum = 0.0;
      for (int i = 0; i < g->size; ++i) sum += g->lambda[static_cast<std::size_t>(i)];
      for (int i = 0; i < g->size; ++i) {
        const std::size_t ii = static_cast<std::size_t>(i);
        g->lambda[ii] /= sum;
        x += g->lambda[ii] * g->y[ii];
      }
    }
  }
  return Containment::kUndecided;
}

}  // namespace gjk_detail

/// Decides q in W. `start` must be a point of W (e.g. the primitive centroid).
/// On kInside, g->y[0..6] + q (q is kept in g->target) are 7 points of W whose
/// simplex contains q with weights g->lambda (all > 0).
inline Containment CalcContainment(const WrenchSpace& ws, const Vector6d& q,
                                   const Vector6d& start, const Vector6d& start_direction,
                                   int max_iterations, GjkScratch* g) {
  g->size = 1;
  g->factored = 0;
  g->target = q;
  g->has_escape = false;
  g->in_hull = false;
  g->y[0] = start - q;
  g->direction[0] = start_direction;
  g->lambda[0] = 1.0;
  return gjk_detail::Iterate(ws, q, max_iterations, /*minor_first=*/false, g);
}

/// As CalcContainment, but starting from the support points of W in the
/// directions of the last call's corral, with its weights: on a W near the last
/// one (the same grasp at a nearby friction) q is then decided in a few steps.
/// Precondition: a previous call on this scratch. Any start gives a
/// certificate-backed kInside or kOutside; kUndecided may come where a cold
/// start would decide, so callers then rerun CalcContainment.
inline Containment CalcContainmentFromLast(const WrenchSpace& ws, const Vector6d& q, int max_iterations,
                                           GjkScratch* g) {
  g->factored = 0;
  g->target = q;
  g->has_escape = false;
  g->in_hull = false;
  Vector6d s;
  for (int i = 0; i < g->size; ++i) {
    const std::size_t ii = static_cast<std::size_t>(i);
    CalcSupport(ws, g->direction[ii], &s);
    g->y[ii] = s - q;
    if (!(g->lambda[ii] > 0.0)) g->lambda[ii] = 0.0;
  }
  // Directions that now share a support point (or nearly: a 6-point corral on
  // a face of W) leave the corral affinely dependent, which Wolfe's minor cycle
  // cannot start from: drop each point the factoring finds dependent.
  Vector6d z;
  while (g->size > 1 && !gjk_detail::SolveAffineMinNorm(g, &z)) gjk_detail::RemovePoint(g, g->factored + 1);
  double sum = 0.0;
  for (int i = 0; i < g->size; ++i) sum += g->lambda[static_cast<std::size_t>(i)];
  for (int i = 0; i < g->size; ++i) {
    const std::size_t ii = static_cast<std::size_t>(i);
    g->lambda[ii] = sum > 0.0 ? g->lambda[ii] / sum : 1.0 / g->size;
  }
  return gjk_detail::Iterate(ws, q, max_iterations, /*minor_first=*/true, g);
}

}  // namespace grasp::internal
