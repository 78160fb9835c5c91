#pragma once
// Reading the files graspctl's verbs take (workspaces, meshes, grasp lists).

#include <string>

namespace graspctl {

/// The whole file at `path` as bytes; "-" reads standard input when
/// `stdin_dash` is set. @throws std::invalid_argument "cannot open WHAT 'PATH'"
/// (`what` names the file's role, e.g. "workspace file").
std::string ReadFile(const std::string& path, const char* what, bool stdin_dash = false);

/// graspd's message about a mesh uploaded from `path`, naming that file: graspd
/// parses the bytes as "<memory>.EXT" (grasp::MemoryMeshSource), which is
/// replaced by `path` wherever it occurs; a message without it gets
/// " (mesh file 'PATH')" appended.
std::string NameUploadedFile(const std::string& message, const std::string& path);

}  // namespace graspctl
