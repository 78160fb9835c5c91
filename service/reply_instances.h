#pragma once
// When the service may unregister a client's instances of the reply topics.
//
// A client that leaves (its request instance becomes not alive) may still have
// replies being computed. Unregistering at once and writing such a reply later
// would register the instance again and leak it for good (every other reader of
// the reply topic would keep an alive instance per departed client). So every
// reply is bracketed: Expect() when its request is taken (by the listener of its
// request reader, which also sees the client leave from that reader after its
// requests, so the order is the DDS order), Done() after
// it was written or skipped. A departed client's replies are written only while
// its reply reader is still matched (else skipped), and its instances are
// unregistered once the last of them is done. Thread-safe.

#include <chrono>
#include <map>
#include <mutex>

#include "grasp/service_types.h"

namespace grasp::service {

class ReplyInstances {
 public:
  /// A reply to `client` will follow (call Done() once for it). A client that
  /// had left and asks again is back.
  void Expect(const Id16& client) {
    std::lock_guard<std::mutex> lock(mutex_);
    Entry& entry = clients_[client];
    ++entry.pending;
    entry.gone = false;
  }

  /// A request from `client` arrived that needs no reply of its own (a retry of
  /// one being served): it is back, if it had left.
  void Seen(const Id16& client) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = clients_.find(client);
    if (it != clients_.end()) it->second.gone = false;
  }

  /// True when `client` has left: its reply is not to be written.
  bool Gone(const Id16& client) const { return GoneFor(client) >= std::chrono::steady_clock::duration::zero(); }

  /// How long ago `client` left; negative when it has not (or is unknown).
  std::chrono::steady_clock::duration GoneFor(const Id16& client) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = clients_.find(client);
    if (it == clients_.end() || !it->second.gone) return std::chrono::steady_clock::duration(-1);
    return std::chrono::steady_clock::now() - it->second.gone_at;
  }

  /// A reply Expect()ed was written or skipped. @returns true when the client's
  /// instances are to be unregistered now (it left and this was its last reply).
  bool Done(const Id16& client) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = clients_.find(client);
    if (it == clients_.end()) return false;  // unbalanced: nothing to do
    if (--it->second.pending > 0) return false;
    const bool unregister = it->second.gone;
    clients_.erase(it);
    return unregister;
  }

  /// `client` left. @returns true when its instances are to be unregistered now
  /// (no reply pending); else the last Done() returns true.
  bool Left(const Id16& client) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = clients_.find(client);
    if (it == clients_.end()) return true;
    if (!it->second.gone) it->second.gone_at = std::chrono::steady_clock::now();
    it->second.gone = true;
    return false;
  }

  /// Clients with replies pending.
  int clients() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(clients_.size());
  }

 private:
  struct Entry {
    int pending{0};
    bool gone{false};
    std::chrono::steady_clock::time_point gone_at{};  // when `gone` was set
  };
  mutable std::mutex mutex_;
  std::map<Id16, Entry> clients_;
};

}  // namespace grasp::service
