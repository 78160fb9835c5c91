#pragma once
// QoS of graspd's topics, shared by the service and its clients so that both
// sides always request and offer the same policies.

#include <chrono>

#include "grasp/dds_entities.h"

namespace grasp::dds {

/// Requests and replies: reliable and KEEP_ALL, because no request or reply may be
/// dropped silently by a history depth (a keep-last writer overwrites samples not
/// yet acknowledged when a client sends a burst of requests, and a keep-last
/// reader overwrites replies a busy client has not taken yet). Volatile: a client
/// waits for matching before it sends, and the service before it replies.
inline Qos RequestReplyQos() { return Qos().Reliable().KeepAll(); }

/// Catalogue: reliable, transient-local, keep-last 1 per object, so a late joiner
/// gets the current report of every loaded object and nothing stale.
inline Qos CatalogueQos() { return Qos().Reliable().TransientLocal().KeepLast(1); }

/// Liveliness lease of the service's writers: clients learn of a dead service
/// within about this long.
inline constexpr std::chrono::milliseconds kServiceLease{2000};

/// Status: as the catalogue; the writer offers automatic liveliness with
/// kServiceLease (a reader's default, an infinite lease, accepts it).
inline Qos StatusWriterQos() {
  return Qos().Reliable().TransientLocal().KeepLast(1).AutomaticLiveliness(kServiceLease);
}
inline Qos StatusReaderQos() { return Qos().Reliable().TransientLocal().KeepLast(1); }

}  // namespace grasp::dds
