#pragma once
// graspd: serves grasp planning over DDS (see idl/graspd.idl for the topics).
//
// Threads: requests are taken by DDS listeners on the Cyclone thread that
// delivers them, checked and queued on a WorkerPool (or answered at once);
// workers load objects and plan, and write their own replies when the client's
// reply reader has matched; a reply thread sends the others once it has (or
// after reply_match_timeout), so that a new client's first reply is not lost.
// Run()'s thread publishes the status and shuts down.
// Every request is answered exactly once per (client id, request id): exceptions
// are caught once per request at this boundary and mapped to a status. (Save
// requests under the all-zero client id, refused per sample, and queued requests
// of a client that has left, not run: see the README.)

#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include "grasp/object_model.h"
#include "grasp/service_types.h"
#include "mesh_sandbox.h"

namespace grasp::service {

struct ServiceOptions {
  int domain_id{0};
  /// Workers; 0: the machine's hardware threads. With two or more, object
  /// requests (loads) run on at most threads - 1 of them at once, so that one
  /// is always free for plans.
  int threads{0};
  int queue_capacity{0};  ///< plans waiting for a worker, and as many object requests; 0: 4 per worker
  ServiceLimits limits;
  std::filesystem::path model_root;  ///< files may be loaded from below it only; empty: none
  int default_sample_count{20000};   ///< surface samples of loaded objects
  int max_sample_count{200000};
  /// Replies kept for retries: per client, and clients (a gone client's are dropped).
  int reply_cache_per_client{16};
  int reply_cache_clients{256};
  std::chrono::milliseconds reply_match_timeout{1000};
  std::chrono::milliseconds status_period{1000};
  /// Meshes loaded on request (and found in model folders at start-up) are parsed
  /// in a graspd-mesh-parser child under these limits, so a parser crash, hang or
  /// runaway allocation costs that request only.
  MeshSandboxLimits mesh_sandbox;
};

/// Validates options. @throws std::invalid_argument naming the field and value.
void ValidateServiceOptions(const ServiceOptions& options);

namespace internal {
class ServiceImpl;
}  // namespace internal

class Service {
 public:
  /// Creates the DDS entities and the workers.
  /// @throws std::invalid_argument (options), grasp::dds::DdsError.
  explicit Service(const ServiceOptions& options);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  /// Adds (or replaces) an object and publishes it in the catalogue: for the
  /// start-up objects. A load request never replaces one (BAD_REQUEST "object
  /// 'NAME' is already loaded; unload it first"). `source`, if not empty,
  /// overrides the report's source in the catalogue (e.g. a path relative to the
  /// model root). @throws std::invalid_argument when the name breaks the
  /// rule of CheckObjectName (object_names.h), or the catalogue is full.
  void AddObject(const std::string& name, std::shared_ptr<const ObjectModel> model,
                 const std::string& source = "");

  /// Serves until RequestStop(), then shuts down: running plans are cancelled
  /// (PlanRequest::cancel) and answered SHUTTING_DOWN at once, running mesh
  /// parses are killed and their loads answered SHUTTING_DOWN, requests still
  /// queued or arriving later are answered SHUTTING_DOWN, and the replies are
  /// flushed.
  void Run();

  /// Makes Run() return; thread-safe (not async-signal-safe: call it from a
  /// thread that waits for signals).
  void RequestStop();

  /// Number of worker threads in use.
  int threads() const;

 private:
  std::unique_ptr<internal::ServiceImpl> impl_;
};

}  // namespace grasp::service
