#pragma once
// graspd's request and reply types as seen by C++ code on either side of DDS.
// They mirror idl/graspd.idl (which documents every field's units and frames) and
// reuse the core's PlanRequest, PlanResult and ObjectReport.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "grasp/object_model.h"
#include "grasp/planner.h"

namespace grasp {

/// 16 octets: a client's participant GUID, an object id or a service id.
using Id16 = std::array<std::uint8_t, 16>;

/// Outcome of a request (graspd::Status).
enum class ReplyStatus {
  kOk,
  kBusy,              ///< the service's queue was full
  kUnknownObject,     ///< no object of that name
  kBadRequest,        ///< the message names the field and value
  kDeadlineExceeded,  ///< the deadline passed before the request could be served
  kShuttingDown,      ///< the service is stopping
  kInternalError,
};

/// "OK", "BUSY", "UNKNOWN_OBJECT", "BAD_REQUEST", "DEADLINE_EXCEEDED",
/// "SHUTTING_DOWN", "INTERNAL_ERROR".
std::string_view ToString(ReplyStatus status);

/// The catalogue's object id of `name` held by the service `service_id`: 128-bit
/// FNV-1a of the service id's 16 octets followed by the UTF-8 name, most
/// significant octet first (so that any client, in any language, can compute it).
Id16 ObjectIdOf(const Id16& service_id, std::string_view name);

/// A plan request as sent to graspd.
struct PlanCall {
  std::string object;     ///< catalogue name
  /// Not sent, so the service's own: `threads` (ignored: the service sizes its
  /// pool). Refused by the encoder unless at their defaults: `hard_limit_ms`
  /// (deadline_ms is graspd's hard limit), `cancel`, `geometric`. X_PO's
  /// rotation must be a rotation (ValidatePlanningRotation): the wire carries a
  /// quaternion, which any other matrix would silently become.
  PlanRequest request;
  double deadline_ms{0};  ///< longest time from receipt to reply; <= 0: service default
  /// How request.max_sets meets the serving service's limits.max_sets, applied
  /// when the client addresses the request to it (to any service: the smallest
  /// limit of the running ones; none known: max_sets as set).
  enum class SetLimit {
    kAsSet,        ///< sent as set (a service with a lower limit answers BAD_REQUEST)
    kAtMostLimit,  ///< lowered to the limit when above it (a default, not a demand)
    kLimit,        ///< the limit itself: with a time budget, as many sets as time allows
  };
  SetLimit set_limit{SetLimit::kAsSet};
};

/// The catalogue object a plan ran on (graspd::PlannedObject): a name unloaded or
/// reloaded while the plan ran names another object, or none, by then.
struct PlannedObject {
  std::uint64_t revision{0};  ///< ObjectInfo::revision of that object; 0 unless kOk
  Eigen::Vector3d p_OCentroid{Eigen::Vector3d::Zero()};  ///< its centroid in O, metres
  double characteristic_length{0};                       ///< its L, metres
};

struct PlanReply {
  ReplyStatus status{ReplyStatus::kInternalError};
  std::string message;  ///< empty on kOk, else names the field and value
  PlanResult result;    ///< grasps are empty unless kOk
  double queue_ms{0};   ///< time waiting for a worker
  double service_ms{0}; ///< receipt to reply
  /// The service that answered (its participant GUID, as ServiceInfo::service_id),
  /// from the reply's writer; zero when not known. Not on the wire.
  Id16 service_id{};
  /// The max_sets of the request as last sent (see PlanCall::set_limit).
  /// Not on the wire.
  std::int64_t max_sets{0};
  PlannedObject object;  ///< what the grasps are on (kOk); IDL PlanReply.planned_object
};

/// Load or unload an object (graspd::ObjectRequest).
struct ObjectCall {
  enum class Operation { kLoadFile, kLoadMesh, kLoadPrimitive, kUnload };
  Operation operation{Operation::kLoadPrimitive};
  std::string name;         ///< catalogue name (1..128 characters)
  std::string source;       ///< kLoadFile: path under the model root; kLoadPrimitive: spec
  LengthUnit unit{LengthUnit::kMetre};  ///< kLoadFile, kLoadMesh
  std::string format_hint;  ///< kLoadMesh: extension such as "stl"
  std::string mesh_bytes;   ///< kLoadMesh: the file's content
  int sample_count{0};      ///< 0: the service's default
  std::uint64_t sample_seed{0};  ///< 0: 1
};

/// One catalogue entry (graspd::ObjectInfo).
struct ObjectInfo {
  Id16 object_id{};
  Id16 service_id{};  ///< the service holding it
  ObjectReport report;
  int sample_count{0};
  /// The service's count of loads when this one was made (from 1; 0: not known):
  /// with service_id it tells one load of a name from another (PlanReply::object).
  std::uint64_t revision{0};
};

struct ObjectReply {
  ReplyStatus status{ReplyStatus::kInternalError};
  std::string message;
  ObjectInfo object;  ///< kOk on load: the loaded object; on unload: name and id
  Id16 service_id{};  ///< the service that answered, as PlanReply::service_id
};

/// Highest DDS domain id graspd and its clients accept: Cyclone's port mapping
/// (7400 + 250 * domain + 10 + 2 * participant index, with up to 60
/// participants in the shipped configurations) fits 16 bits up to here.
inline constexpr int kMaxDomainId = 232;

/// Most objects one service may hold (ServiceLimits::max_objects): the client
/// reads the whole catalogue, of all services on the domain, at once, up to
/// this many entries.
inline constexpr int kMaxCatalogueObjects = 1024;

/// The service's limits; requests beyond them are answered kBadRequest.
struct ServiceLimits {
  std::int64_t max_sets{1000000};
  double max_time_budget_ms{30000};
  double default_deadline_ms{10000};
  double max_deadline_ms{60000};
  int max_top_k{64};
  std::int64_t max_mesh_bytes{16 * 1024 * 1024};
  int max_objects{256};  ///< 1..kMaxCatalogueObjects
};

/// graspd's published status (graspd::ServiceStatus).
struct ServiceInfo {
  Id16 service_id{};
  std::string version;
  bool shutting_down{false};
  int objects{0}, workers{0}, queue_depth{0}, queue_capacity{0}, in_flight{0};
  int plan_queue_depth{0};  ///< of queue_depth, plans (BUSY at queue_capacity / 2)
  std::uint64_t requests_served{0}, errors{0}, busy_rejections{0};
  double uptime_s{0}, lease_ms{0};
  ServiceLimits limits;
};

}  // namespace grasp
