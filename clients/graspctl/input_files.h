#pragma once
// Reading the files graspctl's verbs take (workspaces, meshes, grasp lists).

#include <cstddef>
#include <string>

namespace graspctl {

/// Largest file graspctl reads (graspd takes uploads of at most 16 MiB).
inline constexpr std::size_t kMaxInputFileBytes = std::size_t{256} << 20;

/// The whole file at `path` as bytes; "-" reads standard input when
/// `stdin_dash` is set. @throws std::invalid_argument "cannot open WHAT 'PATH'"
/// (`what` names the file's role, e.g. "workspace file"), "WHAT 'PATH' is not a
/// regular file" (a FIFO or device) or "... is larger than 268435456 bytes".
std::string ReadFile(const std::string& path, const char* what, bool stdin_dash = false);

/// graspd's message about a mesh uploaded from `path`, naming that file: graspd
/// parses the bytes as "<memory>.EXT" (grasp::MemoryMeshSource), which is
/// replaced by `path` wherever it occurs; a message without it gets
/// " (mesh file 'PATH')" appended.
std::string NameUploadedFile(const std::string& message, const std::string& path);

}  // namespace graspctl
