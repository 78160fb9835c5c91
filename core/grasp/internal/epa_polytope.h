#pragma once
// Ferrari-Canny epsilon as the depth of the origin in W: an expanding polytope
// (EPA) in R^6 driven by W's support function. The polytope's vertices are points
// of W and its boundary is a closed simplicial surface around an interior point z,
// so once it covers the origin the smallest facet offset is a lower bound of the
// depth, and the support value in any unit direction an upper bound.
// Header-only; fixed capacity, no heap allocation after the scratch is built.
//
// Facets keep their neighbours (across each of their 6 ridges), so the facets
// seen from a new vertex are found by a walk from the closest one, and the plane
// of each new facet, which contains a horizon ridge, is the member of the pencil
// of hyperplanes through that ridge (spanned by the planes of the two facets that
// met there) passing through the new vertex: no linear solve per facet.

#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <new>

#include <Eigen/LU>

#include "grasp/internal/wrench_space.h"

namespace grasp::internal {

// Plain data (no initialisers) so that the scratch's arrays are not touched
// until used; every field is set when a facet is allocated.
struct EpaFacet {
  std::array<std::uint16_t, 6> v;   // vertices, increasing; ridge j lacks v[j]
  std::array<std::int32_t, 6> adj;  // neighbour across ridge j
  Vector6d normal;                  // outward unit normal
  double offset;                    // normal.x = offset on the facet (> 0 once
                                    // the polytope covers the origin)
  std::uint32_t version;            // bumped when the slot is reused
  std::uint32_t seen;               // walk stamp
  bool alive;
  bool visible;
};

/// Preallocated storage, allocated once when the solver is built (the arrays are
/// left uninitialised: only slots in use are read).
struct EpaScratch {
  // Symmetric grasps (antipodal pairs at right angles, contacts on a box's face
  // centres) grow a polytope of many near-coplanar facets: with 16,384 facets
  // and a link table for horizons of 819 ridges, 40 % of such searches stopped
  // short, up to 1.4 % off; with these none did (of 300 each), at the same
  // speed. Only the slots in use are touched: the rest costs address space.
  static constexpr int kMaxVertices = 512;  // ridge keys pack 9-bit vertex ids
  static constexpr int kMaxFacets = 65536;
  static constexpr int kMaxHeap = 2 * kMaxFacets;
  static constexpr int kLinkBits = 18;
  struct HeapEntry {
    double offset;
    std::int32_t facet;
    std::uint32_t version;
  };
  struct Horizon {
    std::int32_t visible;  // visible facet
    std::int32_t ridge;    // index of the ridge in it
    std::int32_t hidden;   // facet across that ridge
  };
  // Open-addressing table pairing the new facets' ridges through the new vertex,
  // keyed by the ridge's other 4 vertices; entries of older rounds are stale by
  // their stamp, so the table is only cleared once.
  struct Link {
    std::uint64_t key;
    std::int32_t facet;
    std::int32_t ridge;
    std::uint32_t stamp;
  };
  // Entries are stale unless their stamp is this round's, so a table slot must
  // hold stamp 0 before its first use: only the prefix a round's mask reaches is
  // cleared, when it is first reached (a fresh solver clears 256 entries, not
  // 2^18: plans and evaluations that build solvers per call pay nothing more).
  void ClearLinksUpTo(std::uint32_t count) {
    for (; links_cleared < count; ++links_cleared) links[links_cleared].stamp = 0;
  }

  EpaScratch() {
    std::byte* next = block_.get();
    vertices = Carve<Vector6d>(&next, kMaxVertices);
    facets = Carve<EpaFacet>(&next, kMaxFacets);
    free_list = Carve<std::int32_t>(&next, kMaxFacets);
    heap = Carve<HeapEntry>(&next, kMaxHeap);
    stack = Carve<std::int32_t>(&next, kMaxFacets);
    visible_list = Carve<std::int32_t>(&next, kMaxFacets);
    horizon = Carve<Horizon>(&next, kMaxFacets);
    links = Carve<Link>(&next, 1 << kLinkBits);
  }
  EpaScratch(const EpaScratch&) = delete;
  EpaScratch& operator=(const EpaScratch&) = delete;

 private:
  // All arrays in one block, left uninitialised (only slots in use are read):
  // as eight blocks of these sizes, each its own mmap and munmap in glibc, a
  // solver took 10x longer to build and free (~250 us, not ~20 us).
  static constexpr std::size_t kAlign = 64;
  template <typename T>
  static constexpr std::size_t Bytes(int n) {
    return (static_cast<std::size_t>(n) * sizeof(T) + kAlign - 1) / kAlign * kAlign;
  }
  static std::size_t BlockBytes() {
    static_assert(alignof(EpaFacet) <= kAlign && alignof(Vector6d) <= kAlign);
    return Bytes<Vector6d>(kMaxVertices) + Bytes<EpaFacet>(kMaxFacets) + 3 * Bytes<std::int32_t>(kMaxFacets) +
           Bytes<HeapEntry>(kMaxHeap) + Bytes<Horizon>(kMaxFacets) + Bytes<Link>(1 << kLinkBits);
  }
  struct AlignedDelete {
    void operator()(std::byte* p) const { ::operator delete[](p, std::align_val_t{kAlign}); }
  };
  template <typename T>
  static T* Carve(std::byte** next, int n) {
    T* array = std::uninitialized_default_construct_n(reinterpret_cast<T*>(*next), static_cast<std::size_t>(n)) - n;
    *next += Bytes<T>(n);
    return array;
  }
  std::unique_ptr<std::byte[], AlignedDelete> block_{
      static_cast<std::byte*>(::operator new[](BlockBytes(), std::align_val_t{kAlign}))};

 public:
  Vector6d* vertices;
  EpaFacet* facets;
  std::int32_t* free_list;
  HeapEntry* heap;
  std::int32_t* stack;
  std::int32_t* visible_list;
  Horizon* horizon;
  Link* links;
  std::uint32_t links_cleared{0};  // entries [0, links_cleared) hold valid stamps
  Vector6d z{Vector6d::Zero()};  // interior point
  int vertex_count{0};
  int facet_slots{0};  // slots ever used
  int free_count{0};
  int heap_size{0};
  std::uint32_t stamp{0};
  int iterations{0};  // of the last run
};

struct EpaResult {
  double lower{0.0};
  double upper{std::numeric_limits<double>::infinity()};
  bool converged{false};  // false: capacity, iteration cap, degeneracy or below
  bool below{false};      // stopped early: upper < the caller's stop_below
  bool timed_out{false};  // stopped at the caller's stop_at
};

namespace epa_detail {

inline bool HeapLess(const EpaScratch::HeapEntry& a, const EpaScratch::HeapEntry& b) {
  return a.offset > b.offset;  // std heap algorithms keep the max on top
}

inline bool PushHeap(EpaScratch* e, int facet) {
  if (e->heap_size == EpaScratch::kMaxHeap) {
    // Drop stale entries.
    int kept = 0;
    for (int i = 0; i < e->heap_size; ++i) {
      const EpaScratch::HeapEntry& h = e->heap[static_cast<std::size_t>(i)];
      const EpaFacet& f = e->facets[static_cast<std::size_t>(h.facet)];
      if (f.alive && f.version == h.version) e->heap[static_cast<std::size_t>(kept++)] = h;
    }
    e->heap_size = kept;
    std::make_heap(e->heap, e->heap + kept, HeapLess);
    if (kept == EpaScratch::kMaxHeap) return false;
  }
  const EpaFacet& f = e->facets[static_cast<std::size_t>(facet)];
  e->heap[static_cast<std::size_t>(e->heap_size++)] = {f.offset, facet, f.version};
  std::push_heap(e->heap, e->heap + e->heap_size, HeapLess);
  return true;
}

// The closest live facet, or -1.
inline int PopClosest(EpaScratch* e) {
  while (e->heap_size > 0) {
    const EpaScratch::HeapEntry top = e->heap[0];
    const EpaFacet& f = e->facets[static_cast<std::size_t>(top.facet)];
    if (f.alive && f.version == top.version) return top.facet;
    std::pop_heap(e->heap, e->heap + e->heap_size, HeapLess);
    --e->heap_size;
  }
  return -1;
}

inline int AllocateFacet(EpaScratch* e) {
  int index;
  if (e->free_count > 0) {
    // Heap entries may still name this slot: a new version makes them stale.
    index = e->free_list[static_cast<std::size_t>(--e->free_count)];
    ++e->facets[static_cast<std::size_t>(index)].version;
  } else if (e->facet_slots < EpaScratch::kMaxFacets) {
    // Never used in this run, so no heap entry names it.
    index = e->facet_slots++;
    e->facets[static_cast<std::size_t>(index)].version = 0;
  } else {
    return -1;
  }
  EpaFacet& f = e->facets[static_cast<std::size_t>(index)];
  f.alive = true;
  f.visible = false;
  f.seen = 0;
  return index;
}

// Plane through the facet's 6 vertices by a linear solve around z (used for the
// first simplex only). False when degenerate.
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
  const double scale = v.rowwise().norm().maxCoeff();
  const double residual =
      (v * f->normal - Vector6d::Constant(offset_z)).cwiseAbs().maxCoeff();
  if (!(residual <= 1e-9 * scale)) return false;
  f->offset = offset_z + f->normal.dot(e.z);
  return true;
}

}  // namespace epa_detail

/// Default cap of iterations (far above what a relative tolerance of 1e-3 needs).
inline constexpr int kMaxEpaIterations = 4000;
/// A facet sees a new vertex when the vertex lies beyond its plane by more than
/// this times (|support value| + 1). Near-degenerate input (points within about
/// this of each other's facet planes: symmetric grasps perturbed by rounding)
/// can make the walk's decisions inconsistent and the horizon open; a caller
/// may then retry with a coarser tolerance (the polytope is then convex only to
/// within it, and so is the lower bound).
inline constexpr double kEpaVisibleTolerance = 1e-10;

/// Iterations between two looks at the clock (one iteration takes microseconds).
inline constexpr int kEpaClockPeriod = 8;

/// Depth of the origin in W (W must contain the origin in its interior), starting
/// from the 6-simplex of 7 affinely independent points of W `simplex` (it need not
/// contain the origin: the first expansions then pull the polytope over it). Stops
/// when (upper - lower) <= rel_tol * lower, or as soon as upper < stop_below (then
/// `below` is set: the caller only needed to know the depth is under it), or once
/// the steady clock passes stop_at (then `timed_out` is set; the bounds are those
/// reached).
inline EpaResult CalcEpaDepth(const WrenchSpace& ws, const std::array<Vector6d, 7>& simplex,
                              double rel_tol, EpaScratch* e, int max_iterations = kMaxEpaIterations,
                              double stop_below = -std::numeric_limits<double>::infinity(),
                              double visible_tolerance = kEpaVisibleTolerance,
                              std::chrono::steady_clock::time_point stop_at =
                                  std::chrono::steady_clock::time_point::max()) {
  using epa_detail::AllocateFacet;
  EpaResult result;
  e->vertex_count = 7;
  e->z.setZero();
  for (std::size_t i = 0; i < 7; ++i) {
    e->vertices[i] = simplex[i];
    e->z += simplex[i] / 7.0;
  }
  e->facet_slots = 0;
  e->free_count = 0;
  e->heap_size = 0;
  // Facet i omits vertex i; its ridge without vertex w is shared with facet w.
  for (int omit = 0; omit < 7; ++omit) {
    const int index = AllocateFacet(e);
    EpaFacet& f = e->facets[static_cast<std::size_t>(index)];
    int j = 0;
    for (int i = 0; i < 7; ++i) {
      if (i == omit) continue;
      f.v[static_cast<std::size_t>(j)] = static_cast<std::uint16_t>(i);
      f.adj[static_cast<std::size_t>(j)] = i;
      ++j;
    }
    if (!epa_detail::FitPlane(*e, &f)) return result;  // flat simplex
    epa_detail::PushHeap(e, index);
  }
  Vector6d s;
  double best_upper = std::numeric_limits<double>::infinity();
  bool skipped = false;  // a facet was left off the heap (see below)
  for (int iter = 0; iter < max_iterations; ++iter) {
    e->iterations = iter + 1;
    const int closest = epa_detail::PopClosest(e);
    if (closest < 0) {
      // Every live facet was left off the heap as beyond best_upper: only
      // rounding gets here (the closest offset is at most the depth), so the
      // bounds have met.
      if (skipped) {
        result.lower = best_upper;
        result.upper = best_upper;
        result.converged = true;
      }
      return result;
    }
    const EpaFacet& cf = e->facets[static_cast<std::size_t>(closest)];
    const double d = cf.offset;
    const double h = CalcSupport(ws, cf.normal, &s);
    best_upper = std::min(best_upper, h);
    // Until the polytope covers the origin its closest "facet" may lie behind it.
    result.lower = std::max(d, 0.0);
    result.upper = best_upper;
    if (best_upper < stop_below) {
      result.below = true;
      return result;
    }
    if (d > 0.0 && best_upper - d <= rel_tol * d) {
      // On a true facet of a polytope h = d up to rounding; keep lower <= upper.
      result.lower = std::min(d, best_upper);
      result.converged = true;
      return result;
    }
    if (e->vertex_count == EpaScratch::kMaxVertices) return result;
    if (iter % kEpaClockPeriod == kEpaClockPeriod - 1 &&
        stop_at != std::chrono::steady_clock::time_point::max() && std::chrono::steady_clock::now() >= stop_at) {
      result.timed_out = true;
      return result;
    }
    const int p = e->vertex_count;
    e->vertices[static_cast<std::size_t>(p)] = s;
    ++e->vertex_count;
    // Walk the facets seen from s, starting at the closest one (it sees s since
    // h > d), and collect the horizon.
    const double visible_tol = visible_tolerance * (std::abs(h) + 1.0);
    if (++e->stamp == 0) {
      // Wrapped (a long-lived solver, ~4e9 rounds): 0 is what fresh facets and
      // the cleared table hold, so clear the table again and start over at 1.
      for (std::uint32_t i = 0; i < e->links_cleared; ++i) e->links[i].stamp = 0;
      e->stamp = 1;
    }
    const std::uint32_t stamp = e->stamp;
    int stack_size = 0, visible_count = 0, horizon_count = 0;
    e->facets[static_cast<std::size_t>(closest)].seen = stamp;
    e->facets[static_cast<std::size_t>(closest)].visible = true;
    e->stack[static_cast<std::size_t>(stack_size++)] = closest;
    while (stack_size > 0) {
      const int fi = e->stack[static_cast<std::size_t>(--stack_size)];
      e->visible_list[static_cast<std::size_t>(visible_count++)] = fi;
      const EpaFacet& f = e->facets[static_cast<std::size_t>(fi)];
      for (int j = 0; j < 6; ++j) {
        const int gi = f.adj[static_cast<std::size_t>(j)];
        EpaFacet& g = e->facets[static_cast<std::size_t>(gi)];
        if (g.seen != stamp) {
          g.seen = stamp;
          g.visible = g.normal.dot(s) - g.offset > visible_tol;
          if (g.visible) e->stack[static_cast<std::size_t>(stack_size++)] = gi;
        }
        if (!g.visible) {
          if (horizon_count == EpaScratch::kMaxFacets) return result;
          e->horizon[static_cast<std::size_t>(horizon_count++)] = {fi, j, gi};
        }
      }
    }
    // New facets: each horizon ridge joined to s, its plane taken from the pencil
    // through the ridge. Vertices stay increasing: s has the largest index.
    // A table 8x the links needed (2.5 per horizon ridge), in cache but for the
    // largest horizons.
    std::uint32_t link_mask = 255;
    while (link_mask < static_cast<std::uint32_t>(20 * horizon_count)) link_mask = 2 * link_mask + 1;
    if (link_mask >= (1u << EpaScratch::kLinkBits)) return result;
    e->ClearLinksUpTo(link_mask + 1);
    int unpaired = 0;
    for (int k = 0; k < horizon_count; ++k) {
      const EpaScratch::Horizon hz = e->horizon[static_cast<std::size_t>(k)];
      const EpaFacet& fv = e->facets[static_cast<std::size_t>(hz.visible)];
      const EpaFacet& fh = e->facets[static_cast<std::size_t>(hz.hidden)];
      const double ev = fv.normal.dot(s) - fv.offset;
      const double eh = fh.normal.dot(s) - fh.offset;
      Vector6d m = (-eh) * fv.normal + ev * fh.normal;
      double r = (-eh) * fv.offset + ev * fh.offset;
      const double norm = m.norm();
      if (!(norm > 0.0) || !std::isfinite(norm)) return result;
      m /= norm;
      r /= norm;
      if (!(m.dot(e->z) < r)) return result;  // lost orientation: degenerate
      // Freed slots of earlier rounds may be reused; this round's visible facets
      // are freed only after all new facets are built from them.
      const int ni = AllocateFacet(e);
      if (ni < 0) return result;
      EpaFacet& nf = e->facets[static_cast<std::size_t>(ni)];
      int n = 0;
      for (int a = 0; a < 6; ++a) {
        if (a != hz.ridge) nf.v[static_cast<std::size_t>(n++)] = fv.v[static_cast<std::size_t>(a)];
      }
      nf.v[5] = static_cast<std::uint16_t>(p);
      nf.adj[5] = hz.hidden;
      nf.normal = m;
      nf.offset = r;
      // The hidden facet now borders the new one (two distinct facets share at
      // most one ridge).
      EpaFacet& fh2 = e->facets[static_cast<std::size_t>(hz.hidden)];
      for (int j = 0; j < 6; ++j) {
        if (fh2.adj[static_cast<std::size_t>(j)] == hz.visible) {
          fh2.adj[static_cast<std::size_t>(j)] = ni;
          break;
        }
      }
      // Ridges through s, i.e. without nf.v[j] for j < 5, pair up with the
      // neighbouring new facets (keyed by their other 4 vertices, 9 bits each).
      static_assert(EpaScratch::kMaxVertices <= 512, "vertex ids must fit the ridge key's 9 bits");
      for (int j = 0; j < 5; ++j) {
        std::uint64_t key = 0;
        for (int a = 0; a < 5; ++a) {
          if (a != j) key = (key << 9) | nf.v[static_cast<std::size_t>(a)];
        }
        std::uint32_t slot = static_cast<std::uint32_t>((key * 0x9E3779B97F4A7C15ull) >> 40) & link_mask;
        for (;;) {
          EpaScratch::Link& link = e->links[slot];
          if (link.stamp != stamp) {
            link = {key, ni, j, stamp};
            ++unpaired;
            break;
          }
          if (link.key == key && link.facet >= 0) {
            nf.adj[static_cast<std::size_t>(j)] = link.facet;
            e->facets[static_cast<std::size_t>(link.facet)].adj[static_cast<std::size_t>(link.ridge)] = ni;
            link.facet = -1;  // consumed
            --unpaired;
            break;
          }
          slot = (slot + 1) & link_mask;
        }
      }
      // A facet beyond the best upper bound can never be the closest one before
      // the search ends (the closest offset is at most the depth, which is at most
      // any support value, and the bound only falls), so it stays off the heap.
      if (r > best_upper) {
        skipped = true;
      } else if (!epa_detail::PushHeap(e, ni)) {
        return result;
      }
    }
    // A horizon that is not a closed surface leaves ridges unpaired.
    if (unpaired != 0) return result;
    // Free the visible facets.
    for (int k = 0; k < visible_count; ++k) {
      const int fi = e->visible_list[static_cast<std::size_t>(k)];
      EpaFacet& f = e->facets[static_cast<std::size_t>(fi)];
      f.alive = false;
      f.visible = false;
      e->free_list[static_cast<std::size_t>(e->free_count++)] = fi;
    }
  }
  return result;
}

}  // namespace grasp::internal
