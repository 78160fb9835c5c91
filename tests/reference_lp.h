#pragma once
// Test-only references for force closure with linearised friction cones, written
// independently of the solver's algorithms (they share only the wrench model and
// the tangent-basis convention that places the cone edges):
//  - ReferenceForceClosure(): a dense simplex LP (two phases, Bland's rule)
//    deciding whether the origin is interior to the convex hull of the edge
//    wrenches, plus a rank check;
//  - QhullEpsilon(): the Ferrari-Canny epsilon of those wrenches as the smallest
//    facet offset of their Qhull convex hull.
// Slow and allocating on purpose: clarity over speed.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SVD>

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

#include "grasp/contact.h"
#include "grasp/internal/wrench_space.h"

namespace grasp::testing {

using Wrench = Eigen::Matrix<double, 6, 1>;

/// Characteristic length as the solver defines it (see force_closure.h).
inline double ReferenceLength(const Grasp& grasp, double requested = 0.0) {
  if (requested > 0.0) return requested;
  double largest = 0.0;
  for (const Contact& c : grasp.contacts()) largest = std::max(largest, c.p_OC.norm());
  return largest > 0.0 ? largest : 1.0;
}

/// The unit edge wrenches (f_k, p x f_k / L) of every contact's inscribed
/// `edges`-sided pyramid, f_k = cos(t) n + sin(t) (cos(2 pi k/N) e1 + sin(2 pi k/N) e2),
/// t = atan(mu). `mu_override` > 0 replaces every contact's mu.
inline std::vector<Wrench> EdgeWrenches(const Grasp& grasp, int edges, double length,
                                        double mu_override = 0.0) {
  std::vector<Wrench> out;
  for (const Contact& c : grasp.contacts()) {
    Eigen::Vector3d e1, e2;
    internal::CalcTangentBasis(c.n_O, &e1, &e2);
    const double mu = mu_override > 0.0 ? mu_override : c.mu;
    const double t = std::atan(mu);
    for (int k = 0; k < edges; ++k) {
      const double phi = 2.0 * std::numbers::pi * k / edges;
      const Eigen::Vector3d f =
          std::cos(t) * c.n_O + std::sin(t) * (std::cos(phi) * e1 + std::sin(phi) * e2);
      Wrench w;
      w.head<3>() = f;
      w.tail<3>() = (c.p_OC / length).cross(f);
      out.push_back(w);
    }
  }
  return out;
}

/// max c.x s.t. A x = b, x >= 0, with b >= 0. Returns false if infeasible; the
/// feasible set here is bounded, so unboundedness does not arise (asserted).
inline bool SolveLp(std::vector<std::vector<double>> a, std::vector<double> b,
                    const std::vector<double>& c, double* optimum) {
  constexpr double kPivotTol = 1e-12;
  const int rows = static_cast<int>(a.size());
  const int n = static_cast<int>(c.size());
  const int cols = n + rows;  // structural + artificial
  // Tableau rows: constraints; basis[r] = column basic in row r.
  std::vector<std::vector<double>> t(static_cast<std::size_t>(rows),
                                     std::vector<double>(static_cast<std::size_t>(cols + 1)));
  std::vector<int> basis(static_cast<std::size_t>(rows));
  for (int r = 0; r < rows; ++r) {
    for (int j = 0; j < n; ++j) t[r][j] = a[r][j];
    t[r][n + r] = 1.0;
    t[r][cols] = b[r];
    basis[r] = n + r;
  }
  const auto pivot = [&](int pr, int pc) {
    const double p = t[pr][pc];
    for (double& v : t[pr]) v /= p;
    for (int r = 0; r < rows; ++r) {
      if (r == pr) continue;
      const double f = t[r][pc];
      if (f == 0.0) continue;
      for (int j = 0; j <= cols; ++j) t[r][j] -= f * t[pr][j];
    }
    basis[pr] = pc;
  };
  // Runs the simplex maximising `cost` over the columns allowed; Bland's rule.
  const auto run = [&](const std::vector<double>& cost, int allowed_cols) {
    for (int guard = 0; guard < 100000; ++guard) {
      int enter = -1;
      for (int j = 0; j < allowed_cols; ++j) {
        double reduced = cost[j];
        for (int r = 0; r < rows; ++r) reduced -= cost[basis[r]] * t[r][j];
        if (reduced > 1e-12) {
          enter = j;
          break;
        }
      }
      if (enter < 0) return;
      int leave = -1;
      double best = std::numeric_limits<double>::infinity();
      for (int r = 0; r < rows; ++r) {
        if (t[r][enter] > kPivotTol) {
          const double ratio = t[r][cols] / t[r][enter];
          if (ratio < best - 1e-15 ||
              (std::abs(ratio - best) <= 1e-15 && basis[r] < basis[leave])) {
            best = ratio;
            leave = r;
          }
        }
      }
      if (leave < 0) std::abort();  // unbounded: impossible for these LPs
      pivot(leave, enter);
    }
  };
  // Phase I: maximise -sum(artificials).
  std::vector<double> phase1(static_cast<std::size_t>(cols), 0.0);
  for (int r = 0; r < rows; ++r) phase1[n + r] = -1.0;
  run(phase1, cols);
  double infeasibility = 0.0;
  for (int r = 0; r < rows; ++r) {
    if (basis[r] >= n) infeasibility += t[r][cols];
  }
  if (infeasibility > 1e-9) return false;
  // Drive zero-level artificials out of the basis where possible.
  for (int r = 0; r < rows; ++r) {
    if (basis[r] < n) continue;
    for (int j = 0; j < n; ++j) {
      if (std::abs(t[r][j]) > 1e-9) {
        pivot(r, j);
        break;
      }
    }
  }
  std::vector<double> phase2(static_cast<std::size_t>(cols), 0.0);
  for (int j = 0; j < n; ++j) phase2[j] = c[j];
  run(phase2, n);
  double value = 0.0;
  for (int r = 0; r < rows; ++r) value += phase2[basis[r]] * t[r][cols];
  *optimum = value;
  return true;
}

/// Largest s such that the origin is a convex combination of `wrenches` with every
/// weight >= s (s > 0 iff the origin is in the relative interior of their hull);
/// -1 if the origin is not in the hull at all.
inline double ReferenceInteriorWeight(const std::vector<Wrench>& wrenches) {
  // Variables mu_j >= 0, s >= 0, lambda_j = mu_j + s.
  const int m = static_cast<int>(wrenches.size());
  Wrench sum = Wrench::Zero();
  for (const Wrench& w : wrenches) sum += w;
  std::vector<std::vector<double>> a(7, std::vector<double>(static_cast<std::size_t>(m + 1)));
  std::vector<double> b(7, 0.0);
  for (int r = 0; r < 6; ++r) {
    for (int j = 0; j < m; ++j) a[r][j] = wrenches[static_cast<std::size_t>(j)](r);
    a[r][m] = sum(r);
  }
  for (int j = 0; j < m; ++j) a[6][j] = 1.0;
  a[6][m] = m;
  b[6] = 1.0;
  std::vector<double> c(static_cast<std::size_t>(m + 1), 0.0);
  c[m] = 1.0;
  double s = 0.0;
  if (!SolveLp(a, b, c, &s)) return -1.0;
  return s;
}

/// Numerical rank of the wrenches (singular values above 1e-9 of the largest).
inline int WrenchRank(const std::vector<Wrench>& wrenches) {
  Eigen::MatrixXd m(6, static_cast<Eigen::Index>(wrenches.size()));
  for (std::size_t j = 0; j < wrenches.size(); ++j) m.col(static_cast<Eigen::Index>(j)) = wrenches[j];
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(m);
  const Eigen::VectorXd sv = svd.singularValues();
  int rank = 0;
  for (Eigen::Index i = 0; i < sv.size(); ++i) {
    if (sv(i) > 1e-9 * sv(0)) ++rank;
  }
  return rank;
}

/// Result of the LP reference: the verdict and the interior weight it rests on.
struct ReferenceVerdict {
  bool force_closure{false};
  double interior_weight{-1.0};
  int rank{0};
};

/// Origin interior to the hull of the edge wrenches: full rank and a strictly
/// positive combination (interior weight above `weight_tol`).
inline ReferenceVerdict ReferenceForceClosure(const Grasp& grasp, int edges,
                                              double requested_length = 0.0,
                                              double mu_override = 0.0,
                                              double weight_tol = 1e-10) {
  const std::vector<Wrench> w =
      EdgeWrenches(grasp, edges, ReferenceLength(grasp, requested_length), mu_override);
  ReferenceVerdict v;
  v.rank = WrenchRank(w);
  v.interior_weight = ReferenceInteriorWeight(w);
  v.force_closure = v.rank == 6 && v.interior_weight > weight_tol;
  return v;
}

/// Ferrari-Canny epsilon of a point set: the smallest distance from the origin to
/// a facet hyperplane of their convex hull, or 0 if the origin is not interior.
/// Returns NaN if Qhull fails (e.g. flat input).
inline double QhullEpsilon(const std::vector<Wrench>& wrenches) {
  std::vector<coordT> coords;
  for (const Wrench& w : wrenches) {
    for (int r = 0; r < 6; ++r) coords.push_back(w(r));
  }
  qhT qh_storage;
  qhT* qh = &qh_storage;
  qh_zero(qh, stderr);
  char flags[] = "qhull Qt";
  const int exit_code = qh_new_qhull(qh, 6, static_cast<int>(wrenches.size()), coords.data(),
                                     False, flags, nullptr, nullptr);
  double epsilon = std::numeric_limits<double>::quiet_NaN();
  if (exit_code == 0) {
    epsilon = std::numeric_limits<double>::infinity();
    facetT* facet;
    FORALLfacets {
      // Qhull's facets satisfy normal.x + offset <= 0 inside.
      epsilon = std::min(epsilon, -facet->offset);
    }
    epsilon = std::max(epsilon, 0.0);
  }
  qh_freeqhull(qh, !qh_ALL);
  int cur_long = 0, tot_long = 0;
  qh_memfreeshort(qh, &cur_long, &tot_long);
  return epsilon;
}

}  // namespace grasp::testing
