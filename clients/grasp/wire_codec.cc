#include "grasp/wire_codec.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

#include <Eigen/Geometry>

#include "grasp/internal/error_format.h"

namespace grasp::wire {
namespace {

// Copies `text` into a bounded IDL string; refuses text over the bound.
template <std::size_t N>
void CopyName(const std::string& text, char (&out)[N], const char* field) {
  if (text.size() >= N) {
    throw std::invalid_argument(std::string(field) + " is " + std::to_string(text.size()) +
                                " bytes long, more than the limit of " + std::to_string(N - 1));
  }
  if (text.find('\0') != std::string::npos) {
    throw std::invalid_argument(std::string(field) + " contains a NUL character");
  }
  std::memcpy(out, text.data(), text.size());
  out[text.size()] = '\0';
}

// Free text: cut at the bound rather than fail.
template <std::size_t N>
void CopyText(const std::string& text, char (&out)[N]) {
  const std::size_t n = std::min(text.size(), N - 1);
  std::memcpy(out, text.data(), n);
  out[n] = '\0';
}

// Reads a bounded IDL string received from the wire.
template <std::size_t N>
std::string ReadString(const char (&in)[N], const char* field) {
  const void* nul = std::memchr(in, '\0', N);
  if (nul == nullptr) {
    throw std::invalid_argument(std::string(field) + " is not terminated within its bound of " +
                                std::to_string(N - 1) + " characters");
  }
  return std::string(in, static_cast<const char*>(nul));
}

template <typename Seq>
void CheckSequence(const Seq& seq, std::uint32_t bound, const char* field) {
  if (seq._length > bound) {
    throw std::invalid_argument(std::string(field) + " has " + std::to_string(seq._length) +
                                " elements, more than the limit of " + std::to_string(bound));
  }
  if (seq._length > 0 && seq._buffer == nullptr) {
    throw std::invalid_argument(std::string(field) + " has no buffer");
  }
}

template <typename E>
E CheckEnum(int value, int last, const char* field) {
  if (value < 0 || value > last) {
    throw std::invalid_argument(std::string(field) + " has the unknown value " + std::to_string(value));
  }
  return static_cast<E>(value);
}

void ToArray(const Eigen::Vector3d& v, graspd_Vector3& out) {
  out[0] = v.x();
  out[1] = v.y();
  out[2] = v.z();
}

Eigen::Vector3d FromArray(const graspd_Vector3& in) { return Eigen::Vector3d(in[0], in[1], in[2]); }

template <typename Seq, typename T>
void PointAt(Seq& seq, std::vector<T>& storage) {
  seq._maximum = seq._length = static_cast<std::uint32_t>(storage.size());
  seq._buffer = storage.empty() ? nullptr : storage.data();
  seq._release = false;
}

graspd_LengthUnit EncodeUnit(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::kMetre: return graspd_UNIT_METRE;
    case LengthUnit::kCentimetre: return graspd_UNIT_CENTIMETRE;
    case LengthUnit::kMillimetre: return graspd_UNIT_MILLIMETRE;
  }
  return graspd_UNIT_METRE;
}

}  // namespace

Id16 ToId16(const graspd_Id16& id) {
  Id16 out{};
  std::memcpy(out.data(), id, out.size());
  return out;
}

void FromId16(const Id16& id, graspd_Id16& out) { std::memcpy(out, id.data(), id.size()); }

ReplyStatus DecodeStatus(graspd_Status status) {
  return CheckEnum<ReplyStatus>(static_cast<int>(status), static_cast<int>(graspd_STATUS_INTERNAL_ERROR),
                                "status");
}

graspd_Status EncodeStatus(ReplyStatus status) {
  // The enumerators are declared in the same order on both sides.
  return static_cast<graspd_Status>(static_cast<int>(status));
}

// ---- plan requests ------------------------------------------------------------

PlanRequestEncoder::PlanRequestEncoder(const Id16& client_id, std::uint64_t request_id,
                                       const PlanCall& call) {
  const PlanRequest& r = call.request;
  FromId16(client_id, sample_.client_id);
  sample_.request_id = request_id;
  set_limit_ = call.set_limit;
  requested_max_sets_ = r.max_sets;
  CopyName(call.object, sample_.object_name, "object_name");
  ToArray(r.X_PO.translation(), sample_.X_PO.position);
  // Fields the wire does not carry are refused rather than dropped unseen.
  if (r.hard_limit_ms != 0.0) {
    throw std::invalid_argument("hard_limit_ms " + internal::FormatNumber(r.hard_limit_ms) +
                                " is not sent to graspd, whose deadline is the hard limit: set deadline_ms instead");
  }
  if (r.cancel != nullptr) {
    throw std::invalid_argument("cancel is in-process only: a call on graspd ends at its timeout or deadline_ms");
  }
  const GeometricOptions kDefaultGeometric;
  if (r.geometric.coplanar_tolerance != kDefaultGeometric.coplanar_tolerance ||
      r.geometric.confirm_three_point != kDefaultGeometric.confirm_three_point) {
    throw std::invalid_argument("geometric options are not sent to graspd, which uses the defaults "
                                "(coplanar_tolerance 1e-9, confirm_three_point true)");
  }
  // The wire carries a quaternion, and Eigen makes one of any matrix: a scaled
  // or mirrored X_PO would reach graspd as some rotation (often the identity)
  // and be planned in that frame. (The rest of the pose graspd checks.)
  ValidatePlanningRotation(r.X_PO.linear());
  const Eigen::Quaterniond q_PO(r.X_PO.linear());
  sample_.X_PO.qw = q_PO.w();
  sample_.X_PO.qx = q_PO.x();
  sample_.X_PO.qy = q_PO.y();
  sample_.X_PO.qz = q_PO.z();
  if (r.fingers.size() > static_cast<std::size_t>(graspd_MAX_FINGERS)) {
    throw std::invalid_argument("fingers: " + std::to_string(r.fingers.size()) +
                                " fingers, more than the limit of " + std::to_string(graspd_MAX_FINGERS));
  }
  fingers_.resize(r.fingers.size());
  for (std::size_t i = 0; i < r.fingers.size(); ++i) {
    const FingerRegion& f = r.fingers[i];
    graspd_FingerRegion& w = fingers_[i];
    CopyName(f.finger, w.finger, "finger name");
    switch (f.shape) {
      case FingerRegion::Shape::kAnywhere: w.shape = graspd_REGION_ANYWHERE; break;
      case FingerRegion::Shape::kBox: w.shape = graspd_REGION_BOX; break;
      case FingerRegion::Shape::kSphere: w.shape = graspd_REGION_SPHERE; break;
    }
    ToArray(f.box_min_P, w.box_min_P);
    ToArray(f.box_max_P, w.box_max_P);
    ToArray(f.center_P, w.center_P);
    w.radius = f.radius;
    w.has_approach = f.has_approach;
    ToArray(f.approach_P, w.approach_P);
    w.approach_angle = f.approach_angle;
  }
  PointAt(sample_.fingers, fingers_);
  sample_.mu = r.mu;
  sample_.max_sets = r.max_sets;
  sample_.time_budget_ms = r.time_budget_ms;
  sample_.top_k = r.top_k;
  sample_.seed = r.seed;
  sample_.method = r.method == Method::kGeometric ? graspd_METHOD_GEOMETRIC : graspd_METHOD_EXACT;
  sample_.cone_edges = r.exact.cone_edges;
  sample_.characteristic_length = r.exact.characteristic_length;
  sample_.deadline_ms = call.deadline_ms;
  sample_.classify_all = r.classify_all;
}

PlanCall DecodePlanRequest(const graspd_PlanRequest& s) {
  PlanCall call;
  PlanRequest& r = call.request;
  call.object = ReadString(s.object_name, "object_name");
  const graspd_Pose& pose = s.X_PO;
  // stableNorm: (1e200, 0, 0, 0) has norm 1e200, not inf.
  const double norm = Eigen::Vector4d(pose.qw, pose.qx, pose.qy, pose.qz).stableNorm();
  if (!std::isfinite(norm) || std::abs(norm - 1.0) > kQuaternionNormTolerance) {
    // (std::to_string wrote 1e200 with 200 digits.)
    using internal::FormatNumber;
    throw std::invalid_argument("X_PO quaternion (w, x, y, z) = (" + FormatNumber(pose.qw) + ", " +
                                FormatNumber(pose.qx) + ", " + FormatNumber(pose.qy) + ", " + FormatNumber(pose.qz) +
                                ") has norm " + FormatNumber(norm) + ", not 1");
  }
  const Eigen::Vector3d p_PO = FromArray(pose.position);
  if (!p_PO.allFinite()) throw std::invalid_argument("X_PO position is not finite");
  r.X_PO = Eigen::Isometry3d::Identity();
  // Unit within tolerance; normalising removes the residual so R_PO is orthonormal.
  r.X_PO.linear() = Eigen::Quaterniond(pose.qw, pose.qx, pose.qy, pose.qz).normalized().toRotationMatrix();
  r.X_PO.translation() = p_PO;
  CheckSequence(s.fingers, graspd_MAX_FINGERS, "fingers");
  r.fingers.resize(s.fingers._length);
  for (std::uint32_t i = 0; i < s.fingers._length; ++i) {
    const graspd_FingerRegion& w = s.fingers._buffer[i];
    FingerRegion& f = r.fingers[i];
    f.finger = ReadString(w.finger, "finger name");
    switch (CheckEnum<graspd_RegionShape>(static_cast<int>(w.shape), graspd_REGION_SPHERE, "finger shape")) {
      case graspd_REGION_ANYWHERE: f.shape = FingerRegion::Shape::kAnywhere; break;
      case graspd_REGION_BOX: f.shape = FingerRegion::Shape::kBox; break;
      case graspd_REGION_SPHERE: f.shape = FingerRegion::Shape::kSphere; break;
    }
    f.box_min_P = FromArray(w.box_min_P);
    f.box_max_P = FromArray(w.box_max_P);
    f.center_P = FromArray(w.center_P);
    f.radius = w.radius;
    f.has_approach = w.has_approach;
    f.approach_P = FromArray(w.approach_P);
    f.approach_angle = w.approach_angle;
  }
  r.mu = s.mu;
  r.max_sets = s.max_sets;
  r.time_budget_ms = s.time_budget_ms;
  r.top_k = s.top_k;
  r.seed = s.seed;
  r.method = CheckEnum<graspd_PlanMethod>(static_cast<int>(s.method), graspd_METHOD_EXACT, "method") ==
                     graspd_METHOD_GEOMETRIC
                 ? Method::kGeometric
                 : Method::kExact;
  r.exact.cone_edges = s.cone_edges;
  r.exact.characteristic_length = s.characteristic_length;
  r.classify_all = s.classify_all;
  r.threads = 1;
  call.deadline_ms = s.deadline_ms;
  return call;
}

// ---- plan replies --------------------------------------------------------------

PlanReplyEncoder::PlanReplyEncoder(const Id16& client_id, std::uint64_t request_id, const PlanReply& reply) {
  FromId16(client_id, sample_.client_id);
  sample_.request_id = request_id;
  sample_.status = EncodeStatus(reply.status);
  CopyText(reply.message, sample_.message);
  const std::size_t n = std::min(reply.result.grasps.size(), static_cast<std::size_t>(graspd_MAX_GRASPS));
  grasps_.resize(n);
  contacts_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const PlannedGrasp& g = reply.result.grasps[i];
    graspd_PlannedGrasp& w = grasps_[i];
    w.rank = g.rank;
    w.epsilon = g.epsilon;
    w.min_mu = g.min_mu;
    w.geometric = g.geometric;
    w.set_index = g.set;
    if (g.contacts.size() > static_cast<std::size_t>(graspd_MAX_FINGERS)) {
      throw std::invalid_argument("grasp " + std::to_string(i) + " has " + std::to_string(g.contacts.size()) +
                                  " contacts, more than " + std::to_string(graspd_MAX_FINGERS));
    }
    contacts_[i].resize(g.contacts.size());
    for (std::size_t j = 0; j < g.contacts.size(); ++j) {
      const PlannedContact& c = g.contacts[j];
      graspd_PlannedContact& wc = contacts_[i][j];
      CopyText(c.finger, wc.finger);
      ToArray(c.p_OC, wc.p_OC);
      ToArray(c.n_O, wc.n_O);
      ToArray(c.p_PC, wc.p_PC);
      ToArray(c.n_P, wc.n_P);
      wc.triangle = c.triangle;
      wc.sample = c.sample;
    }
    PointAt(w.contacts, contacts_[i]);
  }
  PointAt(sample_.grasps, grasps_);
  const PlanStats& st = reply.result.stats;
  graspd_PlanStats& ws = sample_.stats;
  ws.sets = st.sets;
  ws.cheap_rejected = st.cheap_rejected;
  ws.force_closure = st.force_closure;
  ws.epsilons = st.epsilons;
  ws.coplanar = st.coplanar;
  ws.antipodal = st.antipodal;
  ws.geometric = st.geometric;
  ws.exact = st.exact;
  ws.unverified = st.unverified;
  ws.unique = st.unique;
  ws.exhaustive = st.exhaustive;
  ws.distinct_sets = st.distinct_sets;
  ws.search_cut = st.search_cut;
  ws.limit_cut = st.limit_cut;
  ws.sample_ms = st.sample_ms;
  ws.classify_ms = st.classify_ms;
  ws.rank_ms = st.rank_ms;
  ws.total_ms = st.total_ms;
  ws.queue_ms = reply.queue_ms;
  ws.service_ms = reply.service_ms;
  sample_.planned_object.revision = reply.object.revision;
  ToArray(reply.object.p_OCentroid, sample_.planned_object.p_OCentroid);
  sample_.planned_object.characteristic_length = reply.object.characteristic_length;
}

PlanReply DecodePlanReply(const graspd_PlanReply& s) {
  PlanReply reply;
  reply.status = DecodeStatus(s.status);
  reply.message = ReadString(s.message, "message");
  CheckSequence(s.grasps, graspd_MAX_GRASPS, "grasps");
  reply.result.grasps.resize(s.grasps._length);
  for (std::uint32_t i = 0; i < s.grasps._length; ++i) {
    const graspd_PlannedGrasp& w = s.grasps._buffer[i];
    PlannedGrasp& g = reply.result.grasps[i];
    g.rank = w.rank;
    g.epsilon = w.epsilon;
    g.min_mu = w.min_mu;
    g.geometric = w.geometric;
    g.set = w.set_index;
    CheckSequence(w.contacts, graspd_MAX_FINGERS, "grasp contacts");
    g.contacts.resize(w.contacts._length);
    for (std::uint32_t j = 0; j < w.contacts._length; ++j) {
      const graspd_PlannedContact& wc = w.contacts._buffer[j];
      PlannedContact& c = g.contacts[j];
      c.finger = ReadString(wc.finger, "contact finger");
      c.p_OC = FromArray(wc.p_OC);
      c.n_O = FromArray(wc.n_O);
      c.p_PC = FromArray(wc.p_PC);
      c.n_P = FromArray(wc.n_P);
      c.triangle = wc.triangle;
      c.sample = wc.sample;
    }
  }
  const graspd_PlanStats& ws = s.stats;
  PlanStats& st = reply.result.stats;
  st.sets = ws.sets;
  st.cheap_rejected = ws.cheap_rejected;
  st.force_closure = ws.force_closure;
  st.epsilons = ws.epsilons;
  st.coplanar = ws.coplanar;
  st.antipodal = ws.antipodal;
  st.geometric = ws.geometric;
  st.exact = ws.exact;
  st.unverified = ws.unverified;
  st.unique = ws.unique;
  st.exhaustive = ws.exhaustive;
  st.distinct_sets = ws.distinct_sets;
  st.search_cut = ws.search_cut;
  st.limit_cut = ws.limit_cut;
  st.sample_ms = ws.sample_ms;
  st.classify_ms = ws.classify_ms;
  st.rank_ms = ws.rank_ms;
  st.total_ms = ws.total_ms;
  reply.queue_ms = ws.queue_ms;
  reply.service_ms = ws.service_ms;
  reply.object.revision = s.planned_object.revision;
  reply.object.p_OCentroid = FromArray(s.planned_object.p_OCentroid);
  reply.object.characteristic_length = s.planned_object.characteristic_length;
  return reply;
}

// ---- catalogue -------------------------------------------------------------------

ObjectInfoEncoder::ObjectInfoEncoder(const ObjectInfo& info) {
  const ObjectReport& r = info.report;
  FromId16(info.object_id, sample_.object_id);
  FromId16(info.service_id, sample_.service_id);
  CopyName(r.name, sample_.name, "name");
  CopyText(r.source, sample_.source);
  CopyText(r.kind, sample_.kind);
  sample_.triangles = r.triangles;
  sample_.degenerate_triangles_dropped = r.degenerate_triangles_dropped;
  sample_.area = r.area;
  sample_.volume = r.volume;
  sample_.watertight = r.watertight;
  sample_.manifold = r.manifold;
  CopyText(r.centroid_kind, sample_.centroid_kind);
  ToArray(r.p_OCentroid, sample_.p_OCentroid);
  ToArray(r.bbox_min_O, sample_.bbox_min_O);
  ToArray(r.bbox_max_O, sample_.bbox_max_O);
  sample_.characteristic_length = r.characteristic_length;
  sample_.sample_count = info.sample_count;
  sample_.revision = info.revision;
  const std::size_t n = std::min(r.warnings.size(), static_cast<std::size_t>(graspd_MAX_WARNINGS));
  warnings_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t len = std::min(r.warnings[i].size(), warnings_[i].size() - 1);
    std::memcpy(warnings_[i].data(), r.warnings[i].data(), len);
    warnings_[i][len] = '\0';
  }
  sample_.warnings._maximum = sample_.warnings._length = static_cast<std::uint32_t>(n);
  // std::array<char, N> has the layout of char[N].
  sample_.warnings._buffer =
      n == 0 ? nullptr : reinterpret_cast<char (*)[graspd_MAX_MESSAGE_LENGTH + 1]>(warnings_.data());
  sample_.warnings._release = false;
}

ObjectInfo DecodeObjectInfo(const graspd_ObjectInfo& s) {
  ObjectInfo info;
  ObjectReport& r = info.report;
  info.object_id = ToId16(s.object_id);
  info.service_id = ToId16(s.service_id);
  info.revision = s.revision;
  r.name = ReadString(s.name, "name");
  r.source = ReadString(s.source, "source");
  r.kind = ReadString(s.kind, "kind");
  r.triangles = s.triangles;
  r.degenerate_triangles_dropped = s.degenerate_triangles_dropped;
  r.area = s.area;
  r.volume = s.volume;
  r.watertight = s.watertight;
  r.manifold = s.manifold;
  r.centroid_kind = ReadString(s.centroid_kind, "centroid_kind");
  r.p_OCentroid = FromArray(s.p_OCentroid);
  r.bbox_min_O = FromArray(s.bbox_min_O);
  r.bbox_max_O = FromArray(s.bbox_max_O);
  r.characteristic_length = s.characteristic_length;
  info.sample_count = s.sample_count;
  CheckSequence(s.warnings, graspd_MAX_WARNINGS, "warnings");
  for (std::uint32_t i = 0; i < s.warnings._length; ++i) {
    r.warnings.push_back(ReadString(s.warnings._buffer[i], "warning"));
  }
  return info;
}

// ---- loading and unloading ---------------------------------------------------------

ObjectRequestEncoder::ObjectRequestEncoder(const Id16& client_id, std::uint64_t request_id,
                                           const ObjectCall& call) {
  FromId16(client_id, sample_.client_id);
  sample_.request_id = request_id;
  switch (call.operation) {
    case ObjectCall::Operation::kLoadFile: sample_.operation = graspd_OBJECT_LOAD_FILE; break;
    case ObjectCall::Operation::kLoadMesh: sample_.operation = graspd_OBJECT_LOAD_MESH; break;
    case ObjectCall::Operation::kLoadPrimitive: sample_.operation = graspd_OBJECT_LOAD_PRIMITIVE; break;
    case ObjectCall::Operation::kUnload: sample_.operation = graspd_OBJECT_UNLOAD; break;
  }
  CopyName(call.name, sample_.name, "name");
  CopyName(call.source, sample_.source, "source");
  sample_.unit = EncodeUnit(call.unit);
  CopyName(call.format_hint, sample_.format_hint, "format_hint");
  if (call.mesh_bytes.size() > static_cast<std::size_t>(graspd_MAX_MESH_BYTES)) {
    throw std::invalid_argument("mesh_bytes: " + std::to_string(call.mesh_bytes.size()) +
                                " octets, more than the limit of " + std::to_string(graspd_MAX_MESH_BYTES));
  }
  sample_.mesh_bytes._maximum = sample_.mesh_bytes._length = static_cast<std::uint32_t>(call.mesh_bytes.size());
  // dds_write only reads the buffer; _release false keeps Cyclone from freeing it.
  sample_.mesh_bytes._buffer = call.mesh_bytes.empty()
                                   ? nullptr
                                   : reinterpret_cast<std::uint8_t*>(const_cast<char*>(call.mesh_bytes.data()));
  sample_.mesh_bytes._release = false;
  sample_.sample_count = call.sample_count;
  sample_.sample_seed = call.sample_seed;
}

ObjectCall DecodeObjectRequest(const graspd_ObjectRequest& s) {
  ObjectCall call;
  switch (CheckEnum<graspd_ObjectOperation>(static_cast<int>(s.operation), graspd_OBJECT_UNLOAD, "operation")) {
    case graspd_OBJECT_LOAD_FILE: call.operation = ObjectCall::Operation::kLoadFile; break;
    case graspd_OBJECT_LOAD_MESH: call.operation = ObjectCall::Operation::kLoadMesh; break;
    case graspd_OBJECT_LOAD_PRIMITIVE: call.operation = ObjectCall::Operation::kLoadPrimitive; break;
    case graspd_OBJECT_UNLOAD: call.operation = ObjectCall::Operation::kUnload; break;
  }
  call.name = ReadString(s.name, "name");
  call.source = ReadString(s.source, "source");
  switch (CheckEnum<graspd_LengthUnit>(static_cast<int>(s.unit), graspd_UNIT_MILLIMETRE, "unit")) {
    case graspd_UNIT_METRE: call.unit = LengthUnit::kMetre; break;
    case graspd_UNIT_CENTIMETRE: call.unit = LengthUnit::kCentimetre; break;
    case graspd_UNIT_MILLIMETRE: call.unit = LengthUnit::kMillimetre; break;
  }
  call.format_hint = ReadString(s.format_hint, "format_hint");
  CheckSequence(s.mesh_bytes, graspd_MAX_MESH_BYTES, "mesh_bytes");
  if (s.mesh_bytes._length > 0) {
    call.mesh_bytes.assign(reinterpret_cast<const char*>(s.mesh_bytes._buffer), s.mesh_bytes._length);
  }
  call.sample_count = s.sample_count;
  call.sample_seed = s.sample_seed;
  return call;
}

ObjectReplyEncoder::ObjectReplyEncoder(const Id16& client_id, std::uint64_t request_id,
                                       const ObjectReply& reply)
    : info_(reply.object) {
  FromId16(client_id, sample_.client_id);
  sample_.request_id = request_id;
  sample_.status = EncodeStatus(reply.status);
  CopyText(reply.message, sample_.message);
  info_.FillInto(sample_.info);
}

ObjectReply DecodeObjectReply(const graspd_ObjectReply& s) {
  ObjectReply reply;
  reply.status = DecodeStatus(s.status);
  reply.message = ReadString(s.message, "message");
  reply.object = DecodeObjectInfo(s.info);
  return reply;
}

// ---- status ------------------------------------------------------------------------

graspd_ServiceStatus EncodeServiceStatus(const ServiceInfo& info) {
  graspd_ServiceStatus s{};
  FromId16(info.service_id, s.service_id);
  CopyText(info.version, s.version);
  s.state = info.shutting_down ? graspd_STATE_SHUTTING_DOWN : graspd_STATE_RUNNING;
  s.objects = info.objects;
  s.workers = info.workers;
  s.queue_depth = info.queue_depth;
  s.queue_capacity = info.queue_capacity;
  s.plan_queue_depth = info.plan_queue_depth;
  s.in_flight = info.in_flight;
  s.requests_served = info.requests_served;
  s.errors = info.errors;
  s.busy_rejections = info.busy_rejections;
  s.uptime_s = info.uptime_s;
  s.lease_ms = info.lease_ms;
  s.max_sets = info.limits.max_sets;
  s.max_time_budget_ms = info.limits.max_time_budget_ms;
  s.default_deadline_ms = info.limits.default_deadline_ms;
  s.max_deadline_ms = info.limits.max_deadline_ms;
  s.max_top_k = info.limits.max_top_k;
  s.max_upload_bytes = static_cast<std::int32_t>(info.limits.max_mesh_bytes);
  s.max_objects = info.limits.max_objects;
  return s;
}

ServiceInfo DecodeServiceStatus(const graspd_ServiceStatus& s) {
  ServiceInfo info;
  info.service_id = ToId16(s.service_id);
  info.version = ReadString(s.version, "version");
  info.shutting_down =
      CheckEnum<graspd_ServiceState>(static_cast<int>(s.state), graspd_STATE_SHUTTING_DOWN, "state") ==
      graspd_STATE_SHUTTING_DOWN;
  info.objects = s.objects;
  info.workers = s.workers;
  info.queue_depth = s.queue_depth;
  info.queue_capacity = s.queue_capacity;
  info.plan_queue_depth = s.plan_queue_depth;
  info.in_flight = s.in_flight;
  info.requests_served = s.requests_served;
  info.errors = s.errors;
  info.busy_rejections = s.busy_rejections;
  info.uptime_s = s.uptime_s;
  info.lease_ms = s.lease_ms;
  info.limits.max_sets = s.max_sets;
  info.limits.max_time_budget_ms = s.max_time_budget_ms;
  info.limits.default_deadline_ms = s.default_deadline_ms;
  info.limits.max_deadline_ms = s.max_deadline_ms;
  info.limits.max_top_k = s.max_top_k;
  info.limits.max_mesh_bytes = s.max_upload_bytes;
  info.limits.max_objects = s.max_objects;
  return info;
}

}  // namespace grasp::wire
