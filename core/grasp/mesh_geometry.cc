#include "grasp/mesh_geometry.h"

#include <algorithm>
#include <cassert>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>
#include <utility>

#include <Eigen/Geometry>

namespace grasp::internal {
namespace {

struct EdgeUse {
  std::uint64_t key;  // (min vertex << 32) | max vertex
  std::int32_t triangle;
  bool forward;       // traversed from the smaller to the larger index
};

std::uint64_t EdgeKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return (lo << 32) | hi;
}

void Rewind(Eigen::Vector3i* t) { std::swap((*t)[1], (*t)[2]); }

using Cell = std::array<std::int64_t, 3>;

// Open-addressing map from a grid cell to the last vertex put in it (a flat table:
// a node-based map costs an allocation per vertex, which dominated the weld).
class CellTable {
 public:
  explicit CellTable(std::size_t max_cells) {
    std::size_t capacity = 16;
    while (capacity < 2 * max_cells) capacity *= 2;
    mask_ = capacity - 1;
    slots_.assign(capacity, Entry{});
  }
  /// The head of `cell`, to set: the cell's last vertex, or -1 if it has none yet.
  std::int32_t& Slot(const Cell& cell) {
    std::size_t at = Hash(cell) & mask_;
    while (slots_[at].head >= 0 && slots_[at].cell != cell) at = (at + 1) & mask_;
    slots_[at].cell = cell;  // harmless when the caller leaves the slot empty
    return slots_[at].head;
  }
  std::int32_t Find(const Cell& cell) const {
    for (std::size_t at = Hash(cell) & mask_; slots_[at].head >= 0; at = (at + 1) & mask_) {
      if (slots_[at].cell == cell) return slots_[at].head;
    }
    return -1;
  }

 private:
  struct Entry {  // the key and its value side by side: one cache line per probe
    Cell cell{};
    std::int32_t head{-1};
  };
  static std::size_t Hash(const Cell& c) {
    std::uint64_t h = 0x9e3779b97f4a7c15ULL;
    for (std::int64_t k : c) {
      h ^= static_cast<std::uint64_t>(k) * 0xbf58476d1ce4e5b9ULL;
      h = (h ^ (h >> 29)) * 0x94d049bb133111ebULL;
    }
    return static_cast<std::size_t>(h ^ (h >> 32));
  }
  std::size_t mask_{0};
  std::vector<Entry> slots_;
};

}  // namespace

Eigen::AlignedBox3d CalcBoundingBox(const std::vector<Eigen::Vector3d>& points) {
  Eigen::AlignedBox3d box;  // empty
  for (const Eigen::Vector3d& p : points) box.extend(p);
  return box;
}

VertexMerge MergeNearVertices(std::vector<Eigen::Vector3d>* vertices_in,
                              std::vector<Eigen::Vector3i>* triangles_in, double rel_tolerance) {
  std::vector<Eigen::Vector3d>& vertices = *vertices_in;
  std::vector<Eigen::Vector3i>& triangles = *triangles_in;
  assert(rel_tolerance >= 0.0);
  VertexMerge out;
  if (vertices.size() < 2) return out;
  const Eigen::AlignedBox3d box = CalcBoundingBox(vertices);
  const Eigen::Vector3d lo = box.min();
  const Eigen::Vector3d extent = box.sizes();  // may overflow for a hostile soup
  const double diagonal = std::hypot(extent.x(), extent.y(), extent.z());
  const double tolerance = rel_tolerance * diagonal;
  // A tolerance this small or a box this large would make cell indices meaningless;
  // such objects are refused by size later anyway.
  if (!std::isfinite(diagonal) || !(tolerance >= std::numeric_limits<double>::min())) return out;
  out.tolerance = tolerance;
  // Cells of kCellsPerTolerance tolerances: a vertex within the tolerance of
  // another lies in the same cell or, along an axis, in the neighbour whose face is
  // within the tolerance; so most vertices need one cell searched, not 27. And as
  // vertices kept are more than the tolerance apart, a cell holds under 200 of
  // them whatever the input: the search stays O(1) per vertex.
  constexpr double kCellsPerTolerance = 4.0;
  const double cell_size = kCellsPerTolerance * tolerance;
  const double near_face = 1.0 / kCellsPerTolerance;  // the tolerance, in cells
  // Coordinates are below diagonal / cell_size = 1 / (4 rel_tolerance) cells: the
  // clamp only guards the conversion.
  constexpr double kMaxCell = 0x1.0p52;
  const double tolerance_sq = tolerance * tolerance;
  CellTable head(vertices.size());               // cell -> last kept vertex in it
  std::vector<std::int32_t> next_in_cell;        // per kept vertex (new index)
  next_in_cell.reserve(vertices.size());
  std::vector<std::int32_t> new_index(vertices.size(), -1);
  std::size_t kept = 0;
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector3d p = vertices[i];
    Cell home;
    std::array<int, 3> side{};  // -1, 0 or +1: the neighbour to search along each axis
    for (int d = 0; d < 3; ++d) {
      const double u = std::min((p[d] - lo[d]) / cell_size, kMaxCell);
      const double f = std::floor(u);
      home[static_cast<std::size_t>(d)] = static_cast<std::int64_t>(f);
      const double fraction = u - f;
      side[static_cast<std::size_t>(d)] =
          fraction <= near_face ? -1 : (fraction >= 1.0 - near_face ? 1 : 0);
    }
    std::int32_t best = -1;
    double best_sq = std::numeric_limits<double>::infinity();
    for (int corner = 0; corner < 8; ++corner) {
      Cell c = home;
      bool skip = false;
      for (int d = 0; d < 3; ++d) {
        if (((corner >> d) & 1) == 0) continue;
        const int step = side[static_cast<std::size_t>(d)];
        skip = skip || step == 0;
        c[static_cast<std::size_t>(d)] += step;
      }
      if (skip) continue;
      for (std::int32_t k = head.Find(c); k >= 0; k = next_in_cell[static_cast<std::size_t>(k)]) {
        const double d_sq = (vertices[static_cast<std::size_t>(k)] - p).squaredNorm();
        // The nearest within the tolerance; the earliest kept on a tie.
        if (d_sq <= tolerance_sq && (d_sq < best_sq || (d_sq == best_sq && k < best))) {
          best = k;
          best_sq = d_sq;
        }
      }
    }
    if (best >= 0) {
      new_index[i] = best;
      ++out.merged;
      continue;
    }
    const auto index = static_cast<std::int32_t>(kept);
    vertices[kept++] = p;  // kept <= i: compacts in place, in order
    new_index[i] = index;
    std::int32_t& slot = head.Slot(home);
    next_in_cell.push_back(slot);
    slot = index;
  }
  vertices.resize(kept);
  if (out.merged > 0) {
    for (Eigen::Vector3i& t : triangles) {
      for (int j = 0; j < 3; ++j) t[j] = new_index[static_cast<std::size_t>(t[j])];
    }
  }
  return out;
}

namespace {

// Pieces (by their vertices' root in `root`) whose bounding box overlaps another
// piece's by more than 1e-6 of the mesh's size (its bounding box's diagonal): a sweep along x over boxes
// sorted by their low x. Beyond kMaxPairChecks box pairs the count stops (a
// lower bound; meshes of many small overlapping pieces reach it at once).
template <typename Root>
std::int64_t CountOverlappingPieces(const std::vector<Eigen::Vector3d>& vertices, const Root& root, double size,
                                    bool* capped) {
  constexpr std::int64_t kMaxPairChecks = 10'000'000;
  std::unordered_map<int, Eigen::AlignedBox3d> boxes;
  for (std::size_t i = 0; i < vertices.size(); ++i) boxes[root(static_cast<int>(i))].extend(vertices[i]);
  const double margin = 1e-6 * size;
  std::vector<Eigen::AlignedBox3d> sorted;
  sorted.reserve(boxes.size());
  for (const auto& [piece, box] : boxes) sorted.push_back(box);
  std::sort(sorted.begin(), sorted.end(),
            [](const Eigen::AlignedBox3d& a, const Eigen::AlignedBox3d& b) { return a.min().x() < b.min().x(); });
  std::vector<char> overlaps(sorted.size(), 0);
  std::int64_t checks = 0;
  for (std::size_t i = 0; i < sorted.size() && checks < kMaxPairChecks; ++i) {
    for (std::size_t j = i + 1; j < sorted.size() && sorted[j].min().x() < sorted[i].max().x() - margin; ++j) {
      if (++checks >= kMaxPairChecks) break;
      const Eigen::Vector3d low = sorted[i].min().cwiseMax(sorted[j].min());
      const Eigen::Vector3d high = sorted[i].max().cwiseMin(sorted[j].max());
      if (((high - low).array() > margin).all()) overlaps[i] = overlaps[j] = 1;
    }
  }
  *capped = checks >= kMaxPairChecks;
  return std::count(overlaps.begin(), overlaps.end(), 1);
}

}  // namespace

MeshAnalysis AnalyseMesh(std::vector<Eigen::Vector3d>* vertices_in,
                         std::vector<Eigen::Vector3i>* triangles_in, double degenerate_rel_area) {
  std::vector<Eigen::Vector3d>& vertices = *vertices_in;
  std::vector<Eigen::Vector3i>& triangles = *triangles_in;
  MeshAnalysis out;
  assert(std::all_of(triangles.begin(), triangles.end(), [&](const Eigen::Vector3i& t) {
    return t.minCoeff() >= 0 && static_cast<std::size_t>(t.maxCoeff()) < vertices.size();
  }));

  // 1. Degenerate triangles.
  std::size_t kept = 0;
  for (const Eigen::Vector3i& t : triangles) {
    bool degenerate = t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
    if (!degenerate) {
      const Eigen::Vector3d& a = vertices[t[0]];
      const Eigen::Vector3d& b = vertices[t[1]];
      const Eigen::Vector3d& c = vertices[t[2]];
      const double longest =
          std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
      const double twice_area = (b - a).cross(c - a).norm();
      degenerate = !(twice_area > degenerate_rel_area * longest);
    }
    if (degenerate) {
      ++out.degenerate_dropped;
    } else {
      triangles[kept++] = t;
    }
  }
  triangles.resize(kept);

  // 1b. Duplicates: a face written twice (in either winding) would count its area
  // twice and make every edge of it non-manifold. Sorting by vertex set keeps the
  // first copy whatever the hash or platform.
  {
    std::vector<std::pair<std::array<int, 3>, std::int32_t>> keyed(triangles.size());
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      std::array<int, 3> key{triangles[t][0], triangles[t][1], triangles[t][2]};
      std::sort(key.begin(), key.end());
      keyed[t] = {key, static_cast<std::int32_t>(t)};
    }
    std::sort(keyed.begin(), keyed.end());
    std::vector<char> duplicate(triangles.size(), 0);
    for (std::size_t k = 1; k < keyed.size(); ++k) {
      if (keyed[k].first == keyed[k - 1].first) {
        duplicate[static_cast<std::size_t>(keyed[k].second)] = 1;  // a later copy
      }
    }
    kept = 0;
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      if (duplicate[t] != 0) {
        ++out.duplicate_dropped;
      } else {
        triangles[kept++] = triangles[t];
      }
    }
    triangles.resize(kept);
  }
  if (triangles.empty()) {
    vertices.clear();
    return out;
  }

  // 2. Unused vertices.
  std::vector<int> new_index(vertices.size(), -1);
  int used = 0;
  for (Eigen::Vector3i& t : triangles) {
    for (int j = 0; j < 3; ++j) {
      int& n = new_index[static_cast<std::size_t>(t[j])];
      if (n < 0) n = used++;
      t[j] = n;
    }
  }
  std::vector<Eigen::Vector3d> compact(static_cast<std::size_t>(used));
  for (std::size_t v = 0; v < new_index.size(); ++v) {
    if (new_index[v] >= 0) compact[static_cast<std::size_t>(new_index[v])] = vertices[v];
  }
  vertices = std::move(compact);

  // 3. Edge map and consistent winding.
  const std::size_t n_tri = triangles.size();
  std::vector<EdgeUse> edges;
  edges.reserve(3 * n_tri);
  for (std::size_t t = 0; t < n_tri; ++t) {
    for (int j = 0; j < 3; ++j) {
      const int a = triangles[t][j];
      const int b = triangles[t][(j + 1) % 3];
      edges.push_back({EdgeKey(a, b), static_cast<std::int32_t>(t), a < b});
    }
  }
  std::sort(edges.begin(), edges.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return x.key != y.key ? x.key < y.key : x.triangle < y.triangle;
  });
  // Pairs of triangles sharing a two-triangle edge; `same` when both traverse it in
  // the same direction, i.e. their windings disagree.
  struct Pair {
    std::int32_t t0, t1;
    bool same;
  };
  std::vector<Pair> pairs;
  pairs.reserve(3 * n_tri / 2);
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j].key == edges[i].key) ++j;
    const std::size_t uses = j - i;
    if (uses == 1) {
      ++out.boundary_edges;
    } else if (uses == 2) {
      pairs.push_back({edges[i].triangle, edges[i + 1].triangle,
                       edges[i].forward == edges[i + 1].forward});
    } else {
      ++out.nonmanifold_edges;
    }
    i = j;
  }
  // Adjacency in CSR form.
  std::vector<std::int32_t> offset(n_tri + 1, 0);
  for (const Pair& p : pairs) {
    ++offset[static_cast<std::size_t>(p.t0) + 1];
    ++offset[static_cast<std::size_t>(p.t1) + 1];
  }
  for (std::size_t t = 0; t < n_tri; ++t) offset[t + 1] += offset[t];
  std::vector<std::pair<std::int32_t, bool>> neighbours(static_cast<std::size_t>(offset[n_tri]));
  {
    std::vector<std::int32_t> fill(offset.begin(), offset.end() - 1);
    for (const Pair& p : pairs) {
      neighbours[static_cast<std::size_t>(fill[static_cast<std::size_t>(p.t0)]++)] = {p.t1, p.same};
      neighbours[static_cast<std::size_t>(fill[static_cast<std::size_t>(p.t1)]++)] = {p.t0, p.same};
    }
  }
  std::vector<std::int8_t> flip(n_tri, -1);
  std::vector<std::int32_t> component;
  for (std::size_t seed = 0; seed < n_tri; ++seed) {
    if (flip[seed] >= 0) continue;
    component.clear();
    component.push_back(static_cast<std::int32_t>(seed));
    flip[seed] = 0;
    std::int64_t flipped_here = 0;
    for (std::size_t head = 0; head < component.size(); ++head) {
      const auto t = static_cast<std::size_t>(component[head]);
      for (std::int32_t k = offset[t]; k < offset[t + 1]; ++k) {
        const auto [nb, same] = neighbours[static_cast<std::size_t>(k)];
        const auto nbi = static_cast<std::size_t>(nb);
        if (flip[nbi] >= 0) continue;
        flip[nbi] = static_cast<std::int8_t>(flip[t] ^ (same ? 1 : 0));
        flipped_here += flip[nbi];
        component.push_back(nb);
      }
    }
    // Keep the winding most of the piece already had.
    if (2 * flipped_here > static_cast<std::int64_t>(component.size())) {
      for (std::int32_t t : component) flip[static_cast<std::size_t>(t)] ^= 1;
    }
  }
  assert(std::none_of(flip.begin(), flip.end(), [](std::int8_t f) { return f < 0; }));
  for (std::size_t t = 0; t < n_tri; ++t) {
    if (flip[t] != 0) {
      Rewind(&triangles[t]);
      ++out.rewound_triangles;
    }
  }
  for (const Pair& p : pairs) {
    const bool disagree = p.same != ((flip[static_cast<std::size_t>(p.t0)] ^
                                      flip[static_cast<std::size_t>(p.t1)]) != 0);
    if (disagree) ++out.orientation_conflicts;  // non-orientable (e.g. a Moebius strip)
  }

  // 4. Integral properties and global orientation.
  out.bbox_min_O = vertices.front();
  out.bbox_max_O = vertices.front();
  for (const Eigen::Vector3d& v : vertices) {
    out.bbox_min_O = out.bbox_min_O.cwiseMin(v);
    out.bbox_max_O = out.bbox_max_O.cwiseMax(v);
  }
  // Sums relative to the box centre lose less to cancellation far from the origin.
  const Eigen::Vector3d p_OBoxCenter = 0.5 * (out.bbox_min_O + out.bbox_max_O);
  double area = 0.0;
  Eigen::Vector3d area_moment = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3i& t : triangles) {
    const Eigen::Vector3d a = vertices[t[0]] - p_OBoxCenter;
    const Eigen::Vector3d b = vertices[t[1]] - p_OBoxCenter;
    const Eigen::Vector3d c = vertices[t[2]] - p_OBoxCenter;
    const double dA = 0.5 * (b - a).cross(c - a).norm();
    area += dA;
    area_moment += dA * (a + b + c) / 3.0;
  }
  out.area = area;
  out.p_OAreaCentroid = p_OBoxCenter + area_moment / area;
  const bool closed =
      out.boundary_edges == 0 && out.nonmanifold_edges == 0 && out.orientation_conflicts == 0;
  const Eigen::Vector3d p_ORef = closed ? p_OBoxCenter : out.p_OAreaCentroid;
  double six_volume = 0.0;
  Eigen::Vector3d volume_moment = Eigen::Vector3d::Zero();  // times 24
  for (const Eigen::Vector3i& t : triangles) {
    const Eigen::Vector3d a = vertices[t[0]] - p_ORef;
    const Eigen::Vector3d b = vertices[t[1]] - p_ORef;
    const Eigen::Vector3d c = vertices[t[2]] - p_ORef;
    const double dV6 = a.dot(b.cross(c));
    six_volume += dV6;
    volume_moment += dV6 * (a + b + c);  // tetra (ref, a, b, c) centroid is (a+b+c)/4
  }
  out.flipped = six_volume < 0.0;
  out.volume = std::abs(six_volume) / 6.0;
  out.p_OVolumeCentroid = six_volume != 0.0 ? Eigen::Vector3d(p_ORef + volume_moment /
                                                                           (4.0 * six_volume))
                                            : out.p_OAreaCentroid;

  // 5. Outward winding -> stored inward winding.
  if (!out.flipped) {
    for (Eigen::Vector3i& t : triangles) Rewind(&t);
  }

  // 6. Pieces (union-find over the vertices, all used by now).
  std::vector<int> parent(vertices.size());
  for (std::size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  const auto root = [&parent](int v) {
    while (parent[static_cast<std::size_t>(v)] != v) {
      parent[static_cast<std::size_t>(v)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(v)])];
      v = parent[static_cast<std::size_t>(v)];
    }
    return v;
  };
  for (const Eigen::Vector3i& t : triangles) {
    for (int j = 1; j < 3; ++j) {
      const int a = root(t[0]), b = root(t[j]);
      if (a != b) parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
    }
  }
  for (std::size_t i = 0; i < parent.size(); ++i) {
    if (root(static_cast<int>(i)) == static_cast<int>(i)) ++out.components;
  }
  if (out.components > 1) {
    out.overlapping_components = CountOverlappingPieces(vertices, root, (out.bbox_max_O - out.bbox_min_O).norm(),
                                                        &out.overlapping_components_capped);
  }
  return out;
}

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a;
  const Eigen::Vector3d ac = c - a;
  const Eigen::Vector3d ap = p - a;
  const double d1 = ab.dot(ap);
  const double d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp);
  const double d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double denom = d1 - d3;
    return denom > 0.0 ? Eigen::Vector3d(a + (d1 / denom) * ab) : a;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp);
  const double d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double denom = d2 - d6;
    return denom > 0.0 ? Eigen::Vector3d(a + (d2 / denom) * ac) : a;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double denom = (d4 - d3) + (d5 - d6);
    return denom > 0.0 ? Eigen::Vector3d(b + ((d4 - d3) / denom) * (c - b)) : b;
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {
    // Degenerate triangle: fall back to the nearest of its edges.
    Eigen::Vector3d best = a;
    const std::pair<Eigen::Vector3d, Eigen::Vector3d> segs[3] = {{a, b}, {b, c}, {c, a}};
    double best_d = (p - a).squaredNorm();
    for (const auto& [s0, s1] : segs) {
      const Eigen::Vector3d d = s1 - s0;
      const double len2 = d.squaredNorm();
      const double u = len2 > 0.0 ? std::clamp((p - s0).dot(d) / len2, 0.0, 1.0) : 0.0;
      const Eigen::Vector3d q = s0 + u * d;
      if ((p - q).squaredNorm() < best_d) {
        best_d = (p - q).squaredNorm();
        best = q;
      }
    }
    return best;
  }
  const double v = vb / sum;
  const double w = vc / sum;
  return a + v * ab + w * ac;
}

}  // namespace grasp::internal
