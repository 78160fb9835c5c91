#pragma once
// Object models: triangle meshes loaded through assimp or analytic primitives,
// with an area-weighted, seeded sample of their surface. An ObjectModel is
// immutable once built and is shared read-only across threads (as MuJoCo's
// mjModel); planning scratch lives elsewhere.
//
// Frame O is the object frame: the file's own coordinates after unit scaling
// (metres), or for primitives a frame centred on the primitive (the cylinder's
// axis is z, the box's edges are along x, y, z). The centroid is reported in O,
// never subtracted from the geometry.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "grasp/force_closure.h"

namespace grasp {

namespace internal {
struct ObjectModelBuilder;
}  // namespace internal

/// Length unit of a mesh file; coordinates are multiplied by the factor to metres.
enum class LengthUnit { kMetre, kCentimetre, kMillimetre };

/// Parses "m", "cm" or "mm". @throws std::invalid_argument naming the text.
LengthUnit ParseLengthUnit(const std::string& text);
double MetresPer(LengthUnit unit);

/// What was loaded and what was derived from it. Lengths in metres, areas in m^2,
/// volumes in m^3, all in frame O.
struct ObjectReport {
  std::string name;            ///< catalogue name (defaults to the source)
  std::string source;          ///< mesh path, or the primitive spec
  std::string kind;            ///< "mesh", "sphere", "cylinder" or "box"
  std::int64_t triangles{0};   ///< triangles kept (0 for primitives)
  std::int64_t degenerate_triangles_dropped{0};
  double area{0.0};
  double volume{0.0};          ///< enclosed volume (0 for open meshes)
  bool watertight{true};       ///< every edge shared by exactly two triangles
  bool manifold{true};         ///< no edge shared by more than two triangles
  /// "volume" for closed (watertight, orientable) meshes and primitives, "area" for
  /// open surfaces, whose centroid is then the area centroid.
  std::string centroid_kind;
  Eigen::Vector3d p_OCentroid{Eigen::Vector3d::Zero()};
  Eigen::Vector3d bbox_min_O{Eigen::Vector3d::Zero()};
  Eigen::Vector3d bbox_max_O{Eigen::Vector3d::Zero()};
  /// L for torques: the largest distance from the centroid to the surface (for a
  /// mesh, to its farthest vertex, which is the same thing).
  double characteristic_length{0.0};
  /// e.g. open or non-manifold mesh, degenerate or duplicate triangles dropped,
  /// "N vertices within D m of another merged into it (rounding)", "winding was
  /// inward-facing; flipped", and assimp's own warnings prefixed "assimp: ".
  std::vector<std::string> warnings;
};

/// One surface sample: a point on the surface, the INWARD unit normal there, and
/// the triangle it comes from (-1 for analytic primitives).
struct SurfaceSample {
  Eigen::Vector3d p_OS;
  Eigen::Vector3d n_O;
  std::int32_t triangle{-1};
};

struct SamplingOptions {
  int count{20000};        ///< number of area-weighted samples, 0..kMaxSurfaceSamples
  std::uint64_t seed{1};   ///< the same seed gives the same samples on every platform
};

/// Upper bound on SamplingOptions::count (a guard against absurd allocations).
inline constexpr int kMaxSurfaceSamples = 50'000'000;

/// Range of an object's characteristic length (the largest distance from its
/// centroid to its surface), metres: every factory refuses objects outside it
/// (std::invalid_argument), since the solver accepts no other length.
inline constexpr double kMinObjectSize = kMinCharacteristicLength;
inline constexpr double kMaxObjectSize = kMaxCharacteristicLength;

/// The assimp stage of a mesh load, before any cleaning: every triangle of every
/// mesh instance in the scene, with its node transforms and the unit scale applied.
/// It is what ReadMeshSoup produces and ObjectModel::FromMeshSoup consumes, so that
/// the parse (which may crash on hostile input) can run in another process.
struct MeshSoup {
  /// Vertices in frame O, metres. Not welded: one position may appear several
  /// times (once per mesh instance that uses it).
  std::vector<Eigen::Vector3d> vertices;
  /// Indices into `vertices`, in the file's winding (a mirroring node transform's
  /// reversal already undone).
  std::vector<Eigen::Vector3i> triangles;
  /// assimp's warnings and errors, prefixed "assimp: ", and a note when the file's
  /// coordinates, read in 32-bit floats, are coarsely rounded; at most
  /// kMaxMeshSoupWarnings.
  std::vector<std::string> warnings;
};

/// Upper bound on MeshSoup::warnings (a broken file can log thousands).
inline constexpr std::size_t kMaxMeshSoupWarnings = 8;

/// True when `spec` is a primitive FromSpec builds: it starts with "sphere:",
/// "cylinder:" or "box:" (its parameters are checked by FromSpec).
bool IsPrimitiveSpec(const std::string& spec);
/// True when `spec` has a primitive's shape, NAME:key=value with NAME a letter
/// then letters, digits or '_' (a mistyped primitive such as "torus:r=1" too),
/// rather than a mesh path with an optional ":scale=UNIT". FromSpec refuses such
/// a spec as an unknown primitive unless a file of that name exists.
bool LooksLikePrimitiveSpec(const std::string& spec);

/// A mesh spec "PATH[:scale=mm|cm|m]" split into its file and unit (metres when
/// no scale is given).
struct MeshSpec {
  std::string path;
  LengthUnit unit{LengthUnit::kMetre};
};
/// Splits a mesh spec as FromSpec does for anything that is not a primitive.
/// @throws std::invalid_argument naming the spec for a primitive (IsPrimitiveSpec;
///         FromSpec builds those), for a primitive's shape that names no file ("unknown primitive", see LooksLikePrimitiveSpec), a bad
///         scale or an empty path. The file itself is not read.
MeshSpec ParseMeshSpec(const std::string& spec);

/// True when LoadMesh reads files with this extension ("stl", ".STL", ...): assimp
/// has a reader for it, and it is not a skeleton-only motion-capture format
/// (BVH, CSM), which every loader refuses as having no surface.
bool IsMeshFileExtension(const std::string& extension);

/// The source name LoadMeshFromMemory reports for a mesh in memory: "<memory>.HINT".
std::string MemoryMeshSource(const std::string& format_hint);

/// @throws std::invalid_argument naming `source` for a SamplingOptions::count
///         outside 0..kMaxSurfaceSamples (the check every factory makes first).
void CheckSamplingOptions(const SamplingOptions& sampling, const std::string& source);

/// Reads a mesh file with assimp into a soup: the file checks and the parse of
/// ObjectModel::LoadMesh, which is ReadMeshSoup followed by FromMeshSoup.
/// Before assimp sees the file it is refused (std::runtime_error naming it) when
/// it is a PLY whose header has no end_header line, an ASCII PLY or OFF with
/// fewer data lines than its header declares elements (a file cut short), or a
/// BVH or CSM motion-capture file (by extension or first token).
/// @throws as LoadMesh does for a missing, unreadable, unsupported or malformed
///         file and for NaN or infinite coordinates (but not for "no triangles",
///         which FromMeshSoup finds after dropping degenerate triangles).
MeshSoup ReadMeshSoup(const std::string& path, LengthUnit unit);
/// Same, from bytes in memory, as LoadMeshFromMemory (errors name
/// MemoryMeshSource(format_hint)).
MeshSoup ReadMeshSoupFromMemory(const std::string& bytes, const std::string& format_hint,
                                LengthUnit unit);

class ObjectModel {
 public:
  const ObjectReport& report() const { return report_; }
  const std::vector<SurfaceSample>& samples() const { return samples_; }
  /// Vertices (O, metres) and triangles; empty for primitives. The winding is
  /// INWARD-facing: for triangle (a, b, c), (b - a) x (c - a) points into the
  /// object. Only vertices used by a kept triangle are stored.
  const std::vector<Eigen::Vector3d>& vertices() const { return vertices_; }
  const std::vector<Eigen::Vector3i>& triangles() const { return triangles_; }

  /// Distance from `p_O` to the surface in metres (exact for primitives and meshes).
  double CalcDistanceToSurface(const Eigen::Vector3d& p_O) const;

  // Factories; each validates its input and samples the surface.
  // All of them throw std::invalid_argument for a SamplingOptions::count outside
  // 0..kMaxSurfaceSamples.
  /// Loads any format assimp reads, merging all meshes with their node transforms
  /// (and welding coincident vertices across meshes, as FromMeshSoup does). Points
  /// and lines are dropped, degenerate triangles are dropped and counted, triangles
  /// repeating another's three vertices (a face written twice, in either winding)
  /// are dropped with a warning, an open or non-manifold mesh loads with a warning,
  /// and the winding is made consistent and inward-facing.
  /// @throws std::runtime_error with the path and assimp's message for a missing,
  ///         unreadable, unsupported or malformed file (or ours, for the files
  ///         ReadMeshSoup refuses before parsing); std::invalid_argument (with
  ///         the path) for no triangles, NaN or infinite coordinates.
  static std::shared_ptr<const ObjectModel> LoadMesh(const std::string& path, LengthUnit unit,
                                                     const SamplingOptions& sampling = {},
                                                     const std::string& name = "");
  /// Same, from bytes in memory (`format_hint` is a file extension like "stl").
  static std::shared_ptr<const ObjectModel> LoadMeshFromMemory(
      const std::string& bytes, const std::string& format_hint, LengthUnit unit,
      const SamplingOptions& sampling = {}, const std::string& name = "");
  /// Builds a mesh model from a soup (from ReadMeshSoup, possibly in another
  /// process, so it is not trusted): welds vertices by exact position and then
  /// those closer than 1e-9 of the bounding-box diagonal (copies that differ by
  /// rounding; a warning says how many), keeping the first of each at its own
  /// position, then cleans, orients, reports and samples as LoadMesh does. The
  /// same soup always gives the same model. `source` names the mesh in the
  /// report and in errors; the soup's warnings open the report's warnings.
  /// @throws std::invalid_argument naming `source` for a bad sample count, more
  ///         than 2^31 - 1 vertices or triangles, a NaN or infinite vertex, a
  ///         triangle index outside the vertices, more than kMaxMeshSoupWarnings
  ///         warnings, or no triangles left after dropping degenerate ones.
  static std::shared_ptr<const ObjectModel> FromMeshSoup(MeshSoup soup, const std::string& source,
                                                         const SamplingOptions& sampling = {},
                                                         const std::string& name = "");
  /// Analytic primitives centred on O (cylinder axis z; box edges along x, y, z;
  /// `size` holds the full edge lengths). Metres.
  /// @throws std::invalid_argument for a dimension that is not finite and > 0.
  static std::shared_ptr<const ObjectModel> MakeSphere(double radius,
                                                       const SamplingOptions& sampling = {},
                                                       const std::string& name = "");
  static std::shared_ptr<const ObjectModel> MakeCylinder(double radius, double height,
                                                         const SamplingOptions& sampling = {},
                                                         const std::string& name = "");
  static std::shared_ptr<const ObjectModel> MakeBox(const Eigen::Vector3d& size,
                                                    const SamplingOptions& sampling = {},
                                                    const std::string& name = "");
  /// Parses an object SPEC: "PATH[:scale=mm|cm|m]", "sphere:radius=R",
  /// "cylinder:radius=R,height=H", "box:x=X,y=Y,z=Z" (metres). Only a trailing
  /// ":scale=..." is taken from a path, so paths may contain ':' otherwise.
  /// @throws std::invalid_argument naming the bad part of the spec (unknown,
  ///         missing, repeated or bad key/value, bad scale, or "unknown primitive"
  ///         for WORD:KEY=... when no such file exists); for a path, whatever
  ///         LoadMesh throws.
  static std::shared_ptr<const ObjectModel> FromSpec(const std::string& spec,
                                                     const SamplingOptions& sampling = {},
                                                     const std::string& name = "");

 private:
  friend struct internal::ObjectModelBuilder;
  enum class Shape { kMesh, kSphere, kCylinder, kBox };
  ObjectModel() = default;
  Shape shape_{Shape::kMesh};
  ObjectReport report_;
  std::vector<SurfaceSample> samples_;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3i> triangles_;
  double sphere_radius_{0}, cylinder_radius_{0}, cylinder_height_{0};
  Eigen::Vector3d box_size_{Eigen::Vector3d::Zero()};
};

}  // namespace grasp
