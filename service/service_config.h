#pragma once
// graspd's command line and configuration file.
//
//   graspd [--config FILE] [--models DIR] [--object NAME=SPEC]... [--domain ID] [--threads N]
//
// The configuration file is JSON (unknown keys are errors):
//   {
//     "domain": 0,                 // DDS domain id
//     "threads": 0,                // planner workers; 0: one per hardware thread
//     "queue_capacity": 0,         // queued requests before BUSY; 0: 4 per worker
//     "model_root": "models",      // files may be loaded on request from below it only;
//                                  //   relative to the configuration file's folder
//     "load_model_root": false,    // also load every mesh file directly in model_root
//     "models_unit": "m",          // unit of the mesh files loaded from folders: m, cm, mm
//     "sample_count": 20000,       // surface samples per object
//     "objects": [{"name": "mug", "spec": "mug.stl:scale=mm"},
//                 {"name": "ball", "spec": "sphere:radius=0.04"}],
//                                  // relative mesh paths are taken from model_root
//     "limits": {"max_sets": 1000000, "max_time_budget_ms": 30000,
//                "default_deadline_ms": 10000, "max_deadline_ms": 60000,
//                "max_top_k": 64, "max_mesh_bytes": 16777216, "max_objects": 256}
//   }
// Command-line options override the file. --models DIR loads every file in DIR
// that assimp reads (ListModelFolder: name = file stem, the first of a stem that loads) and
// makes DIR the model root unless the file set one.

#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

#include "graspd_service.h"

namespace grasp::service {

/// Where a start-up object was named, for messages.
enum class ObjectOrigin { kConfigFile, kCommandLine };

struct StartupObject {
  std::string name;
  std::string spec;  ///< as grasp::ObjectModel::FromSpec; mesh paths already resolved
  ObjectOrigin origin{ObjectOrigin::kCommandLine};
  /// The entry as the user wrote it: "config.objects[1]" or "--object NAME=SPEC".
  std::string where;
};

struct GraspdConfig {
  ServiceOptions service;
  std::vector<StartupObject> objects;
  std::vector<std::filesystem::path> model_folders;  ///< load every mesh file in each
  LengthUnit models_unit{LengthUnit::kMetre};
  bool help{false};
};

/// The usage text.
const char* GraspdUsage();

/// Parses the command line (argv[0] excluded), reading --config's file.
/// @throws std::invalid_argument naming the option, key or value at fault, an
/// object name that breaks the name rule or is given twice (CheckObjectNames).
GraspdConfig ParseGraspdArgs(const std::vector<std::string>& args);

/// Applies a configuration document to `config`; `base` is the folder relative
/// paths are resolved from. @throws std::invalid_argument naming the key.
void ApplyConfigJson(const std::string& text, const std::filesystem::path& base, GraspdConfig& config);

/// @throws std::invalid_argument naming the entry when an object's name breaks
/// the rule of CheckObjectName (object_names.h), or when two of config.objects
/// share a name: "object
/// 'a' is named twice in the configuration file (config.objects[0] and
/// config.objects[1])", "... twice on the command line (--object a=... and
/// --object a=...)" or "... both in the configuration file (...) and on the
/// command line (...)".
void CheckObjectNames(const GraspdConfig& config);

/// Loads the start-up objects (folders, then the file's and --object's) into
/// `service`; every mesh is parsed in the mesh sandbox, under its limits. Two
/// explicit objects of one name are an error (CheckObjectNames), raised before
/// anything is loaded. A folder's unreadable mesh, a file whose stem breaks the
/// name rule or is already taken and a file of no mesh format are skipped with a
/// warning on stderr naming it (control characters escaped); an explicit object
/// that fails to load is an error. Once `*cancel` is set (a signal during
/// start-up) it returns early: the mesh being parsed is killed, and the objects
/// not yet loaded are left out.
/// @throws std::invalid_argument or std::runtime_error naming the object;
///         MeshSandboxUnavailable when an explicit mesh cannot be parsed at all
///         (no parser executable).
void LoadStartupObjects(const GraspdConfig& config, Service& service,
                        const std::atomic<bool>* cancel = nullptr);

}  // namespace grasp::service
