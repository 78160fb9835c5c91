#pragma once
// Small RAII types over the Cyclone DDS C API (0.10), shared by graspd and its
// clients. Each owns one DDS entity handle and deletes it (and so its children)
// on destruction; declare a Participant before the entities made from it so that
// it is destroyed last (deleting an already deleted child is harmless).
//
// Errors of the C API are thrown as grasp::dds::DdsError naming the call and
// Cyclone's return code text.

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <dds/dds.h>

namespace grasp::dds {

/// A 16-octet GUID: a participant's identity, used as graspd's client id.
using Guid = std::array<std::uint8_t, 16>;

/// Hex text of a GUID, e.g. for logs.
std::string ToHex(const Guid& guid);

class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& what, dds_return_t code);
  dds_return_t code() const { return code_; }

 private:
  dds_return_t code_;
};

/// Returns `rc` when >= 0, else throws DdsError naming `what`.
dds_return_t Check(dds_return_t rc, const char* what);

/// Makes sure Cyclone uses graspd's loopback configuration unless the user chose
/// one: when CYCLONEDDS_URI is unset, sets it to file://<path> of
/// deploy/cyclonedds-loopback.xml, looked for relative to the executable
/// (<exe dir>/../../deploy for build trees, <exe dir>/../share/graspd when
/// installed) and at the installed location compiled in (GRASPD_INSTALL_DDS_CONFIG).
/// Call it at start-up before any thread or DDS entity exists; Participant's
/// constructor calls it too (idempotent).
/// @returns the URI in force.
/// @throws std::runtime_error listing the places searched when CYCLONEDDS_URI is
///         unset and no configuration is found (never falls back to Cyclone's
///         multicast default).
std::string EnsureDdsConfig();

/// An owned DDS entity handle (move-only).
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) : handle_(handle) {}
  ~Entity() { Reset(); }
  Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}
  Entity& operator=(Entity&& other) noexcept {
    if (this != &other) {
      Reset();
      handle_ = std::exchange(other.handle_, 0);
    }
    return *this;
  }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;

  dds_entity_t handle() const { return handle_; }
  explicit operator bool() const { return handle_ > 0; }
  /// Deletes the entity now (and its children).
  void Reset() {
    if (handle_ > 0) dds_delete(handle_);
    handle_ = 0;
  }

 private:
  dds_entity_t handle_{0};
};

/// Listener callbacks (an owned dds_listener_t). dds_set_listener copies them,
/// so one may go once set.
class Listener {
 public:
  /// `arg` is passed to every callback.
  explicit Listener(void* arg) : listener_(dds_create_listener(arg)) {
    if (listener_ == nullptr) throw DdsError("dds_create_listener", DDS_RETCODE_OUT_OF_RESOURCES);
  }
  ~Listener() { dds_delete_listener(listener_); }
  Listener(const Listener&) = delete;
  Listener& operator=(const Listener&) = delete;
  dds_listener_t* get() const { return listener_; }

 private:
  dds_listener_t* listener_;
};

/// QoS builder (owns a dds_qos_t).
class Qos {
 public:
  Qos() : qos_(dds_create_qos()) {}
  ~Qos() { dds_delete_qos(qos_); }
  Qos(const Qos& other) : qos_(dds_create_qos()) { dds_copy_qos(qos_, other.qos_); }
  Qos& operator=(const Qos&) = delete;

  Qos& Reliable(std::chrono::milliseconds max_blocking = std::chrono::seconds(10)) {
    dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, DDS_MSECS(max_blocking.count()));
    return *this;
  }
  Qos& KeepAll() {
    dds_qset_history(qos_, DDS_HISTORY_KEEP_ALL, 0);
    return *this;
  }
  Qos& KeepLast(int depth) {
    dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, depth);
    return *this;
  }
  Qos& TransientLocal() {
    dds_qset_durability(qos_, DDS_DURABILITY_TRANSIENT_LOCAL);
    return *this;
  }
  Qos& AutomaticLiveliness(std::chrono::milliseconds lease) {
    dds_qset_liveliness(qos_, DDS_LIVELINESS_AUTOMATIC, DDS_MSECS(lease.count()));
    return *this;
  }
  /// Keeps the instance when its writer goes (the reader then sees NOT_ALIVE_NO_WRITERS).
  Qos& NoAutoDispose() {
    dds_qset_writer_data_lifecycle(qos_, false);
    return *this;
  }
  const dds_qos_t* get() const { return qos_; }

 private:
  dds_qos_t* qos_;
};

class Participant : public Entity {
 public:
  /// Calls EnsureDdsConfig() first. @throws DdsError (e.g. domain not creatable).
  explicit Participant(dds_domainid_t domain_id);
  Guid guid() const { return guid_; }
  dds_domainid_t domain_id() const { return domain_id_; }

 private:
  Guid guid_{};
  dds_domainid_t domain_id_{0};
};

class Topic : public Entity {
 public:
  Topic(const Participant& participant, const dds_topic_descriptor_t* descriptor,
        const char* name, const Qos& qos);
};

/// Loaned samples from a take or read; returns the loan on destruction. Move-only.
template <typename T>
class LoanedSamples {
 public:
  enum class Access { kTake, kRead };
  LoanedSamples() = default;
  /// Takes or reads up to `max_samples` samples whose states match `mask`
  /// (DDS_ANY_STATE, or e.g. DDS_ANY_SAMPLE_STATE | DDS_ANY_VIEW_STATE |
  /// DDS_ALIVE_INSTANCE_STATE), by loan. `buffer_size` must be at least the
  /// largest max_samples ever used on this reader: Cyclone 0.10 fills the pointer
  /// array up to the size of the reader's cached loan, whatever bufsz says.
  /// max_samples is clamped to 1..buffer_size.
  LoanedSamples(dds_entity_t reader, int buffer_size, int max_samples, Access access, std::uint32_t mask)
      : reader_(reader), ptrs_(static_cast<std::size_t>(std::max(1, buffer_size)), nullptr),
        infos_(static_cast<std::size_t>(std::max(1, buffer_size))) {
    const auto max = static_cast<std::uint32_t>(std::clamp(max_samples, 1, static_cast<int>(ptrs_.size())));
    const dds_return_t n = access == Access::kTake
                               ? dds_take_mask(reader, ptrs_.data(), infos_.data(), max, max, mask)
                               : dds_read_mask(reader, ptrs_.data(), infos_.data(), max, max, mask);
    count_ = static_cast<int>(Check(n, access == Access::kTake ? "dds_take_mask" : "dds_read_mask"));
  }
  ~LoanedSamples() { Release(); }
  LoanedSamples(LoanedSamples&& other) noexcept
      : reader_(other.reader_), ptrs_(std::move(other.ptrs_)), infos_(std::move(other.infos_)),
        count_(std::exchange(other.count_, 0)) {}
  LoanedSamples& operator=(LoanedSamples&&) = delete;
  LoanedSamples(const LoanedSamples&) = delete;

  int size() const { return count_; }
  bool empty() const { return count_ == 0; }
  /// The sample's data; valid only when info(i).valid_data (else only its key is).
  const T& operator[](int i) const { return *static_cast<const T*>(ptrs_[static_cast<std::size_t>(i)]); }
  const dds_sample_info_t& info(int i) const { return infos_[static_cast<std::size_t>(i)]; }

 private:
  void Release() {
    if (count_ > 0) dds_return_loan(reader_, ptrs_.data(), count_);
    count_ = 0;
  }
  dds_entity_t reader_{0};
  std::vector<void*> ptrs_;
  std::vector<dds_sample_info_t> infos_;
  int count_{0};
};

/// A sample whose sequences and strings Cyclone allocated (e.g. by a non-loaned
/// read); frees its contents with dds_sample_free on destruction.
template <typename T>
class OwnedSample {
 public:
  explicit OwnedSample(const dds_topic_descriptor_t* descriptor) : descriptor_(descriptor) {}
  ~OwnedSample() { dds_sample_free(&sample_, descriptor_, DDS_FREE_CONTENTS); }
  OwnedSample(const OwnedSample&) = delete;
  OwnedSample& operator=(const OwnedSample&) = delete;
  T& get() { return sample_; }
  const T& get() const { return sample_; }

 private:
  const dds_topic_descriptor_t* descriptor_;
  T sample_{};
};

/// A reader taking and reading by loan. Cyclone 0.10 fills a loan's pointer array
/// up to the size of the reader's cached loan, whatever bufsz says, so every loan
/// of one reader uses the same array size, `loan_capacity`, fixed at construction.
template <typename T>
class Reader : public Entity {
 public:
  Reader() = default;
  Reader(const Participant& participant, const Topic& topic, const Qos& qos, int loan_capacity = 64)
      : Entity(Check(dds_create_reader(participant.handle(), topic.handle(), qos.get(), nullptr),
                     "dds_create_reader")),
        loan_capacity_(loan_capacity) {}
  int loan_capacity() const { return loan_capacity_; }
  /// Takes up to min(max_samples, loan_capacity()) samples in any state.
  LoanedSamples<T> Take(int max_samples = 1 << 30) const {
    return LoanedSamples<T>(handle(), loan_capacity_, std::min(max_samples, loan_capacity_),
                            LoanedSamples<T>::Access::kTake, DDS_ANY_STATE);
  }
  /// Reads (leaving them in the reader) up to loan_capacity() samples of alive instances.
  LoanedSamples<T> ReadAlive() const {
    return LoanedSamples<T>(handle(), loan_capacity_, loan_capacity_, LoanedSamples<T>::Access::kRead,
                            DDS_ANY_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_ALIVE_INSTANCE_STATE);
  }
  /// Takes (and drops) the samples of disposed or writer-less instances, so a
  /// reader that only ever reads does not keep them forever. @returns how many.
  int PurgeNotAlive() const {
    constexpr std::uint32_t kNotAlive = DDS_ANY_SAMPLE_STATE | DDS_ANY_VIEW_STATE |
                                        DDS_NOT_ALIVE_DISPOSED_INSTANCE_STATE |
                                        DDS_NOT_ALIVE_NO_WRITERS_INSTANCE_STATE;
    int purged = 0;
    for (;;) {
      const LoanedSamples<T> samples(handle(), loan_capacity_, loan_capacity_, LoanedSamples<T>::Access::kTake,
                                     kNotAlive);
      if (samples.empty()) return purged;
      purged += samples.size();
    }
  }
  // No WaitForHistoricalData(): Cyclone 0.10's dds_reader_wait_for_historical_data
  // returns at once for transient-local readers, so it proves nothing.

  /// Number of writers currently matched.
  int MatchedWriters() const {
    dds_subscription_matched_status_t status{};
    Check(dds_get_subscription_matched_status(handle(), &status), "dds_get_subscription_matched_status");
    return static_cast<int>(status.current_count);
  }
  /// Writers alive under their liveliness QoS.
  int AliveWriters() const {
    dds_liveliness_changed_status_t status{};
    Check(dds_get_liveliness_changed_status(handle(), &status), "dds_get_liveliness_changed_status");
    return static_cast<int>(status.alive_count);
  }

 private:
  int loan_capacity_{64};
};

/// Participant GUIDs of the readers matched with `writer`.
std::vector<Guid> MatchedReaderParticipants(dds_entity_t writer);

/// Whether a participant's reader is matched with `writer`, re-reading the
/// matched readers only when the writer's matched counts changed: a check is then
/// one status call, not a query per matched reader. Thread-safe.
class MatchedParticipants {
 public:
  explicit MatchedParticipants(dds_entity_t writer) : writer_(writer) {}
  /// @throws DdsError.
  bool Contains(const Guid& participant);

 private:
  const dds_entity_t writer_;
  std::mutex mutex_;
  std::vector<Guid> participants_;
  std::uint32_t total_{0}, current_{0};
  bool valid_{false};
};

/// The participant GUID of each writer matched with `reader`, by its publication
/// handle (dds_sample_info_t::publication_handle): looked up once per writer,
/// then remembered (handles are never reused; the memory is bounded). Thread-safe.
class WriterParticipants {
 public:
  explicit WriterParticipants(dds_entity_t reader) : reader_(reader) {}
  /// The writer's participant, or nullopt when it is not (or no longer) matched.
  std::optional<Guid> Find(dds_instance_handle_t publication);

 private:
  static constexpr std::size_t kMaxRemembered = 4096;
  const dds_entity_t reader_;
  std::mutex mutex_;
  std::unordered_map<dds_instance_handle_t, Guid> participants_;
};

template <typename T>
class Writer : public Entity {
 public:
  Writer() = default;
  Writer(const Participant& participant, const Topic& topic, const Qos& qos)
      : Entity(Check(dds_create_writer(participant.handle(), topic.handle(), qos.get(), nullptr),
                     "dds_create_writer")) {}
  void Write(const T& sample) const { Check(dds_write(handle(), &sample), "dds_write"); }
  /// Disposes the instance of `key_sample`'s key, then unregisters it so that the
  /// writer forgets it (late joiners of a transient-local topic do not see it).
  void DisposeAndUnregister(const T& key_sample) const {
    Check(dds_dispose(handle(), &key_sample), "dds_dispose");
    Check(dds_unregister_instance(handle(), &key_sample), "dds_unregister_instance");
  }
  int MatchedReaders() const {
    dds_publication_matched_status_t status{};
    Check(dds_get_publication_matched_status(handle(), &status), "dds_get_publication_matched_status");
    return static_cast<int>(status.current_count);
  }
  /// True when a reader of the participant `guid` is matched.
  bool IsMatchedWith(const Guid& guid) const {
    for (const Guid& g : MatchedReaderParticipants(handle())) {
      if (g == guid) return true;
    }
    return false;
  }
};

/// Triggers a wait set from another thread (e.g. to stop a service loop).
class GuardCondition : public Entity {
 public:
  explicit GuardCondition(const Participant& participant);
  void Set(bool triggered) const;
  bool triggered() const;
};

/// Triggers when `reader` has samples in any state.
class ReadCondition : public Entity {
 public:
  explicit ReadCondition(const Entity& reader);
};

class WaitSet : public Entity {
 public:
  explicit WaitSet(const Participant& participant);
  /// Attaches `entity`; Wait() returns `token` when it triggers.
  void Attach(const Entity& entity, dds_attach_t token) const;
  void Detach(const Entity& entity) const;
  /// Waits up to `timeout` (negative: forever); returns the tokens of the triggered
  /// entities (empty on timeout).
  std::vector<dds_attach_t> Wait(std::chrono::nanoseconds timeout) const;
};

}  // namespace grasp::dds
