#pragma once
// grasp::Client: talks to graspd over DDS (topics and types in idl/graspd.idl).
//
// One Client owns one DomainParticipant; its client id is that participant's GUID.
// Calls are thread-safe and may overlap: each gets its own request id, and replies
// are routed back by (client id, request id). A call first waits for a service to
// match (request and reply topics in both directions), then sends; while no reply
// has come it re-sends the SAME request id every retry_interval, and at once when
// a service matches again after none was (a restarted service). graspd answers a
// repeated id from its reply cache, or ignores it while still serving it, so a
// retry never plans twice on one service.
//
// Several services on one domain: each request names one service (its service
// id, from graspd_status: the live one with the fewest requests queued and
// running, then the lowest id, chosen when services come or go and kept until
// then); the others ignore it, so exactly one answers.
// Before any status has arrived a request is addressed to any service (then the
// first reply is kept and duplicates are dropped). A service that leaves or
// loses its liveliness while serving a call fails the call with ServiceLostError
// (or the call moves to another service, see ClientOptions::fail_when_service_lost).
//
// Errors: a service's answer, good or bad, is returned in the reply's status and
// message (never thrown). Thrown are:
//  - grasp::TimeoutError when no service matched, or no reply came, in time;
//  - grasp::ServiceLostError when the serving service's liveliness was lost;
//  - std::invalid_argument when the call cannot be encoded (a name over its IDL
//    bound, more than 5 fingers, a mesh over 16 MiB), naming the field;
//  - grasp::dds::DdsError when Cyclone fails (e.g. the domain cannot be created).
//
// DDS configuration: when CYCLONEDDS_URI is unset the project's loopback
// configuration is used (see grasp::dds::EnsureDdsConfig()).

#include <chrono>
#include <future>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "grasp/service_types.h"

namespace grasp {

/// No service matched, or no reply arrived, within the call's timeout.
class TimeoutError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The service serving a pending call left or lost its liveliness (died, or
/// hangs) before it answered; for a call sent before any service's status was
/// known, every service matched then did (ClientOptions::fail_when_service_lost).
class ServiceLostError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ClientOptions {
  int domain_id{0};  ///< DDS domain of the service (0..kMaxDomainId, as graspd accepts)
  /// Interval after which a request still unanswered is sent again (same id).
  std::chrono::milliseconds retry_interval{std::chrono::seconds(5)};
  /// When the service serving a pending call leaves or loses its liveliness (a
  /// killed or hung service: once its participant's lease ends, LeaseDuration in
  /// the Cyclone config, 2 s in deploy's, 10 s by default): true: the call
  /// fails at once with ServiceLostError; false: it is re-sent to another live
  /// service as soon as there is one (e.g. the restarted service), until its
  /// timeout. Later calls go to live services either way.
  bool fail_when_service_lost{true};
};

namespace internal {
class ClientImpl;
}  // namespace internal

class Client {
 public:
  /// Creates the participant, topics, readers and writers.
  /// @throws std::invalid_argument for a domain_id outside 0..kMaxDomainId or a
  ///         retry_interval <= 0; grasp::dds::DdsError; std::runtime_error (no
  ///         DDS configuration).
  explicit Client(const ClientOptions& options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  /// This client's id (its participant's GUID), the key of its requests.
  Id16 client_id() const;

  /// Waits until a service is matched for planning and object requests in both
  /// directions. @returns false on timeout.
  bool WaitForService(std::chrono::milliseconds timeout);

  /// Sends a plan request and waits for its reply, at most `timeout` in all
  /// (matching included). Without a deadline in `call`, the service's default
  /// applies; pass a timeout longer than the deadline you ask for.
  /// @throws TimeoutError, ServiceLostError, std::invalid_argument (see above).
  PlanReply Plan(const PlanCall& call, std::chrono::milliseconds timeout);

  /// Plan() on another thread; the future holds the reply or the exception. The
  /// Client must outlive the future (wait for it before destroying the Client).
  /// Keep at most 16 plans outstanding: graspd keeps 32 unacknowledged replies
  /// per client and caches 16, so beyond that a reply can be lost (a timeout) and
  /// its retry planned again (README, topics). Fewer may already be answered
  /// BUSY: graspd queues at most ServiceInfo::queue_capacity / 2 plans (its plan
  /// lane; 4 per plan worker by default) besides those running, across all clients. BUSY is
  /// a reply, not retried here: retry later with a new call.
  std::future<PlanReply> PlanAsync(const PlanCall& call, std::chrono::milliseconds timeout);

  /// Sends a load or unload request and waits for its reply.
  /// @throws TimeoutError, ServiceLostError, std::invalid_argument (see above).
  ObjectReply Object(const ObjectCall& call, std::chrono::milliseconds timeout);
  /// Conveniences over Object().
  ObjectReply LoadPrimitive(const std::string& name, const std::string& spec,
                            std::chrono::milliseconds timeout);
  ObjectReply Unload(const std::string& name, std::chrono::milliseconds timeout);

  /// The catalogue: every object of every live service (ObjectInfo::service_id
  /// says which; a name loaded on two services appears twice), sorted by name,
  /// then service. Waits up to `timeout` for a service's status and then until
  /// the catalogue holds at least as many objects as the statuses count (its
  /// transient-local history arrives after matching); returns what is known then
  /// (possibly nothing). Plan() and Unload() go to a live service holding the
  /// object when one is known, and so does a load of a name one holds (which
  /// refuses it: one name, one object).
  std::vector<ObjectInfo> Objects(std::chrono::milliseconds timeout);

  /// The latest status of each live service, waiting up to `timeout` for at least
  /// one. Empty when none answered.
  std::vector<ServiceInfo> Services(std::chrono::milliseconds timeout);

  /// True while at least one service's status writer is alive under its
  /// liveliness lease (false soon after a service dies or stops).
  bool ServiceAlive() const;

 private:
  std::unique_ptr<internal::ClientImpl> impl_;
};

}  // namespace grasp
