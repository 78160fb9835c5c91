#include "model_paths.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <stdexcept>
#include <system_error>

namespace grasp::service {

namespace fs = std::filesystem;

fs::path ResolveUnderRoot(const fs::path& root, const std::string& requested) {
  if (root.empty()) {
    throw std::invalid_argument("source '" + requested +
                                "': loading files is disabled (the service has no model root)");
  }
  if (requested.empty()) throw std::invalid_argument("source: empty file path");
  std::error_code ec;
  const fs::path canonical_root = fs::canonical(root, ec);
  if (ec) throw std::invalid_argument("model root '" + root.string() + "' is not accessible: " + ec.message());
  const fs::path joined = fs::path(requested).is_absolute() ? fs::path(requested) : canonical_root / requested;
  const fs::path target = fs::canonical(joined, ec);
  if (ec) throw std::invalid_argument("source '" + requested + "': no such file under the model root");
  // Component-wise prefix test: "/models-evil" must not pass for root "/models".
  const auto [root_end, target_it] =
      std::mismatch(canonical_root.begin(), canonical_root.end(), target.begin(), target.end());
  if (root_end != canonical_root.end() || target_it == target.end()) {
    throw std::invalid_argument("source '" + requested + "' is outside the model root");
  }
  if (!fs::is_regular_file(target, ec)) {
    throw std::invalid_argument("source '" + requested + "' is not a regular file");
  }
  return target;
}

bool IsMeshFile(const fs::path& path) {
  static constexpr std::array<const char*, 9> kExtensions = {".stl", ".obj", ".ply", ".off", ".dae",
                                                             ".fbx", ".3ds", ".gltf", ".glb"};
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return std::find(kExtensions.begin(), kExtensions.end(), ext) != kExtensions.end();
}

std::vector<fs::path> ListMeshFiles(const fs::path& folder) {
  std::error_code ec;
  fs::directory_iterator it(folder, ec);
  if (ec) throw std::invalid_argument("models folder '" + folder.string() + "': " + ec.message());
  std::vector<fs::path> out;
  for (const fs::directory_entry& entry : it) {
    if (entry.is_regular_file(ec) && IsMeshFile(entry.path())) out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace grasp::service
