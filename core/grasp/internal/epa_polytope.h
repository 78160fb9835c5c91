#pragma once
// Ferrari-Canny epsilon as the depth of the origin in W: an expanding polytope
// (EPA) in R^6 driven by W's support function. The polytope's vertices are points
// of W and its boundary is a closed simplicial surface around the origin, so the
// smallest facet offset is a lower bound of the depth and the support value in
// that facet's normal an upper bound. Header-only; fixed capacity, no heap
// allocation after construction of the scratch.

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/LU>

#include "grasp/internal/gjk_containment.h"
#include "grasp/internal/wrench_space.h"

namespace grasp::internal {

struct EpaFacet {
  std::array<std::uint16_t, 6> v;  // vertex indices, increasing
  Vector6d normal;                 // outward unit normal
  double offset;                   // normal.x = offset on the facet (> 0 once
                                   // the polytope contains the origin)
};

/// Preallocated storage (allocated once, when the solver is built).
struct EpaScratch {
  static constexpr int kMaxVertices = 512;
  static constexpr int kMaxFacets = 8192;
  std::vector<Vector6d> vertices = std::vector<Vector6d>(kMaxVertices);
  std::vector<EpaFacet> facets = std::vector<EpaFacet>(kMaxFacets);
  std::vector<std::uint64_t> ridges = std::vector<std::uint64_t>(6 * kMaxFacets);
  std::vector<std::uint8_t> visible = std::vector<std::uint8_t>(kMaxFacets);
  Vector6d z{Vector6d::Zero()};  // interior point the facets are fitted around
  int vertex_count{0};
  int facet_count{0};
  int iterations{0};  // of the last run
};

struct EpaResult {
  double lower{0.0};
  double upper{std::numeric_limits<double>::infinity()};
  bool converged{false};  // false: capacity, iteration cap or degeneracy
};

namespace epa_detail {

constexpr int kRidgeBits = 9;  // vertex indices < 512
static_assert((1 << kRidgeBits) >= EpaScratch::kMaxVertices);

inline std::uint64_t RidgeKey(const EpaFacet& f, int omit) {
  std::uint64_t key = 0;
  for (int j = 0; j < 6; ++j) {
    if (j == omit) continue;
    key = (key << kRidgeBits) | f.v[static_cast<std::size_t>(j)];
  }
  return key;
}

// Plane through the facet's 6 vertices, found relative to the interior point z
// (solve (v_j - z).m = 1; z is strictly inside the polytope, so the plane misses
// it), with the offset then measured from the origin. False when degenerate.
inline bool FitPlane(const EpaScratch& e, EpaFacet* f) {
  Matrix6d v;
  for (int j = 0; j < 6; ++j) {
    v.row(j) = (e.vertices[f->v[static_cast<std::size_t>(j)]] - e.z).transpose();
  }
  const Eigen::PartialPivLU<Matrix6d> lu(v);
  const Vector6d m = lu.solve(Vector6d::Ones());
  const double norm = m.norm();
  if (!std::isfinite(norm) || !(norm > 0.0)) return false;
  f->normal = m / norm;
  const double offset_z = 1.0 / norm;
  // Accept only planes that really pass through the vertices (the solve of a
  // near-singular matrix returns garbage rather than failing).
  const double scale = v.rowwise().norm().maxCoeff();
  const double residual =
      (v * f->normal - Vector6d::Constant(offset_z)).cwiseAbs().maxCoeff();
  if (!(residual <= 1e-9 * scale)) return false;
  f->offset = offset_z + f->normal.dot(e.z);
  return true;
}

}  // namespace epa_detail

/// Depth of the origin in W (W must contain the origin in its interior), starting
/// from the 6-simplex of 7 affinely independent points of W `simplex` (it need not
/// contain the origin: the first expansions then pull the polytope over it). Stops
/// when (upper - lower) <= rel_tol * lower.
inline EpaResult CalcEpaDepth(const WrenchSpace& ws, const std::array<Vector6d, 7>& simplex,
                              double rel_tol, EpaScratch* e, int max_iterations = 4000) {
  EpaResult result;
  e->vertex_count = 7;
  e->z.setZero();
  for (int i = 0; i < 7; ++i) {
    e->vertices[static_cast<std::size_t>(i)] = simplex[static_cast<std::size_t>(i)];
    e->z += simplex[static_cast<std::size_t>(i)] / 7.0;
  }
  e->facet_count = 0;
  for (int omit = 0; omit < 7; ++omit) {
    EpaFacet& f = e->facets[static_cast<std::size_t>(e->facet_count)];
    int j = 0;
    for (int i = 0; i < 7; ++i) {
      if (i != omit) f.v[static_cast<std::size_t>(j++)] = static_cast<std::uint16_t>(i);
    }
    if (!epa_detail::FitPlane(*e, &f)) return result;  // flat simplex
    ++e->facet_count;
  }
  Vector6d s;
  double best_upper = std::numeric_limits<double>::infinity();
  for (int iter = 0; iter < max_iterations; ++iter) {
    e->iterations = iter + 1;
    int closest = 0;
    for (int i = 1; i < e->facet_count; ++i) {
      if (e->facets[static_cast<std::size_t>(i)].offset <
          e->facets[static_cast<std::size_t>(closest)].offset) {
        closest = i;
      }
    }
    const EpaFacet& cf = e->facets[static_cast<std::size_t>(closest)];
    const double d = cf.offset;
    const double h = CalcSupport(ws, cf.normal, &s);
    best_upper = std::min(best_upper, h);
    // Until the polytope covers the origin its closest "facet" may lie behind it.
    result.lower = std::max(d, 0.0);
    result.upper = best_upper;
    if (d > 0.0 && best_upper - d <= rel_tol * d) {
      result.converged = true;
      return result;
    }
    if (e->vertex_count == EpaScratch::kMaxVertices) return result;
    const int new_index = e->vertex_count;
    e->vertices[static_cast<std::size_t>(new_index)] = s;
    ++e->vertex_count;
    // Facets that see s; the closest one does (h > d).
    const double visible_tol = 1e-12 * std::abs(h);
    int ridge_count = 0;
    for (int i = 0; i < e->facet_count; ++i) {
      const EpaFacet& f = e->facets[static_cast<std::size_t>(i)];
      const bool sees = i == closest || f.normal.dot(s) - f.offset > visible_tol;
      e->visible[static_cast<std::size_t>(i)] = sees ? 1 : 0;
      if (sees) {
        for (int omit = 0; omit < 6; ++omit) {
          e->ridges[static_cast<std::size_t>(ridge_count++)] = epa_detail::RidgeKey(f, omit);
        }
      }
    }
    // Horizon ridges are shared by one visible facet only.
    std::sort(e->ridges.begin(), e->ridges.begin() + ridge_count);
    // Remove visible facets (compacting in place).
    int kept = 0;
    for (int i = 0; i < e->facet_count; ++i) {
      if (!e->visible[static_cast<std::size_t>(i)]) {
        e->facets[static_cast<std::size_t>(kept++)] = e->facets[static_cast<std::size_t>(i)];
      }
    }
    e->facet_count = kept;
    for (int r = 0; r < ridge_count;) {
      int next = r + 1;
      while (next < ridge_count && e->ridges[static_cast<std::size_t>(next)] ==
                                       e->ridges[static_cast<std::size_t>(r)]) {
        ++next;
      }
      if (next - r == 1) {
        if (e->facet_count == EpaScratch::kMaxFacets) return result;
        EpaFacet& f = e->facets[static_cast<std::size_t>(e->facet_count)];
        std::uint64_t key = e->ridges[static_cast<std::size_t>(r)];
        for (int j = 4; j >= 0; --j) {
          f.v[static_cast<std::size_t>(j)] =
              static_cast<std::uint16_t>(key & ((1u << epa_detail::kRidgeBits) - 1));
          key >>= epa_detail::kRidgeBits;
        }
        f.v[5] = static_cast<std::uint16_t>(new_index);
        // A degenerate new facet breaks the surface: stop with the bound so far.
        if (!epa_detail::FitPlane(*e, &f)) return result;
        ++e->facet_count;
      }
      r = next;
    }
  }
  return result;
}

}  // namespace grasp::internal
