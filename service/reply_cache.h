#pragma once
// Recent replies per client, so that a retried request id gets the same reply
// without being executed twice. Bounded: at most `per_client` finished replies per
// client (oldest dropped first) and `max_clients` clients (least recently seen
// dropped first, but never one with a request in progress: its retry would run
// the request a second time; such clients are bounded by the work queue).
// A client id is one participant's: requests under it from another participant
// (a client restarted with the same id, within the old one's lease) start afresh,
// and the old participant's replies still being computed are not to be sent, as
// the new one may reuse their ids; they stay recorded as in progress until they
// end, so the client is not dropped meanwhile. (Where the participant is
// unknown, zero, this is not checked.) Thread-safe.

#include <cassert>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <unordered_map>

#include "grasp/service_types.h"

namespace grasp::service {

template <typename Reply>
class ReplyCache {
 public:
  enum class State { kNew, kInProgress, kDone };

  ReplyCache(int per_client, int max_clients) : per_client_(per_client), max_clients_(max_clients) {}

  /// Looks (client, id) up, sent by `participant`. A new id is recorded as in
  /// progress; a finished one returns its reply in `*cached`. A participant other
  /// than the client's last one drops the client's finished replies; its ids
  /// still in progress stay recorded (as in progress, so the client is never
  /// dropped meanwhile) unless this participant reuses one: then it is its own.
  State Begin(const Id16& client, std::uint64_t id, std::shared_ptr<const Reply>* cached,
              const Id16& participant = Id16{}) {
    std::lock_guard<std::mutex> lock(mutex_);
    ClientEntries& entries = Touch(client);
    if (participant != Id16{}) {
      if (entries.participant != Id16{} && entries.participant != participant) {
        for (const std::uint64_t done : entries.done) entries.replies.erase(done);
        entries.done.clear();
      }
      entries.participant = participant;
    }
    const auto it = entries.replies.find(id);
    if (it != entries.replies.end()) {
      if (Others(it->second.participant, participant)) {
        it->second = Entry{nullptr, participant};  // the old participant's run is dropped when it ends
        return State::kNew;
      }
      if (!it->second.reply) return State::kInProgress;
      *cached = it->second.reply;
      return State::kDone;
    }
    entries.replies.emplace(id, Entry{nullptr, participant});
    return State::kNew;
  }

  /// Records the reply of an id begun with Begin() by `participant`. @returns
  /// false, recording nothing, when another participant has used the client id
  /// since: the reply is not to be sent.
  bool Finish(const Id16& client, std::uint64_t id, std::shared_ptr<const Reply> reply,
              const Id16& participant = Id16{}) {
    std::lock_guard<std::mutex> lock(mutex_);
    ClientEntries& entries = Touch(client);
    const auto it = entries.replies.find(id);
    if (Superseded(entries, it, participant)) {
      EraseOwnInProgress(&entries, id, participant);
      return false;
    }
    assert(it == entries.replies.end() || !it->second.reply);  // Begin() gave kNew once for it
    entries.replies[id] = Entry{std::move(reply), participant};
    entries.done.push_back(id);
    while (static_cast<int>(entries.done.size()) > per_client_) {
      entries.replies.erase(entries.done.front());
      entries.done.pop_front();
    }
    return true;
  }

  /// Forgets an id begun by `participant` (its reply is not to be repeated,
  /// e.g. BUSY). @returns false as Finish() does (and then forgets nothing).
  bool Forget(const Id16& client, std::uint64_t id, const Id16& participant = Id16{}) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto client_it = clients_.find(client);
    if (client_it == clients_.end()) return true;
    ClientEntries& entries = client_it->second;
    const auto it = entries.replies.find(id);
    if (Superseded(entries, it, participant)) {
      EraseOwnInProgress(&entries, id, participant);
      return false;
    }
    if (it != entries.replies.end() && !it->second.reply) entries.replies.erase(it);  // only in progress: done ids stay in `done`
    return true;
  }

  /// Drops a client's finished replies (it has gone); ids still in progress stay,
  /// so a reply being computed is still sent once.
  void ForgetClient(const Id16& client) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = clients_.find(client);
    if (it == clients_.end()) return;
    for (const std::uint64_t id : it->second.done) it->second.replies.erase(id);
    it->second.done.clear();
    if (it->second.replies.empty()) clients_.erase(it);
  }

  int clients() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(clients_.size());
  }

 private:
  struct Entry {
    std::shared_ptr<const Reply> reply;  // null: in progress
    Id16 participant{};                  // that sent it, zero if unknown
  };
  struct ClientEntries {
    std::unordered_map<std::uint64_t, Entry> replies;
    std::deque<std::uint64_t> done;  // finished ids, oldest first
    std::uint64_t last_seen{0};
    Id16 participant{};  // of the client's last request, zero if unknown
    // Every id in `done` is in `replies` (Forget() only removes ids in progress).
    bool HasInProgress() const { return replies.size() > done.size(); }
  };

  // Two known participants that differ.
  static bool Others(const Id16& a, const Id16& b) { return a != Id16{} && b != Id16{} && a != b; }
  // Whether `participant`'s run of the id at `it` is no longer the client's: another
  // participant has used the client id since, or taken over that id.
  using EntryIt = typename std::unordered_map<std::uint64_t, Entry>::const_iterator;
  static bool Superseded(const ClientEntries& entries, EntryIt it, const Id16& participant) {
    return Others(entries.participant, participant) ||
           (it != entries.replies.end() && Others(it->second.participant, participant));
  }

  // A superseded participant's own run of `id` has ended: its in-progress entry
  // goes (else the client kept an entry in progress for good, never evicted nor
  // forgotten); an entry the new participant has taken over stays.
  static void EraseOwnInProgress(ClientEntries* entries, std::uint64_t id, const Id16& participant) {
    const auto it = entries->replies.find(id);
    if (it != entries->replies.end() && !it->second.reply && it->second.participant == participant) {
      entries->replies.erase(it);
    }
  }

  ClientEntries& Touch(const Id16& client) {
    ClientEntries& entries = clients_[client];
    entries.last_seen = ++clock_;
    // (One at a time; several when clients kept while in progress have finished.)
    while (static_cast<int>(clients_.size()) > max_clients_) {
      auto oldest = clients_.end();
      for (auto it = clients_.begin(); it != clients_.end(); ++it) {
        if (it->first == client || it->second.HasInProgress()) continue;
        if (oldest == clients_.end() || it->second.last_seen < oldest->second.last_seen) oldest = it;
      }
      if (oldest == clients_.end()) break;
      clients_.erase(oldest);
    }
    return clients_[client];
  }

  const int per_client_;
  const int max_clients_;
  mutable std::mutex mutex_;
  std::map<Id16, ClientEntries> clients_;
  std::uint64_t clock_{0};
};

}  // namespace grasp::service
