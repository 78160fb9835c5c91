#include "model_paths.h"

#include "grasp/object_model.h"

#include <algorithm>
#include <map>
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
  // Component-wise prefix test: "/models-evil" must not pass for root "/models".
  const auto under = [](const fs::path& base, const fs::path& path) {
    const auto [base_end, path_it] = std::mismatch(base.begin(), base.end(), path.begin(), path.end());
    return base_end == base.end() && path_it != path.end();
  };
  const std::invalid_argument outside("source '" + requested + "' is outside the model root");
  // Decided on the text first (under the root as given or as resolved), so that
  // a path out of the root gets one answer whether or not it exists: a client
  // cannot probe the host's files...
  const fs::path lexical = joined.lexically_normal();
  const auto same = [](const fs::path& a, const fs::path& b) {
    return a.lexically_normal().lexically_relative(b.lexically_normal()) == ".";
  };
  if (same(lexical, canonical_root) || same(lexical, root)) {
    throw std::invalid_argument("source '" + requested + "' is the model root itself, not a file under it");
  }
  if (!under(canonical_root, lexical) && !under(root.lexically_normal(), lexical)) throw outside;
  const fs::path target = fs::canonical(joined, ec);
  if (ec) throw std::invalid_argument("source '" + requested + "': no such file under the model root");
  // ... then on the file, whose symbolic links may lead out.
  if (!under(canonical_root, target)) throw outside;
  if (!fs::is_regular_file(target, ec)) {
    throw std::invalid_argument("source '" + requested + "' is not a regular file");
  }
  return target;
}

bool IsMeshFile(const fs::path& path) { return IsMeshFileExtension(path.extension().string()); }

namespace {
// The regular files directly in `folder`, sorted; symbolic links that lead
// nowhere (a model share not mounted) in `dangling`, sorted, if given.
std::vector<fs::path> ListFiles(const fs::path& folder, std::vector<fs::path>* dangling = nullptr) {
  std::error_code ec;
  fs::directory_iterator it(folder, ec);
  if (ec) throw std::invalid_argument("models folder '" + folder.string() + "': " + ec.message());
  std::vector<fs::path> out;
  for (const fs::directory_entry& entry : it) {
    if (entry.is_regular_file(ec)) {
      out.push_back(entry.path());
    } else if (dangling != nullptr && entry.is_symlink(ec) && !fs::exists(entry.path(), ec)) {
      dangling->push_back(entry.path());
    }
  }
  std::sort(out.begin(), out.end());
  if (dangling != nullptr) std::sort(dangling->begin(), dangling->end());
  return out;
}
}  // namespace

std::vector<fs::path> ListMeshFiles(const fs::path& folder) {
  std::vector<fs::path> out = ListFiles(folder);
  out.erase(std::remove_if(out.begin(), out.end(), [](const fs::path& p) { return !IsMeshFile(p); }), out.end());
  return out;
}

ModelFolder ListModelFolder(const fs::path& folder) {
  ModelFolder out;
  std::map<std::string, std::size_t> by_stem;  // name -> index into out.stems
  std::vector<fs::path> dangling;
  const std::vector<fs::path> files = ListFiles(folder, &dangling);
  for (const fs::path& link : dangling) {
    std::error_code ec;  // (gone since it was listed: named all the same)
    const fs::path target = fs::read_symlink(link, ec);
    out.skipped.push_back("skipped '" + link.string() + "': a symbolic link to '" + target.string() +
                          "', which does not exist");
  }
  for (const fs::path& file : files) {
    if (!IsMeshFile(file)) {
      out.skipped.push_back("skipped '" + file.string() + "': not a mesh format graspd reads");
      continue;
    }
    const std::string stem = file.stem().string();
    const auto [it, inserted] = by_stem.try_emplace(stem, out.stems.size());
    if (inserted) out.stems.push_back(ModelFolder::Stem{stem, {}});
    out.stems[it->second].files.push_back(file);
  }
  return out;
}

}  // namespace grasp::service
