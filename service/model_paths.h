#pragma once
// Where graspd may read mesh files from: only below its model root.

#include <filesystem>
#include <string>
#include <vector>

namespace grasp::service {

/// Resolves `requested` (relative to `root`, or absolute) to a canonical path of a
/// regular file inside the canonical `root`. Symbolic links and ".." are resolved
/// before comparing, so a path that leaves the root by either is refused.
/// @throws std::invalid_argument naming `requested`: no root configured, no such
///         file, not a regular file, or outside the root.
std::filesystem::path ResolveUnderRoot(const std::filesystem::path& root, const std::string& requested);

/// True for the files graspd loads from a models folder: those whose extension
/// assimp reads, less motion capture (grasp::IsMeshFileExtension).
bool IsMeshFile(const std::filesystem::path& path);

/// The mesh files directly in `folder`, sorted. @throws std::invalid_argument when
/// `folder` is not a readable directory.
std::vector<std::filesystem::path> ListMeshFiles(const std::filesystem::path& folder);

/// What graspd loads from a models folder: per stem (the object's name), its mesh
/// files in sorted order, of which the first that loads is the object (a broken
/// `mug.dae` does not hide a good `mug.stl`); and a line for each regular file
/// skipped as not a mesh format, and for each symbolic link to nothing, naming it.
struct ModelFolder {
  struct Stem {
    std::string name;
    std::vector<std::filesystem::path> files;  // sorted, never empty
  };
  std::vector<Stem> stems;  // sorted by their first file
  std::vector<std::string> skipped;
};
/// @throws std::invalid_argument as ListMeshFiles.
ModelFolder ListModelFolder(const std::filesystem::path& folder);

}  // namespace grasp::service
