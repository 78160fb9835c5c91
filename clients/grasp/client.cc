#include "grasp/client.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <unordered_map>
#include <vector>

#include "graspd.h"
#include "grasp/dds_entities.h"
#include "grasp/graspd_topics.h"
#include "grasp/wire_codec.h"

namespace grasp {
namespace internal {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr milliseconds kMatchPoll{10};
// How long Services() waits, after the first status, for those of the other
// matched services.
constexpr milliseconds kStatusSettle{300};
constexpr milliseconds kRetryPoll{50};
// How long a call waits for a matched service's status before sending to any service.
constexpr milliseconds kStatusWait{500};
constexpr std::size_t kMaxLostServices = 1024;
// A killed graspd stops renewing its participant's lease, so it is noticed when
// that ends (not at its writers' liveliness lease): the lease is the config's.
constexpr const char* kLostWhen =
    " (a killed graspd is noticed when its participant's lease ends: LeaseDuration in the Cyclone config, 2 s in "
    "deploy's, 10 s by default)";

class ClientImpl {
 public:
  explicit ClientImpl(const ClientOptions& options)
      : options_(options),
        participant_(static_cast<dds_domainid_t>(options.domain_id)),
        topics_(participant_),
        plan_writer_(participant_, topics_.plan_request, dds::RequestReplyQos()),
        plan_reader_(participant_, topics_.plan_reply, dds::RequestReplyQos()),
        object_writer_(participant_, topics_.object_request, dds::RequestReplyQos()),
        object_reader_(participant_, topics_.object_reply, dds::RequestReplyQos()),
        catalogue_reader_(participant_, topics_.catalogue, dds::CatalogueQos(), kMaxCatalogueObjects),
        status_reader_(participant_, topics_.status, dds::StatusReaderQos()),
        plan_request_matched_(plan_writer_.handle()),
        object_request_matched_(object_writer_.handle()),
        plan_repliers_(plan_reader_.handle()),
        object_repliers_(object_reader_.handle()) {
    // Replies are taken by data-available listeners on the Cyclone thread that
    // delivers them and handed straight to the waiting call: one thread wake-up
    // fewer per reply than a receiving thread of our own.
    dds_return_t plan_rc = 0, object_rc = 0;
    {
      const dds::Listener listener(this);
      dds_lset_data_available(listener.get(), &ClientImpl::OnReplies);
      dds_lset_liveliness_changed(listener.get(), &ClientImpl::OnReplyWriterLiveliness);
      dds_lset_subscription_matched(listener.get(), &ClientImpl::OnReplyWriterMatched);
      plan_rc = dds_set_listener(plan_reader_.handle(), listener.get());
      object_rc = dds_set_listener(object_reader_.handle(), listener.get());
    }
    try {
      dds::Check(plan_rc, "dds_set_listener");
      dds::Check(object_rc, "dds_set_listener");
      NoteMatchedReplyWriters(plan_reader_.handle());
      NoteMatchedReplyWriters(object_reader_.handle());
    } catch (...) {
      ClearListeners();  // no destructor runs: the members go, the readers' listeners must not
      throw;
    }
  }

  ~ClientImpl() { ClearListeners(); }

  Id16 client_id() const { return participant_.guid(); }

  bool WaitForService(Clock::time_point deadline) const {
    for (;;) {
      if (plan_writer_.MatchedReaders() > 0 && plan_reader_.MatchedWriters() > 0 &&
          object_writer_.MatchedReaders() > 0 && object_reader_.MatchedWriters() > 0) {
        return true;
      }
      if (Clock::now() >= deadline) return false;
      std::this_thread::sleep_for(kMatchPoll);
    }
  }

  PlanReply Plan(const PlanCall& call, milliseconds timeout) {
    const Clock::time_point deadline = Clock::now() + timeout;
    const std::uint64_t id = next_id_++;
    wire::PlanRequestEncoder encoder(client_id(), id, call);  // throws before anything is sent
    PlanReply reply = Call(plan_pending_, encoder, plan_writer_, id, deadline, "plan request", call.object);
    reply.max_sets = encoder.sample().max_sets;
    return reply;
  }

  ObjectReply Object(const ObjectCall& call, milliseconds timeout) {
    const Clock::time_point deadline = Clock::now() + timeout;
    const std::uint64_t id = next_id_++;
    wire::ObjectRequestEncoder encoder(client_id(), id, call);
    // An unload goes to a service holding the object. So does a load where one
    // holds the name (which refuses it: with several services on a domain, one
    // name must not come to mean two objects); else any service.
    const bool unload = call.operation == ObjectCall::Operation::kUnload;
    return Call(object_pending_, encoder, object_writer_, id, deadline, "object request", call.name,
                /*require_holder=*/unload);
  }

  std::vector<ObjectInfo> Objects(milliseconds timeout) const {
    const Clock::time_point deadline = Clock::now() + timeout;
    Services(Remaining(deadline));  // waits for a status
    AwaitCatalogue(deadline);
    return ReadCatalogue();
  }

  // Transient-local history arrives some time after matching, and Cyclone cannot
  // tell when it is complete; the services' statuses say how many objects they
  // have, so wait until at least that many are known (or `deadline`).
  void AwaitCatalogue(Clock::time_point deadline) const {
    while (!CatalogueComplete() && Clock::now() < deadline) std::this_thread::sleep_for(kMatchPoll);
  }

  // At least as many catalogue entries known as the live services' statuses
  // count (each service's objects are instances of their own).
  bool CatalogueComplete() const {
    int expected = 0;
    {
      status_reader_.PurgeNotAlive();
      const dds::LoanedSamples<graspd_ServiceStatus> samples = status_reader_.ReadAlive();
      for (int i = 0; i < samples.size(); ++i) {
        if (samples.info(i).valid_data) expected += samples[i].objects;
      }
    }
    catalogue_reader_.PurgeNotAlive();
    return catalogue_reader_.ReadAlive().size() >= expected;
  }

  std::vector<ObjectInfo> ReadCatalogue() const {
    std::vector<ObjectInfo> out;
    catalogue_reader_.PurgeNotAlive();
    const dds::LoanedSamples<graspd_ObjectInfo> samples = catalogue_reader_.ReadAlive();
    for (int i = 0; i < samples.size(); ++i) {
      if (!samples.info(i).valid_data) continue;
      try {
        out.push_back(wire::DecodeObjectInfo(samples[i]));
      } catch (const std::invalid_argument&) {
        // A malformed entry from a foreign writer is not an object.
      }
    }
    std::sort(out.begin(), out.end(), [](const ObjectInfo& a, const ObjectInfo& b) {
      return a.report.name != b.report.name ? a.report.name < b.report.name : a.service_id < b.service_id;
    });
    return out;
  }

  std::vector<ServiceInfo> Services(milliseconds timeout) const {
    const Clock::time_point deadline = Clock::now() + timeout;
    WaitForWriter(status_reader_, deadline);
    std::vector<ServiceInfo> out;
    // Once one status is in, the others of the matched services follow soon:
    // wait for them a little (each service's status arrives on its own), so that
    // several graspd on a domain are listed together.
    std::optional<Clock::time_point> settle;
    for (;;) {
      out.clear();
      status_reader_.PurgeNotAlive();
      const dds::LoanedSamples<graspd_ServiceStatus> samples = status_reader_.ReadAlive();
      for (int i = 0; i < samples.size(); ++i) {
        if (!samples.info(i).valid_data) continue;
        try {
          out.push_back(wire::DecodeServiceStatus(samples[i]));
        } catch (const std::invalid_argument&) {
        }
      }
      const Clock::time_point now = Clock::now();
      if (!out.empty() && !settle) settle = std::min(deadline, now + kStatusSettle);
      const bool all = !out.empty() && static_cast<int>(out.size()) >= status_reader_.MatchedWriters();
      if (all || (settle && now >= *settle) || now >= deadline) return out;
      std::this_thread::sleep_for(kMatchPoll);
    }
  }

  bool ServiceAlive() const { return status_reader_.AliveWriters() > 0; }

 private:
  template <typename Reply>
  using Pending = std::unordered_map<std::uint64_t, std::promise<Reply>>;

  static milliseconds Remaining(Clock::time_point deadline) {
    return std::max(milliseconds(0), std::chrono::duration_cast<milliseconds>(deadline - Clock::now()));
  }

  template <typename T>
  static void WaitForWriter(const dds::Reader<T>& reader, Clock::time_point deadline) {
    while (reader.MatchedWriters() == 0 && Clock::now() < deadline) std::this_thread::sleep_for(kMatchPoll);
  }

  // `holding`: the object the serving service must hold, when one does (empty:
  // any service). With require_holder the call waits a little for a holder to be
  // known; without, only until the catalogue is complete.
  template <typename Reply, typename Encoder, typename Sample>
  Reply Call(Pending<Reply>& pending, Encoder& encoder, const dds::Writer<Sample>& writer, std::uint64_t id,
             Clock::time_point deadline, const char* what, const std::string& holding, bool require_holder = true) {
    if (!WaitForService(deadline)) {
      throw TimeoutError(std::string("no graspd matched on DDS domain ") + std::to_string(options_.domain_id) +
                         " before the " + what + " timed out");
    }
    std::future<Reply> future;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      future = pending[id].get_future();
    }
    // However the call ends (a reply, a timeout, a lost service, a DDS error
    // thrown mid-call), its entry goes; a reply already delivered erased it.
    struct Forget {
      ClientImpl* self;
      Pending<Reply>* pending;
      std::uint64_t id;
      ~Forget() {
        std::lock_guard<std::mutex> lock(self->mutex_);
        pending->erase(id);
      }
    } forget{this, &pending, id};
    // The service's status (transient-local) follows its match closely: wait a
    // little for it, so the request names its service and a loss is noticed.
    const Clock::time_point status_wait = std::min(deadline, Clock::now() + kStatusWait);
    // A new client's statuses and catalogue history arrive a service at a time:
    // wait a little for a service holding the object, then take any (which then
    // answers UNKNOWN_OBJECT if none does).
    Id16 target{};  // all zero: none known yet, any service
    for (;;) {
      target = ChooseService(holding);
      // Settled once the chosen service is one known to hold the object (its
      // catalogue entry and its status may arrive in either order).
      const bool settled = target != Id16{} && (holding.empty() || HoldersOf(holding).count(target) > 0 ||
                                                (!require_holder && CatalogueComplete()));
      if (settled || Clock::now() >= status_wait) break;
      std::this_thread::sleep_for(milliseconds(2));
    }
    Address(encoder, target);
    WaitForTarget(writer, target, deadline);
    bool unmatched = false;  // no service matched since the last send
    std::set<Id16> sent_to;  // sent to any service: those that could answer it
    Clock::time_point next_send = Clock::now();
    for (;;) {
      if (Clock::now() >= next_send) {
        if (target == Id16{} || Lost(target)) {  // a retry goes to a live service
          target = ChooseService(holding);
          Address(encoder, target);
          WaitForTarget(writer, target, deadline);
        }
        writer.Write(encoder.sample());  // first send, or a retry with the same id (idempotent)
        next_send = Clock::now() + options_.retry_interval;
        unmatched = false;
        if (target == Id16{}) sent_to = LiveReplyOwners();  // any of them may answer
      }
      if (future.wait_until(std::min(deadline, Clock::now() + kRetryPoll)) == std::future_status::ready) {
        return future.get();
      }
      if (Clock::now() >= deadline) {
        throw TimeoutError(std::string("no reply to ") + what + " " + std::to_string(id) + " from graspd in time");
      }
      // Sent to any service: watch the one that will most likely answer.
      if (target == Id16{}) target = ChooseService(holding);
      // Addressed to nobody in particular (no status was known) and every
      // service that could answer it has gone: as lost as a named one.
      if (target == Id16{} && options_.fail_when_service_lost && !sent_to.empty() && AllLost(sent_to)) {
        if (future.wait_for(milliseconds(0)) == std::future_status::ready) return future.get();
        throw ServiceLostError("every graspd matched when " + std::string(what) + " " + std::to_string(id) +
                               " was sent left or lost liveliness before answering" + kLostWhen);
      }
      if (target != Id16{} && Lost(target)) {
        if (options_.fail_when_service_lost) {
          if (future.wait_for(milliseconds(0)) == std::future_status::ready) return future.get();
          throw ServiceLostError("graspd " + dds::ToHex(target) + " left or lost liveliness before it answered " +
                                 what + " " + std::to_string(id) + kLostWhen);
        }
        const Id16 next = ChooseService(holding);
        if (next != Id16{} && next != target) next_send = Clock::now();  // another live service: move there
      }
      // A request in flight to a service that died is lost with it: as soon as a
      // service is matched again (e.g. restarted), send the same id again.
      const bool matched = WaitForService(Clock::now());
      if (!matched) unmatched = true;
      if (unmatched && matched) next_send = Clock::now();
    }
  }

  // ---- services: which one to address, and which are lost -----------------------

  // A volatile writer delivers only to readers it has matched: before a request
  // goes to `target`, its request reader must be matched (other services' matches
  // do not count). Returns at the deadline regardless (the call then times out).
  template <typename Sample>
  void WaitForTarget(const dds::Writer<Sample>& writer, const Id16& target, Clock::time_point deadline) {
    if (target == Id16{}) return;
    dds::MatchedParticipants& matched =
        writer.handle() == plan_writer_.handle() ? plan_request_matched_ : object_request_matched_;
    while (!matched.Contains(target) && Clock::now() < deadline) std::this_thread::sleep_for(milliseconds(1));
  }

  // Liveliness of the service's reply writers, reported per writer: the
  // participant (service) of a writer that lost it is lost until it shows life.
  static void OnReplyWriterLiveliness(dds_entity_t reader, dds_liveliness_changed_status_t status, void* arg) {
    if (status.alive_count_change == 0) return;
    auto* self = static_cast<ClientImpl*>(arg);
    const std::optional<Id16> service = self->OwnerOf(reader, status.last_publication_handle);
    if (!service) return;
    std::lock_guard<std::mutex> lock(self->services_mutex_);
    if (status.alive_count_change < 0) {
      self->MarkLost(*service);
    } else {
      self->MarkAlive(*service);
    }
  }

  // A reply writer unmatched (its participant's lease ran out, or it left) is
  // lost too: by then Cyclone no longer says whose it was, so owners are noted
  // when writers match. Otherwise a writer unmatched before its liveliness
  // change is reported would leave its service looking alive.
  static void OnReplyWriterMatched(dds_entity_t reader, dds_subscription_matched_status_t status, void* arg) {
    auto* self = static_cast<ClientImpl*>(arg);
    if (status.current_count_change > 0) {
      self->OwnerOf(reader, status.last_publication_handle);  // notes it
      return;
    }
    if (status.current_count_change == 0) return;
    self->LoseOwner(status.last_publication_handle);
  }

  // An unmatched reply writer's service is lost, and the writer forgotten.
  void LoseOwner(dds_instance_handle_t publication) {
    std::lock_guard<std::mutex> lock(services_mutex_);
    const auto it = owners_.find(publication);
    if (it == owners_.end()) return;  // never noted, or already lost
    MarkLost(it->second);
    owners_.erase(it);
  }

  // The participant of a matched reply writer, noted for when it is unmatched.
  std::optional<Id16> OwnerOf(dds_entity_t reader, dds_instance_handle_t publication) {
    {
      std::lock_guard<std::mutex> lock(services_mutex_);
      const auto it = owners_.find(publication);
      if (it != owners_.end()) return it->second;
    }
    dds_builtintopic_endpoint_t* data = dds_get_matched_publication_data(reader, publication);
    if (data == nullptr) return std::nullopt;  // unmatched meanwhile
    Id16 service{};
    for (std::size_t i = 0; i < service.size(); ++i) service[i] = data->participant_key.v[i];
    dds_builtintopic_free_endpoint(data);
    std::lock_guard<std::mutex> lock(services_mutex_);
    owners_[publication] = service;
    MarkAlive(service);  // matched (again, after a partition): alive
    return service;
  }

  // Waits for listener calls in progress, before the pending maps go.
  void ClearListeners() {
    dds_set_listener(plan_reader_.handle(), nullptr);
    dds_set_listener(object_reader_.handle(), nullptr);
  }

  // Writers matched before the listeners were set. Runs beside the listener: a
  // writer unmatched between OwnerOf's look-up and its note found no owner to
  // mark lost, so each noted writer is checked again and, if gone, lost here.
  void NoteMatchedReplyWriters(dds_entity_t reader) {
    const dds_return_t count = dds_get_matched_publications(reader, nullptr, 0);
    if (count <= 0) return;
    std::vector<dds_instance_handle_t> handles(static_cast<std::size_t>(count) + 8);  // room for late ones
    const dds_return_t n = dds_get_matched_publications(reader, handles.data(), handles.size());
    for (dds_return_t i = 0; i < std::min<dds_return_t>(n, static_cast<dds_return_t>(handles.size())); ++i) {
      const dds_instance_handle_t publication = handles[static_cast<std::size_t>(i)];
      if (!OwnerOf(reader, publication)) continue;
      dds_builtintopic_endpoint_t* data = dds_get_matched_publication_data(reader, publication);
      if (data != nullptr) {
        dds_builtintopic_free_endpoint(data);
        continue;
      }
      LoseOwner(publication);  // (a no-op if the listener saw it go)
    }
  }

  bool Lost(const Id16& service) const {
    std::lock_guard<std::mutex> lock(services_mutex_);
    return lost_.count(service) > 0;
  }

  bool AllLost(const std::set<Id16>& services) const {
    std::lock_guard<std::mutex> lock(services_mutex_);
    return std::all_of(services.begin(), services.end(), [&](const Id16& s) { return lost_.count(s) > 0; });
  }

  // The participants of the matched reply writers not known to be lost.
  std::set<Id16> LiveReplyOwners() const {
    std::lock_guard<std::mutex> lock(services_mutex_);
    std::set<Id16> out;
    for (const auto& [handle, owner] : owners_) {
      if (lost_.count(owner) == 0) out.insert(owner);
    }
    return out;
  }

  // Lost services are remembered (a restarted graspd comes back with a new id),
  // the oldest forgotten past kMaxLostServices. Under services_mutex_.
  void MarkLost(const Id16& service) {
    if (!lost_.insert(service).second) return;
    lost_order_.push_back(service);
    while (lost_order_.size() > kMaxLostServices) {
      lost_.erase(lost_order_.front());
      lost_order_.pop_front();
    }
  }
  void MarkAlive(const Id16& service) {
    if (lost_.erase(service) == 0) return;
    lost_order_.erase(std::find(lost_order_.begin(), lost_order_.end(), service));
  }

  // The services whose catalogue entries name `object`.
  std::set<Id16> HoldersOf(const std::string& object) const {
    std::set<Id16> holders;
    catalogue_reader_.PurgeNotAlive();
    const dds::LoanedSamples<graspd_ObjectInfo> samples = catalogue_reader_.ReadAlive();
    for (int i = 0; i < samples.size(); ++i) {
      if (samples.info(i).valid_data && object == samples[i].name) holders.insert(wire::ToId16(samples[i].service_id));
    }
    return holders;
  }

  // Addresses the request to `target` (all zero: any service).
  void Address(wire::ObjectRequestEncoder& encoder, const Id16& target) const { encoder.set_service_id(target); }
  void Address(wire::PlanRequestEncoder& encoder, const Id16& target) const {
    encoder.set_service_id(target);
    if (encoder.set_limit() == PlanCall::SetLimit::kAsSet) return;
    // The target's own limit, or for any service the smallest known.
    std::int64_t limit = 0;
    std::lock_guard<std::mutex> lock(services_mutex_);
    const dds::LoanedSamples<graspd_ServiceStatus> samples = status_reader_.ReadAlive();
    for (int i = 0; i < samples.size(); ++i) {
      if (!samples.info(i).valid_data || samples[i].max_sets < 1) continue;
      const Id16 id = wire::ToId16(samples[i].service_id);
      if (target != Id16{} ? id != target : samples[i].state != graspd_STATE_RUNNING || lost_.count(id) > 0) continue;
      limit = limit == 0 ? samples[i].max_sets : std::min<std::int64_t>(limit, samples[i].max_sets);
    }
    std::int64_t sets = encoder.requested_max_sets();  // none known: as set
    if (limit > 0) sets = encoder.set_limit() == PlanCall::SetLimit::kLimit ? limit : std::min(sets, limit);
    encoder.set_max_sets(sets);
  }

  // The live service with the fewest requests queued and running (then the
  // lowest id), from the status topic, among those holding `object` when any
  // does (with several services on a domain, not all hold every object); all
  // zero when none is known. Without an object, re-read only when the status
  // writers' liveliness or matching changed.
  Id16 ChooseService(const std::string& object = {}) const {
    const std::set<Id16> holders = object.empty() ? std::set<Id16>() : HoldersOf(object);
    dds_liveliness_changed_status_t alive{};
    dds_subscription_matched_status_t matched{};
    dds::Check(dds_get_liveliness_changed_status(status_reader_.handle(), &alive), "dds_get_liveliness_changed_status");
    dds::Check(dds_get_subscription_matched_status(status_reader_.handle(), &matched),
               "dds_get_subscription_matched_status");
    const std::array<std::uint32_t, 3> signature{alive.alive_count, alive.not_alive_count, matched.total_count};
    std::unique_lock<std::mutex> lock(services_mutex_);
    if (holders.empty() && chosen_ != Id16{} && signature == chosen_signature_ && lost_.count(chosen_) == 0) {
      return chosen_;
    }
    status_reader_.PurgeNotAlive();
    const dds::LoanedSamples<graspd_ServiceStatus> samples = status_reader_.ReadAlive();
    Id16 best{};
    long best_load = 0;
    for (int i = 0; i < samples.size(); ++i) {
      if (!samples.info(i).valid_data) continue;
      const graspd_ServiceStatus& st = samples[i];
      const Id16 id = wire::ToId16(st.service_id);
      if (st.state != graspd_STATE_RUNNING || lost_.count(id) > 0) continue;
      if (!holders.empty() && holders.count(id) == 0) continue;
      const long load = static_cast<long>(st.queue_depth) + static_cast<long>(st.in_flight);
      if (best == Id16{} || load < best_load || (load == best_load && id < best)) {
        best = id;
        best_load = load;
      }
    }
    if (!holders.empty()) {
      if (best != Id16{}) return best;
      lock.unlock();
      return ChooseService();  // no live holder: any service (it answers UNKNOWN_OBJECT)
    }
    chosen_ = best;
    chosen_signature_ = signature;
    return best;
  }

  template <typename Sample, typename Reply, typename Decode>
  void Drain(const dds::Reader<Sample>& reader, dds::WriterParticipants& repliers, Pending<Reply>& pending,
             Decode decode) {
    const Id16 me = client_id();
    for (;;) {
      const dds::LoanedSamples<Sample> samples = reader.Take();
      if (samples.empty()) return;
      for (int i = 0; i < samples.size(); ++i) {
        if (!samples.info(i).valid_data) continue;
        const Sample& s = samples[i];
        if (wire::ToId16(s.client_id) != me) continue;  // another client's reply
        Reply reply;
        try {
          reply = decode(s);
        } catch (const std::invalid_argument& e) {
          reply = Reply{};
          reply.status = ReplyStatus::kInternalError;
          reply.message = std::string("malformed reply: ") + e.what();
        }
        reply.service_id = repliers.Find(samples.info(i).publication_handle).value_or(Id16{});
        std::lock_guard<std::mutex> lock(mutex_);
        const auto it = pending.find(s.request_id);
        if (it == pending.end()) continue;  // a duplicate reply to a retry, or timed out
        it->second.set_value(std::move(reply));
        pending.erase(it);
      }
    }
  }

  static void OnReplies(dds_entity_t reader, void* arg) {
    auto* self = static_cast<ClientImpl*>(arg);
    try {
      if (reader == self->plan_reader_.handle()) {
        self->Drain(self->plan_reader_, self->plan_repliers_, self->plan_pending_, wire::DecodePlanReply);
      } else {
        self->Drain(self->object_reader_, self->object_repliers_, self->object_pending_, wire::DecodeObjectReply);
      }
    } catch (const std::exception&) {
      // A failing take is retried on the next arrival; a lost reply, by the retry.
    }
  }

  ClientOptions options_;
  dds::Participant participant_;
  dds::GraspdTopics topics_;
  dds::Writer<graspd_PlanRequest> plan_writer_;
  dds::Reader<graspd_PlanReply> plan_reader_;
  dds::Writer<graspd_ObjectRequest> object_writer_;
  dds::Reader<graspd_ObjectReply> object_reader_;
  dds::Reader<graspd_ObjectInfo> catalogue_reader_;
  dds::Reader<graspd_ServiceStatus> status_reader_;
  std::mutex mutex_;
  Pending<PlanReply> plan_pending_;
  Pending<ObjectReply> object_pending_;
  std::atomic<std::uint64_t> next_id_{1};
  dds::MatchedParticipants plan_request_matched_, object_request_matched_;
  // Which service wrote each reply (PlanReply::service_id).
  dds::WriterParticipants plan_repliers_, object_repliers_;
  mutable std::mutex services_mutex_;
  std::set<Id16> lost_;
  std::deque<Id16> lost_order_;  // lost_ in the order of loss
  std::map<dds_instance_handle_t, Id16> owners_;  // matched reply writers' participants
  mutable Id16 chosen_{};
  mutable std::array<std::uint32_t, 3> chosen_signature_{};
};

}  // namespace internal

namespace {
// Cyclone takes -1 as its default domain (0) and fails on others without a word.
const ClientOptions& CheckedOptions(const ClientOptions& options) {
  if (options.domain_id < 0 || options.domain_id > kMaxDomainId) {
    throw std::invalid_argument("ClientOptions::domain_id " + std::to_string(options.domain_id) + " is not in 0.." +
                                std::to_string(kMaxDomainId));
  }
  if (options.retry_interval <= std::chrono::milliseconds(0)) {
    throw std::invalid_argument("ClientOptions::retry_interval " + std::to_string(options.retry_interval.count()) +
                                " ms must be > 0");
  }
  return options;
}
}  // namespace

Client::Client(const ClientOptions& options)
    : impl_(std::make_unique<internal::ClientImpl>(CheckedOptions(options))) {}
Client::~Client() = default;

Id16 Client::client_id() const { return impl_->client_id(); }

bool Client::WaitForService(std::chrono::milliseconds timeout) {
  return impl_->WaitForService(internal::Clock::now() + timeout);
}

PlanReply Client::Plan(const PlanCall& call, std::chrono::milliseconds timeout) {
  return impl_->Plan(call, timeout);
}

std::future<PlanReply> Client::PlanAsync(const PlanCall& call, std::chrono::milliseconds timeout) {
  return std::async(std::launch::async, [this, call, timeout] { return impl_->Plan(call, timeout); });
}

ObjectReply Client::Object(const ObjectCall& call, std::chrono::milliseconds timeout) {
  return impl_->Object(call, timeout);
}

ObjectReply Client::LoadPrimitive(const std::string& name, const std::string& spec,
                                  std::chrono::milliseconds timeout) {
  ObjectCall call;
  call.operation = ObjectCall::Operation::kLoadPrimitive;
  call.name = name;
  call.source = spec;
  return impl_->Object(call, timeout);
}

ObjectReply Client::Unload(const std::string& name, std::chrono::milliseconds timeout) {
  ObjectCall call;
  call.operation = ObjectCall::Operation::kUnload;
  call.name = name;
  return impl_->Object(call, timeout);
}

std::vector<ObjectInfo> Client::Objects(std::chrono::milliseconds timeout) { return impl_->Objects(timeout); }

std::vector<ServiceInfo> Client::Services(std::chrono::milliseconds timeout) { return impl_->Services(timeout); }

bool Client::ServiceAlive() const { return impl_->ServiceAlive(); }

}  // namespace grasp
