#pragma once
// QoS of graspd's topics, shared by the service and its clients so that both
// sides always request and offer the same policies.

#include <chrono>

#include "graspd.h"
#include "grasp/dds_entities.h"

namespace grasp::dds {

/// Liveliness lease of the service's writers. A killed or hung service stops
/// renewing its participant's lease too, and clients learn of it when the first
/// of the two ends: with deploy's configs (participant lease 2 s) within about
/// this long, with Cyclone's default (10 s) only after the participant's.
inline constexpr std::chrono::milliseconds kServiceLease{2000};

/// Requests and replies: reliable and KEEP_ALL, because no request or reply may be
/// dropped silently by a history depth (a keep-last writer overwrites samples not
/// yet acknowledged when a client sends a burst of requests, and a keep-last
/// reader overwrites replies a busy client has not taken yet). Volatile: a client
/// waits for matching before it sends, and the service before it replies. The
/// one exception, the service's reply writers, is ReplyWriterQos() below.
inline Qos RequestReplyQos() { return Qos().Reliable().KeepAll(); }

/// Replies the service's reply writers keep per client (instance) until that
/// client's reader acknowledges them.
inline constexpr int kRepliesKeptPerClient = 32;

/// The service's reply writers: reliable, but KEEP_LAST kRepliesKeptPerClient per
/// client rather than keep-all. All clients share one writer per reply topic, and
/// every client's reader acknowledges every reply; a keep-all writer keeps each
/// unacknowledged sample and, past Cyclone's write-history watermark, blocks
/// every write for every client until one stuck client (a stopped process, a full
/// reader) acknowledges or its participant lease (2 s with deploy's configs,
/// 10 s by default) ends. A keep-last writer
/// never blocks (Cyclone: unbounded watermarks for keep-last), and its history is
/// bounded per client. The depth is far above the replies one client can have
/// unacknowledged on loopback; a reply dropped from it anyway is recovered by
/// the client's retry, answered from the reply cache. Readers stay keep-all (the
/// history policy does not have to match): no reply is overwritten before the
/// client takes it. Automatic liveliness lets clients notice a dead service.
inline Qos ReplyWriterQos(std::chrono::milliseconds lease) {
  return Qos().Reliable().KeepLast(kRepliesKeptPerClient).AutomaticLiveliness(lease);
}

/// Catalogue: reliable, transient-local, keep-last 1 per object, so a late joiner
/// gets the current report of every loaded object and nothing stale.
inline Qos CatalogueQos() { return Qos().Reliable().TransientLocal().KeepLast(1); }


/// Status: as the catalogue; the writer offers automatic liveliness with
/// kServiceLease (a reader's default, an infinite lease, accepts it).
inline Qos StatusWriterQos() {
  return Qos().Reliable().TransientLocal().KeepLast(1).AutomaticLiveliness(kServiceLease);
}
inline Qos StatusReaderQos() { return Qos().Reliable().TransientLocal().KeepLast(1); }

/// graspd's six topics on one participant, created alike by the service and by
/// clients (names and types from idl/graspd.idl, the QoS above).
struct GraspdTopics {
  explicit GraspdTopics(const Participant& participant)
      : plan_request(participant, &graspd_PlanRequest_desc, graspd_TOPIC_PLAN_REQUEST, RequestReplyQos()),
        plan_reply(participant, &graspd_PlanReply_desc, graspd_TOPIC_PLAN_REPLY, RequestReplyQos()),
        object_request(participant, &graspd_ObjectRequest_desc, graspd_TOPIC_OBJECT_REQUEST,
                       RequestReplyQos()),
        object_reply(participant, &graspd_ObjectReply_desc, graspd_TOPIC_OBJECT_REPLY, RequestReplyQos()),
        catalogue(participant, &graspd_ObjectInfo_desc, graspd_TOPIC_CATALOGUE, CatalogueQos()),
        status(participant, &graspd_ServiceStatus_desc, graspd_TOPIC_STATUS, StatusReaderQos()) {}

  Topic plan_request, plan_reply, object_request, object_reply, catalogue, status;
};

}  // namespace grasp::dds
