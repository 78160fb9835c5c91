#include "service_config.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "log_line.h"
#include "model_paths.h"
#include "object_names.h"
#include "grasp/workspace_json.h"

namespace grasp::service {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

int ParseInt(const std::string& text, const std::string& option) {
  try {
    std::size_t used = 0;
    const long value = std::stol(text, &used);
    if (used != text.size()) throw std::invalid_argument(text);
    if (value < -1000000 || value > 1000000) throw std::out_of_range(text);
    return static_cast<int>(value);
  } catch (const std::logic_error&) {
    throw std::invalid_argument(option + ": '" + text + "' is not an integer");
  }
}

// ParseLengthUnit, its message prefixed with the field (config key or option).
LengthUnit ParseUnitField(const std::string& text, const std::string& field) {
  try {
    return ParseLengthUnit(text);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(field + ": " + e.what());
  }
}

// A relative mesh path in a spec is taken from `base`; a spec that looks like a
// mistyped primitive (and names no file there) is left for FromSpec to name.
std::string ResolveSpec(const std::string& spec, const fs::path& base) {
  if (IsPrimitiveSpec(spec) || spec.empty() || base.empty() || fs::path(spec).is_absolute()) return spec;
  std::error_code ec;
  if (LooksLikePrimitiveSpec(spec) && !fs::exists(base / spec, ec)) return spec;
  return (base / spec).string();
}

// The value of `key`, checked for its type (and an integer's range) first: the
// JSON library's own messages are cryptic, and a double such as 1e30 converted
// to an integer is not the value the user wrote.
template <typename T>
T Get(const json& object, const char* key, const std::string& where) {
  const std::string field = where + "." + key;
  if (!object.contains(key)) throw std::invalid_argument(field + ": missing");
  const json& v = object.at(key);
  const auto fail = [&](const std::string& kind) {
    throw std::invalid_argument(field + ": " + grasp::internal::DescribeJson(v) + " is not " + kind);
  };
  if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) fail("true or false");
    return v.get<bool>();
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (!v.is_string()) fail("a string");
    return v.get<std::string>();
  } else if constexpr (std::is_integral_v<T>) {
    const std::string range = "an integer in " + std::to_string(std::numeric_limits<T>::min()) + ".." +
                              std::to_string(std::numeric_limits<T>::max());
    if (v.is_number_unsigned()) {
      if (v.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<T>::max())) fail(range);
    } else if (v.is_number_integer()) {
      const std::int64_t i = v.get<std::int64_t>();
      if (i < static_cast<std::int64_t>(std::numeric_limits<T>::min()) ||
          i > static_cast<std::int64_t>(std::numeric_limits<T>::max())) {
        fail(range);
      }
    } else if (v.is_number_float()) {
      // 1e6 is an integer written as a double; 1e30 and 0.5 are not.
      const double d = v.get<double>();
      if (!(d == std::floor(d)) || !(d >= static_cast<double>(std::numeric_limits<T>::min())) ||
          !(d < -static_cast<double>(std::numeric_limits<T>::min()))) {  // 2^31 or 2^63: exact
        fail(range);
      }
      return static_cast<T>(d);
    } else {
      fail(range);
    }
    return v.get<T>();
  } else {
    static_assert(std::is_floating_point_v<T>);
    if (!v.is_number()) fail("a number");
    return v.get<T>();
  }
}

void CheckKeys(const json& object, const std::vector<std::string>& allowed, const std::string& where) {
  if (!object.is_object()) throw std::invalid_argument(where + " must be a JSON object");
  for (auto it = object.begin(); it != object.end(); ++it) {
    if (std::find(allowed.begin(), allowed.end(), it.key()) == allowed.end()) {
      throw std::invalid_argument(where + ": unknown key '" + it.key() + "'");
    }
  }
}

}  // namespace

const char* GraspdUsage() {
  return "usage: graspd [--config FILE] [--models DIR] [--models-unit mm|cm|m] [--object NAME=SPEC]...\n"
         "              [--domain ID] [--threads N]\n"
         "  --config FILE       JSON configuration: objects, limits, model root (see the README)\n"
         "  --models DIR        load every file in DIR that assimp reads (name = file stem; of\n"
         "                      files sharing a stem, the first in sorted order that loads); DIR\n"
         "                      becomes the model root for load requests unless the\n"
         "                      configuration sets one\n"
         "  --models-unit U     unit of the models folders' files (default m, or the config's)\n"
         "  --object NAME=SPEC  load an object: PATH[:scale=mm|cm|m], sphere:radius=R,\n"
         "                      cylinder:radius=R,height=H or box:x=X,y=Y,z=Z (metres)\n"
         "  --domain ID         DDS domain id (default 0)\n"
         "  --threads N         planner workers (default: one per hardware thread)\n"
         "DDS: CYCLONEDDS_URI if set, else the project's loopback configuration.\n"
         "SIGINT or SIGTERM stops the service cleanly.\n";
}

void ApplyConfigJson(const std::string& text, const fs::path& base, GraspdConfig& config) {
  const json doc = grasp::internal::ParseJsonWithoutDuplicateKeys(text, "config");
  CheckKeys(doc,
            {"domain", "threads", "queue_capacity", "model_root", "load_model_root", "models_unit", "sample_count",
             "objects", "limits", "mesh_sandbox"},
            "config");
  ServiceOptions& s = config.service;
  if (doc.contains("domain")) s.domain_id = Get<int>(doc, "domain", "config");
  if (doc.contains("threads")) s.threads = Get<int>(doc, "threads", "config");
  if (doc.contains("queue_capacity")) s.queue_capacity = Get<int>(doc, "queue_capacity", "config");
  if (doc.contains("sample_count")) s.default_sample_count = Get<int>(doc, "sample_count", "config");
  if (doc.contains("models_unit")) {
    config.models_unit = ParseUnitField(Get<std::string>(doc, "models_unit", "config"), "config.models_unit");
  }
  if (doc.contains("model_root")) {
    const fs::path root(Get<std::string>(doc, "model_root", "config"));
    s.model_root = root.is_absolute() ? root : base / root;
  }
  if (doc.contains("load_model_root") && Get<bool>(doc, "load_model_root", "config")) {
    if (s.model_root.empty()) throw std::invalid_argument("config.load_model_root: no model_root given");
    config.model_folders.push_back(s.model_root);
  }
  if (doc.contains("objects")) {
    const json& objects = doc.at("objects");
    if (!objects.is_array()) throw std::invalid_argument("config.objects must be an array");
    for (std::size_t i = 0; i < objects.size(); ++i) {
      const std::string where = "config.objects[" + std::to_string(i) + "]";
      CheckKeys(objects[i], {"name", "spec"}, where);
      const auto name = Get<std::string>(objects[i], "name", where);
      const auto spec = Get<std::string>(objects[i], "spec", where);
      if (name.empty()) throw std::invalid_argument(where + ".name is empty");
      config.objects.push_back(
          {name, ResolveSpec(spec, s.model_root.empty() ? base : s.model_root), ObjectOrigin::kConfigFile, where});
    }
  }
  if (doc.contains("mesh_sandbox")) {
    // Raised for large trusted meshes (every mesh, named or not, is parsed there).
    const json& m = doc.at("mesh_sandbox");
    const std::string w = "config.mesh_sandbox";
    CheckKeys(m, {"address_space_bytes", "cpu_seconds", "wall_seconds", "max_output_bytes"}, w);
    MeshSandboxLimits& sandbox = s.mesh_sandbox;
    if (m.contains("address_space_bytes")) sandbox.address_space_bytes = Get<std::int64_t>(m, "address_space_bytes", w);
    if (m.contains("cpu_seconds")) sandbox.cpu_seconds = Get<int>(m, "cpu_seconds", w);
    if (m.contains("wall_seconds")) sandbox.wall_seconds = Get<double>(m, "wall_seconds", w);
    if (m.contains("max_output_bytes")) sandbox.max_output_bytes = Get<std::int64_t>(m, "max_output_bytes", w);
  }
  if (doc.contains("limits")) {
    const json& l = doc.at("limits");
    CheckKeys(l,
              {"max_sets", "max_time_budget_ms", "default_deadline_ms", "max_deadline_ms", "max_top_k",
               "max_mesh_bytes", "max_objects"},
              "config.limits");
    ServiceLimits& lim = s.limits;
    const std::string w = "config.limits";
    if (l.contains("max_sets")) lim.max_sets = Get<std::int64_t>(l, "max_sets", w);
    if (l.contains("max_time_budget_ms")) lim.max_time_budget_ms = Get<double>(l, "max_time_budget_ms", w);
    if (l.contains("default_deadline_ms")) lim.default_deadline_ms = Get<double>(l, "default_deadline_ms", w);
    if (l.contains("max_deadline_ms")) lim.max_deadline_ms = Get<double>(l, "max_deadline_ms", w);
    if (l.contains("max_top_k")) lim.max_top_k = Get<int>(l, "max_top_k", w);
    if (l.contains("max_mesh_bytes")) lim.max_mesh_bytes = Get<std::int64_t>(l, "max_mesh_bytes", w);
    if (l.contains("max_objects")) lim.max_objects = Get<int>(l, "max_objects", w);
  }
}

// "object 'a' is named twice on the command line (--object a=... and --object a=...)".
namespace {
std::string NamedTwice(const StartupObject& first, const StartupObject& second) {
  const auto place = [](ObjectOrigin origin) {
    return origin == ObjectOrigin::kConfigFile ? "in the configuration file" : "on the command line";
  };
  const auto entry = [](const StartupObject& object) {
    return EscapeControls(object.where.empty() ? "'" + object.spec + "'" : object.where);
  };
  std::string message = "object '" + first.name + "' is named ";
  if (first.origin == second.origin) {
    message += std::string("twice ") + place(first.origin) + " (" + entry(first) + " and " + entry(second) + ")";
  } else {
    message += std::string("both ") + place(first.origin) + " (" + entry(first) + ") and " +
               place(second.origin) + " (" + entry(second) + ")";
  }
  return message + "; give each object a name of its own";
}
}  // namespace

void CheckObjectNames(const GraspdConfig& config) {
  std::map<std::string, const StartupObject*> seen;
  for (const StartupObject& object : config.objects) {
    CheckObjectName(object.name, object.where.empty() ? "name" : EscapeControls(object.where) + ": name");
    const auto [it, inserted] = seen.emplace(object.name, &object);
    if (!inserted) throw std::invalid_argument(NamedTwice(*it->second, object));
  }
}

GraspdConfig ParseGraspdArgs(const std::vector<std::string>& args) {
  GraspdConfig config;
  // The file first, so that the command line overrides it wherever it appears.
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] != "--config") continue;
    if (i + 1 >= args.size()) throw std::invalid_argument("--config needs a FILE");
    const fs::path file(args[i + 1]);
    std::ifstream in(file);
    if (!in) throw std::invalid_argument("--config: cannot read '" + file.string() + "'");
    std::stringstream text;
    text << in.rdbuf();
    ApplyConfigJson(text.str(), fs::absolute(file).parent_path(), config);
  }
  const bool root_from_config = !config.service.model_root.empty();
  std::set<std::string> given;  // options that take one value: a second is an error, not an override
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if ((arg == "--domain" || arg == "--threads" || arg == "--models-unit") && !given.insert(arg).second) {
      throw std::invalid_argument(arg + " is given twice");
    }
    const auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) throw std::invalid_argument(arg + " needs a value");
      return args[++i];
    };
    if (arg == "--help" || arg == "-h") {
      config.help = true;
    } else if (arg == "--config") {
      ++i;  // read above
    } else if (arg == "--models") {
      const fs::path dir(value());
      config.model_folders.push_back(dir);
      if (!root_from_config && config.service.model_root.empty()) config.service.model_root = dir;
    } else if (arg == "--models-unit") {
      config.models_unit = ParseUnitField(value(), "--models-unit");
    } else if (arg == "--object") {
      const std::string& v = value();
      const std::size_t eq = v.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == v.size()) {
        throw std::invalid_argument("--object '" + v + "' is not NAME=SPEC");
      }
      config.objects.push_back({v.substr(0, eq), v.substr(eq + 1), ObjectOrigin::kCommandLine, "--object " + v});
    } else if (arg == "--domain") {
      config.service.domain_id = ParseInt(value(), "--domain");
    } else if (arg == "--threads") {
      config.service.threads = ParseInt(value(), "--threads");
      if (config.service.threads < 1) throw std::invalid_argument("--threads " + args[i] + " must be >= 1");
    } else {
      throw std::invalid_argument("unknown option '" + arg + "'");
    }
  }
  ValidateServiceOptions(config.service);
  CheckObjectNames(config);
  return config;
}

namespace {
// A mesh's catalogue source: its path relative to the model root when below it
// (as for meshes loaded on request), else as given.
std::string CatalogueSource(const fs::path& file, const fs::path& root) {
  if (root.empty()) return file.string();
  std::error_code ec;
  const fs::path relative = fs::relative(file, root, ec);
  return ec || relative.empty() || *relative.begin() == ".." ? file.string() : relative.string();
}

void Warn(const std::string& text) { WriteLogLine("warning: " + text); }

}  // namespace

void LoadStartupObjects(const GraspdConfig& config, Service& service, const std::atomic<bool>* cancel) {
  const auto cancelled = [cancel] { return cancel != nullptr && cancel->load(); };
  SamplingOptions sampling;
  sampling.count = config.service.default_sample_count;
  const fs::path root = config.service.model_root;
  // Checked first: a clash should not wait for a folder's meshes to load.
  CheckObjectNames(config);
  // A name is loaded once: the first folder's file of a stem wins over later
  // folders', and an object named explicitly (config or --object) over any file.
  std::map<std::string, std::string> from_folders;  // name -> file
  for (const fs::path& folder : config.model_folders) {
    const ModelFolder listing = ListModelFolder(folder);
    // File names are anyone's: control characters in them are shown, not written.
    for (const std::string& line : listing.skipped) Warn(EscapeControls(line));
    for (const ModelFolder::Stem& stem : listing.stems) {
      const std::string& name = stem.name;
      if (const auto it = from_folders.find(name); it != from_folders.end()) {
        for (const fs::path& file : stem.files) {
          Warn("skipped '" + EscapeControls(file.string()) + "': object '" + EscapeControls(name) +
               "' is already loaded from '" + EscapeControls(it->second) + "'");
        }
        continue;
      }
      try {
        CheckObjectName(name);  // before the parse, which a bad name would waste
      } catch (const std::exception& e) {
        for (const fs::path& file : stem.files) {
          Warn("skipped '" + EscapeControls(file.string()) + "': " + EscapeControls(e.what()));
        }
        continue;
      }
      // The stem's files in order until one loads; those after it are named.
      for (const fs::path& file : stem.files) {
        if (cancelled()) return;
        if (const auto it = from_folders.find(name); it != from_folders.end()) {
          Warn("skipped '" + EscapeControls(file.string()) + "': object '" + EscapeControls(name) +
               "' is loaded from '" + EscapeControls(fs::path(it->second).filename().string()) + "'");
          continue;
        }
        try {
          // Whatever lies in a models folder is parsed in the sandbox, as uploads are.
          service.AddObject(name,
                            LoadMeshSandboxed(MeshSource::FromFile(file.string()), config.models_unit, sampling,
                                              name, config.service.mesh_sandbox, cancel),
                            CatalogueSource(file, root));
          from_folders.emplace(name, file.string());
        } catch (const MeshParseCancelled&) {
          return;
        } catch (const std::exception& e) {
          const bool more = file != stem.files.back();
          Warn("skipped '" + EscapeControls(file.string()) + "': " + EscapeControls(e.what()) +
               (more ? " (trying the next file of stem '" + EscapeControls(name) + "')" : std::string()));
        }
      }
    }
  }
  for (const StartupObject& object : config.objects) {
    if (cancelled()) return;
    if (const auto it = from_folders.find(object.name); it != from_folders.end()) {
      Warn("object '" + object.name + "' (" + EscapeControls(object.spec) + ") replaces '" +
           EscapeControls(it->second) + "' from the models folder");
    }
    try {
      if (IsPrimitiveSpec(object.spec)) {
        service.AddObject(object.name, ObjectModel::FromSpec(object.spec, sampling, object.name), object.spec);
      } else {
        // Meshes named explicitly are parsed in the sandbox too: a file that hangs
        // assimp is stopped by its time limit or by one signal.
        const MeshSpec mesh = ParseMeshSpec(object.spec);
        service.AddObject(object.name,
                          LoadMeshSandboxed(MeshSource::FromFile(mesh.path), mesh.unit, sampling, object.name,
                                            config.service.mesh_sandbox, cancel),
                          CatalogueSource(object.spec, root));
      }
    } catch (const MeshParseCancelled&) {
      return;
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("object '" + object.name + "': " + e.what());
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("object '" + object.name + "': " + e.what());
    }
  }
}

}  // namespace grasp::service
