#pragma once
// Triangle-mesh geometry behind ObjectModel: cleaning, topology, orientation,
// integral properties and point-triangle distance. Internal to the core.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace grasp::internal {

/// What AnalyseMesh found and derived. Lengths in the mesh's units.
struct MeshAnalysis {
  std::int64_t degenerate_dropped{0};     ///< repeated vertex or ~zero area
  std::int64_t duplicate_dropped{0};      ///< same three vertices as an earlier triangle
  std::int64_t boundary_edges{0};         ///< edges used by one triangle
  std::int64_t nonmanifold_edges{0};      ///< edges used by three or more triangles
  std::int64_t orientation_conflicts{0};  ///< two-triangle edges left wound alike
  std::int64_t rewound_triangles{0};      ///< re-wound to agree with their neighbours
  bool flipped{false};  ///< the (made consistent) winding was inward-facing
  std::int64_t components{0};  ///< pieces: triangles connected through shared vertices
  /// Pieces whose bounding box overlaps another piece's (beyond 1e-6 of the
  /// mesh's size): such pieces may interpenetrate, hiding faces inside others.
  std::int64_t overlapping_components{0};
  bool overlapping_components_capped{false};  ///< the count stopped early: a lower bound
  double area{0.0};
  double volume{0.0};   ///< |signed volume|; meaningful for closed meshes only
  Eigen::Vector3d p_OAreaCentroid{Eigen::Vector3d::Zero()};
  Eigen::Vector3d p_OVolumeCentroid{Eigen::Vector3d::Zero()};
  Eigen::Vector3d bbox_min_O{Eigen::Vector3d::Zero()};
  Eigen::Vector3d bbox_max_O{Eigen::Vector3d::Zero()};
};

/// The axis-aligned bounding box of `points` (empty when there are none).
Eigen::AlignedBox3d CalcBoundingBox(const std::vector<Eigen::Vector3d>& points);

/// What MergeNearVertices did.
struct VertexMerge {
  std::int64_t merged{0};  ///< vertices mapped onto another (and removed)
  double tolerance{0.0};   ///< the distance used: rel_tolerance x bounding-box diagonal
};

/// Merges vertices closer than `rel_tolerance` times the bounding-box diagonal of
/// the vertices, so that copies of one vertex that differ by rounding (as a seam
/// at sin(2 pi) ~ 1e-16 instead of 0) become one. Vertices are taken in order;
/// each one within the tolerance of an earlier kept vertex is mapped onto the
/// nearest such (the lowest index on ties) and removed, the others are kept at
/// their own positions, in order. So the result depends only on the input and its
/// order, and vertices farther apart than the tolerance always stay distinct.
/// Runs in O(n) expected time with a hash grid of cells four tolerances wide.
/// Vertices no triangle uses are kept (and merged) like the others. Triangles are
/// renumbered; any made degenerate (a repeated vertex) are left to AnalyseMesh.
/// Nothing is merged when the diagonal is zero or not finite (an overflowing box).
/// Preconditions: indices are in range; coordinates are finite; rel_tolerance >= 0.
VertexMerge MergeNearVertices(std::vector<Eigen::Vector3d>* vertices,
                              std::vector<Eigen::Vector3i>* triangles, double rel_tolerance);

/// Cleans and orients a welded triangle soup in place:
///  1. drops triangles with a repeated vertex or with twice their area below
///     `degenerate_rel_area` times their longest edge squared; then drops every
///     triangle with the same three vertices as an earlier one (in any order, so
///     either winding: a face written twice), keeping the first;
///  2. drops vertices no triangle uses (and renumbers);
///  3. builds the edge map (sorted vertex pairs) to count boundary and non-manifold
///     edges, and re-winds triangles so that neighbours across two-triangle edges
///     agree, keeping in each connected piece the winding most triangles had;
///  4. takes the signed volume (about the bounding-box centre if closed, else about
///     the area centroid, the heuristic for open surfaces) and, if it is negative,
///     flips everything;
///  5. finally stores the INWARD winding: (b - a) x (c - a) points into the object.
/// Preconditions: indices are in range; coordinates are finite.
MeshAnalysis AnalyseMesh(std::vector<Eigen::Vector3d>* vertices,
                         std::vector<Eigen::Vector3i>* triangles, double degenerate_rel_area);

/// The point of triangle abc closest to p (Ericson, Real-Time Collision Detection,
/// 5.1.5). Works for degenerate triangles too.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace grasp::internal
