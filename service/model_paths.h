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

/// True for the extensions of the mesh formats graspd loads from a models folder
/// (stl, obj, ply, off, dae, fbx, 3ds, gltf, glb), case-insensitively.
bool IsMeshFile(const std::filesystem::path& path);

/// The mesh files directly in `folder`, sorted. @throws std::invalid_argument when
/// `folder` is not a readable directory.
std::vector<std::filesystem::path> ListMeshFiles(const std::filesystem::path& folder);

}  // namespace grasp::service
