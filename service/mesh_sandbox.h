#pragma once
// Loading meshes that arrive with requests without trusting assimp with graspd's
// life: the assimp parse runs in a short-lived child process (graspd-mesh-parser)
// with resource limits, and the ObjectModel is built here from the child's
// triangle soup (ObjectModel::FromMeshSoup, which re-checks it). An input that
// makes assimp abort, crash, loop or allocate without bound costs the child only.
//
// The child is started with posix_spawn (no fork of the multi-threaded DDS
// process), in its own process group, with an empty signal mask, default signal
// dispositions and no descriptor but its stdin, stdout and stderr. It is always
// reaped before a call returns or throws. Calls are thread-safe; each starts its
// own child.

#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include "grasp/object_model.h"

namespace grasp::service {

/// Limits on one parse.
struct MeshSandboxLimits {
  /// RLIMIT_AS of the child, bytes; 0: none. The child itself needs ~100 MB.
  std::int64_t address_space_bytes{std::int64_t{4} << 30};
  /// RLIMIT_CPU of the child, whole seconds, >= 1.
  int cpu_seconds{20};
  /// Wall time from the start of the child to its reply, seconds; then it is killed.
  double wall_seconds{30.0};
  /// Largest reply accepted (a 1M-triangle soup is ~ 36 MB), bytes, >= 64.
  std::int64_t max_output_bytes{std::int64_t{256} << 20};
  /// The parser executable. Empty: $GRASPD_MESH_PARSER if set, else
  /// graspd-mesh-parser in the folder of this process's executable.
  std::string parser_path;
};

/// @throws std::invalid_argument naming the field and its value.
void ValidateMeshSandboxLimits(const MeshSandboxLimits& limits);

/// What to parse: bytes from a request (not copied: they must outlive the call),
/// or a file that the caller has already confined (e.g. with ResolveUnderRoot).
struct MeshSource {
  static MeshSource FromBytes(std::string_view bytes, std::string format_hint);
  static MeshSource FromFile(std::string path);
  /// The source name in reports and errors, as the in-process loaders give it:
  /// MemoryMeshSource(format_hint) for bytes, the path for a file.
  std::string Describe() const;

  bool is_file{false};
  std::string_view bytes;
  std::string format_hint;
  std::string path;
};

/// The sandbox could not be used at all (no parser executable, no pipes, spawn
/// failed): the service's fault, not the mesh's. Deliberately not a
/// std::runtime_error, which callers take for a bad mesh.
class MeshSandboxUnavailable : public std::exception {
 public:
  explicit MeshSandboxUnavailable(std::string message) : message_(std::move(message)) {}
  const char* what() const noexcept override { return message_.c_str(); }

 private:
  std::string message_;
};

/// The parse was stopped by its caller (`cancel` set): the child was killed.
/// Neither a bad mesh nor the sandbox's fault, so not a std::runtime_error.
class MeshParseCancelled : public std::exception {
 public:
  explicit MeshParseCancelled(std::string message) : message_(std::move(message)) {}
  const char* what() const noexcept override { return message_.c_str(); }

 private:
  std::string message_;
};

/// Parses `source` in the child and returns its soup, unchecked (FromMeshSoup
/// checks it). While the child runs, `cancel` (if not null) is looked at every
/// few milliseconds: once it is true the child is killed, reaped, and
/// MeshParseCancelled thrown (a service shutting down does not wait for a parse).
/// @throws what the in-process ReadMeshSoup/ReadMeshSoupFromMemory would, with the
///         same type and message, when the child reports it; std::runtime_error
///         "cannot load mesh 'SOURCE' for object 'NAME': mesh parser ..." when the
///         child crashed ("crashed (signal 6: Aborted)"), ran out of its address
///         space, CPU time ("exceeded its CPU limit of N s") or wall time
///         ("exceeded N s"), sent more than max_output_bytes or a malformed reply;
///         std::invalid_argument for bad limits; MeshSandboxUnavailable;
///         MeshParseCancelled.
MeshSoup ParseMeshInSandbox(const MeshSource& source, LengthUnit unit,
                            const MeshSandboxLimits& limits = {}, const std::string& name = "",
                            const std::atomic<bool>* cancel = nullptr);

/// The sandboxed ObjectModel::LoadMesh / LoadMeshFromMemory: the same model, the
/// same report and the same messages for every mesh the in-process loader
/// survives. @throws as ParseMeshInSandbox, then as ObjectModel::FromMeshSoup.
std::shared_ptr<const ObjectModel> LoadMeshSandboxed(const MeshSource& source, LengthUnit unit,
                                                     const SamplingOptions& sampling = {},
                                                     const std::string& name = "",
                                                     const MeshSandboxLimits& limits = {},
                                                     const std::atomic<bool>* cancel = nullptr);

/// The parser executable `limits` selects (see MeshSandboxLimits::parser_path).
/// @throws MeshSandboxUnavailable when this process's executable is unknown.
std::string FindMeshParser(const MeshSandboxLimits& limits);

}  // namespace grasp::service
