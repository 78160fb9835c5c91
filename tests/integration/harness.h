#pragma once
// Helpers of the multi-process integration tests: private DDS domain ids, graspd
// child processes that cannot outlive a test, running graspctl, and a reply spy
// that counts every reply on the wire.
//
// Every process started here, and this process itself, use the project's
// loopback DDS configuration (deploy/cyclonedds-loopback.xml): CYCLONEDDS_URI is
// set explicitly, never inherited.

#include "test_client.h"  // WaitForStatus, WaitForObjects
#include "test_domain.h"  // ClaimTestDomain
#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "graspd.h"
#include "grasp/client.h"
#include "grasp/service_types.h"

namespace grasp::testing {

/// file://.../deploy/cyclonedds-loopback.xml of the source tree.
std::string ProjectDdsUri();

/// Sets CYCLONEDDS_URI of this process to ProjectDdsUri(); call before any DDS
/// entity exists (the fixtures do it in SetUp).
void UseProjectDdsConfig();


/// A scratch folder under /tmp, removed on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  /// Writes `content` to path()/name and returns the full path.
  std::filesystem::path Write(const std::string& name, const std::string& content) const;

 private:
  std::filesystem::path path_;
};

/// A child process (fork + exec) that dies with its parent (PR_SET_PDEATHSIG) and
/// is SIGKILLed and reaped on destruction if still running. stdout and stderr go
/// to a log file, printed by the destructor when the current test has failed.
class ChildProcess {
 public:
  /// Starts `argv` (argv[0] is the executable's path) with this process's
  /// environment plus CYCLONEDDS_URI=ProjectDdsUri(). @throws std::runtime_error.
  explicit ChildProcess(std::vector<std::string> argv, const std::string& log_name = "child");
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const { return pid_; }
  bool running() const { return !status_.has_value(); }
  void Signal(int signal) const;
  /// Waits up to `timeout` for the process to exit. @returns its wait status
  /// (see WIFEXITED) or nullopt if still running.
  std::optional<int> WaitExit(std::chrono::milliseconds timeout);
  /// What the process wrote to stdout and stderr so far.
  std::string Log() const;

 private:
  pid_t pid_{-1};
  std::optional<int> status_;
  std::filesystem::path log_path_;
};

/// Path of the graspd and graspctl executables (compile definitions).
std::string GraspdPath();
std::string GraspctlPath();

/// The bundled demo objects in graspd's --object NAME=SPEC form: the paper's
/// cylinder and sphere.
inline const char* kCylinderSpec = "cylinder:radius=0.3,height=1.0";
inline const char* kSphereSpec = "sphere:radius=0.5";

/// Starts graspd on `domain` with `extra` arguments (e.g. {"--object",
/// "cylinder=cylinder:radius=0.3,height=1.0"}).
std::unique_ptr<ChildProcess> StartGraspd(int domain, const std::vector<std::string>& extra);

struct CommandResult {
  int exit_code{-1};  ///< -1 when killed by a signal (or on the time limit)
  std::string out, err;
};

/// Runs graspctl with `args`, waits at most `limit` (then SIGKILL).
CommandResult RunGraspctl(const std::vector<std::string>& args,
                          std::chrono::milliseconds limit = std::chrono::seconds(60));

/// An ASCII STL of the axis-aligned cube [0, size]^3 (12 triangles, outward facets).
std::string CubeStl(double size);

/// Counts every PlanReply and ObjectReply on a domain, by (client id, request id),
/// through its own participant. Create it before the requests it should see, and
/// WaitForService() so that graspd's reply writers have matched it.
/// It can also send raw plan requests, as a foreign client that ignores the IDL's
/// bounds might, with its participant's GUID as client id.
class ReplySpy {
 public:
  using Key = std::pair<Id16, std::uint64_t>;
  explicit ReplySpy(int domain);
  ~ReplySpy();
  ReplySpy(const ReplySpy&) = delete;
  ReplySpy& operator=(const ReplySpy&) = delete;

  /// Waits until a plan-reply and an object-reply writer, and a plan-request
  /// reader, are matched.
  bool WaitForService(std::chrono::milliseconds timeout);
  /// The client id of the raw requests.
  Id16 id() const;
  /// Encodes `call` as request `request_id`, lets `tamper` change the sample,
  /// and writes it. @throws grasp::dds::DdsError when Cyclone refuses the sample.
  void SendRawPlanRequest(std::uint64_t request_id, const PlanCall& call,
                          const std::function<void(graspd_PlanRequest&)>& tamper);
  /// Takes what has arrived.
  void Drain();
  /// Drains until `client` has at least `expected` replies or `timeout` passes.
  void WaitForReplies(const Id16& client, std::size_t expected, std::chrono::milliseconds timeout);
  /// Statuses of every reply seen per request of `client`.
  std::map<std::uint64_t, std::vector<ReplyStatus>> RepliesTo(const Id16& client) const;
  std::size_t CountTo(const Id16& client) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasp::testing
