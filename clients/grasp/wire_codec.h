#pragma once
// Conversion between graspd's C++ types (service_types.h) and the C samples that
// Cyclone's idlc generates from idl/graspd.idl.
//
// Encoders build a sample whose sequences point into storage the encoder object
// owns (never freed by Cyclone: _release is false), so an encoder must outlive the
// dds_write of its sample; encoders are neither copyable nor movable for that
// reason. Strings longer than their IDL bound are refused with
// std::invalid_argument naming the field, except free text (messages, warnings),
// which is cut at the bound.
//
// Decoders check everything a foreign writer might get wrong: every string is
// NUL-terminated within its bound, every sequence within its bound, every enum in
// range, the pose's quaternion of unit norm. @throws std::invalid_argument naming
// the field and the bad value.

#include <string>
#include <vector>

#include "graspd.h"
#include "grasp/service_types.h"

namespace grasp::wire {

/// |norm - 1| beyond this is not a unit quaternion.
inline constexpr double kQuaternionNormTolerance = 1e-3;  // then normalised

Id16 ToId16(const graspd_Id16& id);
void FromId16(const Id16& id, graspd_Id16& out);

ReplyStatus DecodeStatus(graspd_Status status);
graspd_Status EncodeStatus(ReplyStatus status);

class PlanRequestEncoder {
 public:
  PlanRequestEncoder(const Id16& client_id, std::uint64_t request_id, const PlanCall& call);
  PlanRequestEncoder(const PlanRequestEncoder&) = delete;
  PlanRequestEncoder& operator=(const PlanRequestEncoder&) = delete;
  const graspd_PlanRequest& sample() const { return sample_; }
  /// The service to serve the request; all zero (the default): any.
  void set_service_id(const Id16& service_id) { FromId16(service_id, sample_.service_id); }
  /// PlanCall::set_limit and the max_sets the call asked for.
  PlanCall::SetLimit set_limit() const { return set_limit_; }
  std::int64_t requested_max_sets() const { return requested_max_sets_; }
  void set_max_sets(std::int64_t max_sets) { sample_.max_sets = max_sets; }

 private:
  PlanCall::SetLimit set_limit_{PlanCall::SetLimit::kAsSet};
  std::int64_t requested_max_sets_{0};
  graspd_PlanRequest sample_{};
  std::vector<graspd_FingerRegion> fingers_;
};
/// The request part; `threads` is 1.
PlanCall DecodePlanRequest(const graspd_PlanRequest& sample);

class PlanReplyEncoder {
 public:
  PlanReplyEncoder(const Id16& client_id, std::uint64_t request_id, const PlanReply& reply);
  PlanReplyEncoder(const PlanReplyEncoder&) = delete;
  PlanReplyEncoder& operator=(const PlanReplyEncoder&) = delete;
  const graspd_PlanReply& sample() const { return sample_; }

 private:
  graspd_PlanReply sample_{};
  std::vector<graspd_PlannedGrasp> grasps_;
  std::vector<std::vector<graspd_PlannedContact>> contacts_;
};
PlanReply DecodePlanReply(const graspd_PlanReply& sample);

class ObjectInfoEncoder {
 public:
  explicit ObjectInfoEncoder(const ObjectInfo& info);
  ObjectInfoEncoder(const ObjectInfoEncoder&) = delete;
  ObjectInfoEncoder& operator=(const ObjectInfoEncoder&) = delete;
  const graspd_ObjectInfo& sample() const { return sample_; }
  /// Fills `out` with pointers into this encoder's storage.
  void FillInto(graspd_ObjectInfo& out) const { out = sample_; }

 private:
  graspd_ObjectInfo sample_{};
  std::vector<std::array<char, graspd_MAX_MESSAGE_LENGTH + 1>> warnings_;
};
ObjectInfo DecodeObjectInfo(const graspd_ObjectInfo& sample);

class ObjectRequestEncoder {
 public:
  /// Points at call.mesh_bytes without copying: `call` must outlive the encoder.
  ObjectRequestEncoder(const Id16& client_id, std::uint64_t request_id, const ObjectCall& call);
  ObjectRequestEncoder(const ObjectRequestEncoder&) = delete;
  ObjectRequestEncoder& operator=(const ObjectRequestEncoder&) = delete;
  const graspd_ObjectRequest& sample() const { return sample_; }
  /// The service to serve the request; all zero (the default): any.
  void set_service_id(const Id16& service_id) { FromId16(service_id, sample_.service_id); }

 private:
  graspd_ObjectRequest sample_{};
};
ObjectCall DecodeObjectRequest(const graspd_ObjectRequest& sample);

class ObjectReplyEncoder {
 public:
  ObjectReplyEncoder(const Id16& client_id, std::uint64_t request_id, const ObjectReply& reply);
  ObjectReplyEncoder(const ObjectReplyEncoder&) = delete;
  ObjectReplyEncoder& operator=(const ObjectReplyEncoder&) = delete;
  const graspd_ObjectReply& sample() const { return sample_; }

 private:
  ObjectInfoEncoder info_;
  graspd_ObjectReply sample_{};
};
ObjectReply DecodeObjectReply(const graspd_ObjectReply& sample);

graspd_ServiceStatus EncodeServiceStatus(const ServiceInfo& info);
ServiceInfo DecodeServiceStatus(const graspd_ServiceStatus& sample);

}  // namespace grasp::wire
