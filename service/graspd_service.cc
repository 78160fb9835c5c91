#include "graspd_service.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cassert>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <malloc.h>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <type_traits>
#include <vector>

#include "graspd.h"
#include "grasp/dds_entities.h"
#include "grasp/graspd_topics.h"
#include "grasp/wire_codec.h"
#include "log_line.h"
#include "model_paths.h"
#include "object_names.h"
#include "reply_cache.h"
#include "reply_instances.h"
#include "worker_pool.h"

#ifndef GRASPD_VERSION
#define GRASPD_VERSION "0.0.0"
#endif

namespace grasp::service {

static_assert(kMaxObjectNameBytes == static_cast<std::size_t>(graspd_MAX_NAME_LENGTH), "the IDL's bound");

namespace {
// Fewest surface samples an object may have: fewer cannot place five fingers
// apart, let alone give a choice of grasps.
constexpr int kMinSampleCount = 16;

std::string Format(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}
}  // namespace

void ValidateServiceOptions(const ServiceOptions& o) {
  const auto fail = [](const std::string& field, const std::string& value, const std::string& rule) {
    throw std::invalid_argument("service option " + field + " " + value + " " + rule);
  };
  if (o.domain_id < 0 || o.domain_id > kMaxDomainId) {
    fail("domain", std::to_string(o.domain_id), "must be in 0.." + std::to_string(kMaxDomainId));
  }
  if (o.threads < 0 || o.threads > 256) fail("threads", std::to_string(o.threads), "must be in 0..256");
  if (o.queue_capacity < 0) fail("queue_capacity", std::to_string(o.queue_capacity), "must be >= 0");
  // (Bounded above so that it converts to clock ticks without overflow.)
  if (o.reply_match_timeout.count() < 0 || o.reply_match_timeout > std::chrono::hours(24)) {
    fail("reply_match_timeout", std::to_string(o.reply_match_timeout.count()) + " ms", "must be in 0..86400000");
  }
  const ServiceLimits& l = o.limits;
  if (l.max_sets < 1) fail("limits.max_sets", std::to_string(l.max_sets), "must be >= 1");
  if (!(l.max_time_budget_ms > 0) || !std::isfinite(l.max_time_budget_ms)) {
    fail("limits.max_time_budget_ms", Format(l.max_time_budget_ms), "must be finite and > 0");
  }
  if (!(l.max_deadline_ms > 0) || !std::isfinite(l.max_deadline_ms)) {
    fail("limits.max_deadline_ms", Format(l.max_deadline_ms), "must be finite and > 0");
  }
  if (!(l.default_deadline_ms > 0) || l.default_deadline_ms > l.max_deadline_ms) {
    fail("limits.default_deadline_ms", Format(l.default_deadline_ms),
         "must be in (0, " + Format(l.max_deadline_ms) + "] (max_deadline_ms)");
  }
  if (l.max_top_k < 1 || l.max_top_k > graspd_MAX_GRASPS) {
    fail("limits.max_top_k", std::to_string(l.max_top_k), "must be in 1.." + std::to_string(graspd_MAX_GRASPS));
  }
  if (l.max_mesh_bytes < 0 || l.max_mesh_bytes > graspd_MAX_MESH_BYTES) {
    fail("limits.max_mesh_bytes", std::to_string(l.max_mesh_bytes), "must be in 0.." + std::to_string(graspd_MAX_MESH_BYTES));
  }
  if (l.max_objects < 1 || l.max_objects > kMaxCatalogueObjects) {
    fail("limits.max_objects", std::to_string(l.max_objects),
         "must be in 1.." + std::to_string(kMaxCatalogueObjects));
  }
  if (o.max_sample_count < kMinSampleCount) {
    fail("max_sample_count", std::to_string(o.max_sample_count), "must be >= " + std::to_string(kMinSampleCount));
  }
  if (o.default_sample_count < kMinSampleCount || o.default_sample_count > o.max_sample_count) {
    fail("sample_count", std::to_string(o.default_sample_count),
         "must be in " + std::to_string(kMinSampleCount) + ".." + std::to_string(o.max_sample_count) +
             " (max_sample_count)");
  }
  if (o.reply_cache_per_client < 1) fail("reply_cache_per_client", std::to_string(o.reply_cache_per_client), "must be >= 1");
  if (o.reply_cache_clients < 1) fail("reply_cache_clients", std::to_string(o.reply_cache_clients), "must be >= 1");
  ValidateMeshSandboxLimits(o.mesh_sandbox);
}

namespace internal {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

double MsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

void Log(const std::string& line) { WriteLogLine(line); }

// `text` with every `from` replaced by `to`.
std::string ReplaceAll(std::string text, const std::string& from, const std::string& to) {
  if (from.empty()) return text;
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

int ResolveThreads(int threads) {
  if (threads > 0) return threads;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

template <typename Reply>
Reply MakeError(ReplyStatus status, std::string message) {
  Reply reply;
  reply.status = status;
  reply.message = std::move(message);
  return reply;
}

// One reply waiting to be sent.
// Who asked: the request's key and id, and the participant of the writer that
// sent it (zero if unknown), whose reply reader a reply may wait for when the
// client id is not that participant's GUID.
struct Requester {
  Id16 client{};
  std::uint64_t id{0};
  Id16 participant{};
};

struct Outgoing {
  Requester to;
  std::shared_ptr<const PlanReply> plan;      // one of plan and object is set
  std::shared_ptr<const ObjectReply> object;
  Clock::time_point since{};
};

// Worker-pool lanes: object requests are queued apart from plans, so a flood of
// plans neither delays them behind it nor fills their queue (BUSY).
constexpr int kPlanLane = 0;
constexpr int kObjectLane = 1;

// The pool has one worker more than the `threads` plan workers. Plans may use
// `threads` of them, so a load never waits for running plans; loads (up to the
// mesh sandbox's 30 s each) may use threads - 1 (at least 1), so with two plan
// workers or more uploads never stall all planning either.
int PoolWorkers(int threads) { return threads + 1; }
std::array<int, WorkerPool::kLanes> LaneLimits(int threads) {
  std::array<int, WorkerPool::kLanes> limits{};
  limits[kPlanLane] = threads;
  limits[kObjectLane] = std::max(1, threads - 1);
  return limits;
}

// Of the time left before a plan's deadline, what is kept for encoding and
// sending the reply: this much plus this share (the planner gets the rest).
constexpr double kReplyReserveMs = 0.2;
constexpr double kReplyReserveShare = 0.05;

std::string BusyMessage(const char* lane, int capacity) {
  return "the " + std::string(lane) + " queue is full (" + std::to_string(capacity) + " " + lane +
         " requests queued, its capacity); retry later";
}

}  // namespace

class ServiceImpl {
 public:
  explicit ServiceImpl(const ServiceOptions& options)
      : options_(Validated(options)),
        started_(Clock::now()),
        participant_(static_cast<dds_domainid_t>(options.domain_id)),
        topics_(participant_),
        plan_reader_(participant_, topics_.plan_request, dds::RequestReplyQos()),
        plan_writer_(participant_, topics_.plan_reply, RepliesWriterQos()),
        object_reader_(participant_, topics_.object_request, dds::RequestReplyQos()),
        object_writer_(participant_, topics_.object_reply, RepliesWriterQos()),
        catalogue_writer_(participant_, topics_.catalogue,
                          dds::CatalogueQos().AutomaticLiveliness(dds::kServiceLease)),
        status_writer_(participant_, topics_.status, dds::StatusWriterQos()),
        stop_(participant_),
        waitset_(participant_),
        plan_matched_(plan_writer_.handle()),
        object_matched_(object_writer_.handle()),
        plan_writers_(plan_reader_.handle()),
        object_writers_(object_reader_.handle()),
        plan_cache_(options.reply_cache_per_client, options.reply_cache_clients),
        object_cache_(options.reply_cache_per_client, options.reply_cache_clients),
        pool_(PoolWorkers(ResolveThreads(options.threads)),
              options.queue_capacity > 0 ? options.queue_capacity : 4 * ResolveThreads(options.threads),
              LaneLimits(ResolveThreads(options.threads))) {
    waitset_.Attach(stop_, 0);
    if (!options_.model_root.empty()) {
      std::error_code ec;
      canonical_root_ = fs::canonical(options_.model_root, ec);
      if (ec || !fs::is_directory(canonical_root_)) {
        // Why (absent, no permission, a loop), and where a link leads: a share
        // not mounted shows as a link to nothing.
        std::error_code link_ec;
        const bool link = fs::is_symlink(options_.model_root, link_ec);
        fs::path target = link ? fs::read_symlink(options_.model_root, link_ec) : fs::path();
        if (target.is_relative()) target = options_.model_root.parent_path() / target;
        throw std::invalid_argument("model root '" + options_.model_root.string() + "' is not a directory" +
                                    (ec ? ": " + ec.message() : std::string()) +
                                    (link ? " (a symbolic link to '" + target.string() + "')" : std::string()));
      }
    }
    replier_ = std::thread([this] { SendReplies(); });
  }

  ~ServiceImpl() {
    StopIntake();  // no listener may run on a half-destroyed service
    pool_.Shutdown();
    StopReplier();
  }

  int threads() const { return pool_.lane_workers(kPlanLane); }

  void AddObject(const std::string& name, std::shared_ptr<const ObjectModel> model, const std::string& source,
                 bool replace = true) {
    if (!model) throw std::invalid_argument("object '" + name + "': no model");
    // The catalogue's handle (and every plan's copy of it): once the last goes,
    // the model is freed (unless its caller keeps one) and a trim is asked for.
    const ObjectModel* raw = model.get();
    model = std::shared_ptr<const ObjectModel>(raw, [this, held = std::move(model)](const ObjectModel*) mutable {
      held.reset();
      trim_requested_ = true;
    });
    CheckObjectName(name);
    ObjectInfo info;
    info.service_id = participant_.guid();
    info.object_id = ObjectIdOf(info.service_id, name);
    info.report = model->report();
    info.report.name = name;
    if (!source.empty()) info.report.source = source;
    info.sample_count = static_cast<int>(model->samples().size());
    {
      std::unique_lock<std::shared_mutex> lock(catalogue_mutex_);
      if (!replace && catalogue_.count(name) != 0) throw std::invalid_argument(AlreadyLoaded(name));
      if (catalogue_.count(name) == 0 && static_cast<int>(catalogue_.size()) >= options_.limits.max_objects) {
        throw std::invalid_argument("name '" + name + "': the catalogue is full (limits.max_objects = " +
                                    std::to_string(options_.limits.max_objects) + ")");
      }
      info.revision = ++loads_;
      const wire::ObjectInfoEncoder encoder(info);
      // Written under the lock so that DDS sees catalogue changes in map order.
      catalogue_writer_.Write(encoder.sample());
      catalogue_[name] = Entry{std::move(model), info};
    }
    Log("loaded '" + name + "' (" + info.report.kind + ", " + std::to_string(info.sample_count) + " samples)");
    // Warnings may quote the file (assimp's): control characters are shown, not written.
    for (const std::string& warning : info.report.warnings) {
      Log("warning: object '" + name + "': " + EscapeControls(warning));
    }
    PublishStatus();
  }

  void RequestStop() { stop_.Set(true); }

  static std::string AlreadyLoaded(const std::string& name) {
    return "object '" + name + "' is already loaded; unload it first";
  }

  void Run() {
    const auto period = std::chrono::duration_cast<Clock::duration>(options_.status_period);
    PublishStatus();
    StartIntake();  // after the start-up objects are in the catalogue
    Clock::time_point next_status = Clock::now() + period;
    Log("serving on DDS domain " + std::to_string(options_.domain_id) + " with " + std::to_string(threads()) +
        " plan workers (" + std::to_string(pool_.threads()) + " in the pool, of which loads use up to " +
        std::to_string(pool_.lane_workers(kObjectLane)) + ")");
    while (!stop_.triggered()) {
      waitset_.Wait(std::max(Clock::duration::zero(), next_status - Clock::now()));
      if (Clock::now() >= next_status) {
        PublishStatus();
        FlushRefusalLog(false);
        if (trim_requested_.exchange(false)) ReleaseFreedMemory();
        next_status = Clock::now() + period;
      }
    }
    FlushRefusalLog(true);
    Log("stopping");
    shutting_down_ = true;
    cancel_plans_ = true;  // running plans stop at their next check and answer SHUTTING_DOWN
    cancel_loads_ = true;  // running mesh parsers are killed, their loads answered SHUTTING_DOWN
    PublishStatus();
    StopIntake();       // requests taken from now on are answered SHUTTING_DOWN
    DrainRequests();
    pool_.Shutdown();   // queued: SHUTTING_DOWN; running: cancelled and answered
    DrainRequests();
    StopReplier();      // flushes every reply
    AwaitReplyAcks();   // before any writer goes (see there)
    PublishStatus();
    Log("stopped after " + std::to_string(served_.load()) + " served, " + std::to_string(errors_.load()) +
        " errors");
  }

 private:
  struct Entry {
    std::shared_ptr<const ObjectModel> model;
    ObjectInfo info;
  };

  static const ServiceOptions& Validated(const ServiceOptions& options) {
    ValidateServiceOptions(options);
    return options;
  }

  // Keep-last per client, so that one stuck client cannot block the replies of
  // the others (see ReplyWriterQos()).
  static dds::Qos RepliesWriterQos() { return dds::ReplyWriterQos(dds::kServiceLease); }

  // ---- intake --------------------------------------------------------------------
  // Requests are taken by data-available listeners, on the Cyclone thread that
  // delivers them, and queued from there: no hand-off to an intake thread. The
  // listeners only take, check and queue (or answer at once; reply writes never
  // block, see ReplyWriterQos()). Cyclone runs one reader's listener at a time.

  // Each reader's listener takes from its own reader only, under its own lock:
  // a local client's plan request (delivered on its own thread) then never waits
  // behind the decoding of an upload of many MiB. Remote requests arrive on one
  // receive thread, in order, either way.
  static void OnRequests(dds_entity_t reader, void* arg) {
    auto* self = static_cast<ServiceImpl*>(arg);
    const bool plan = reader == self->plan_reader_.handle();
    try {
      plan ? self->DrainPlanRequests() : self->DrainObjectRequests();
    } catch (const std::exception& e) {
      // Retried on the next arrival.
      Log(std::string("taking ") + (plan ? "plan" : "object") + " requests failed: " + e.what());
    }
  }

  void StartIntake() {
    const dds::Listener listener(this);
    dds_lset_data_available(listener.get(), &ServiceImpl::OnRequests);
    dds::Check(dds_set_listener(plan_reader_.handle(), listener.get()), "dds_set_listener");
    dds::Check(dds_set_listener(object_reader_.handle(), listener.get()), "dds_set_listener");
    DrainRequests();  // what arrived before the listeners were set
  }

  // Waits for listener calls in progress (Cyclone's dds_set_listener does).
  void StopIntake() {
    dds_set_listener(plan_reader_.handle(), nullptr);
    dds_set_listener(object_reader_.handle(), nullptr);
  }

  void DrainRequests() {
    DrainPlanRequests();
    DrainObjectRequests();
  }

  void DrainPlanRequests() { Drain(plan_intake_mutex_, plan_reader_, plan_writers_, &ServiceImpl::TakePlanRequest); }
  void DrainObjectRequests() { Drain(object_intake_mutex_, object_reader_, object_writers_, &ServiceImpl::TakeObjectRequest); }

  // Takes every request of one reader, under that reader's lock (its listener
  // and Run() both drain).
  template <typename Request>
  void Drain(std::mutex& mutex, dds::Reader<Request>& reader, dds::WriterParticipants& writers,
             void (ServiceImpl::*take)(const Request&, const Id16&)) {
    std::lock_guard<std::mutex> lock(mutex);
    for (;;) {
      const dds::LoanedSamples<Request> samples = reader.Take();
      if (samples.empty()) return;
      for (int i = 0; i < samples.size(); ++i) {
        if (samples.info(i).valid_data) {
          const std::optional<dds::Guid> participant = writers.Find(samples.info(i).publication_handle);
          (this->*take)(samples[i], participant.value_or(Id16{}));
          // A request not yet taken when its writer went: Cyclone then adds no
          // sample without data, and the leave shows only here.
          if (samples.info(i).instance_state != DDS_ALIVE_INSTANCE_STATE) ClientGone(wire::ToId16(samples[i].client_id));
        } else if (samples.info(i).instance_state != DDS_ALIVE_INSTANCE_STATE) {
          ClientGone(wire::ToId16(samples[i].client_id));  // only the key is valid
        }
      }
    }
  }

  // A client's request instance was disposed or lost its writers: forget its
  // cached replies, and unregister its instances of the reply topics once no
  // reply to it is pending, so that neither the service nor the readers of the
  // reply topics accumulate state for every client served (each graspctl run is
  // a new client). Its pending replies are still sent while its reply reader is
  // matched: it may only have disposed a request, or closed one request writer.
  void ClientGone(const Id16& client) {
    plan_cache_.ForgetClient(client);
    object_cache_.ForgetClient(client);
    if (reply_instances_.Left(client)) UnregisterClient(client);
  }

  // Whether a queued request's client left (its request instance stopped being
  // alive: disposed, unregistered, or its writers gone, as when its participant
  // ends) at least reply_match_timeout ago and no reply reader of it is matched:
  // its reply would be dropped (TrySend), so the work is not done. A graspctl
  // that timed out behind long loads had exited, and its load, run anyway, put
  // an object in the catalogue that the user had been told was not loaded. The
  // grace is that a reply gets: a client whose request writer went at once, and
  // whose reader matches late, is still served.
  bool LeftWhileQueued(const Requester& to, bool plan) {
    return reply_instances_.GoneFor(to.client) >= options_.reply_match_timeout && !ReaderMatched(to, plan);
  }

  // Drops a request LeftWhileQueued(): nothing is written (nobody reads it) or
  // cached (a retry, were there one, is run).
  template <typename Reply>
  void SkipLeft(const char* kind, const Requester& to, ReplyCache<Reply>* cache) {
    cache->Forget(to.client, to.id, to.participant);
    Log(std::string("skipped ") + kind + " request " + std::to_string(to.id) + " of client " +
        dds::ToHex(to.client) + ": the client left while it waited in the queue");
    if (reply_instances_.Done(to.client)) UnregisterClient(to.client);
  }

  // A request addressed to another service (several on one domain) is theirs.
  bool ForAnotherService(const graspd_Id16& service_id) const {
    const Id16 target = wire::ToId16(service_id);
    return target != Id16{} && target != participant_.guid();
  }

  void TakePlanRequest(const graspd_PlanRequest& sample, const Id16& participant) {
    if (ForAnotherService(sample.service_id)) return;
    const Requester to{wire::ToId16(sample.client_id), sample.request_id, participant};
    if (to.client == Id16{}) {
      RefuseZeroClient<PlanReply>("plan", to);
      return;
    }
    const Id16& client = to.client;
    const std::uint64_t id = to.id;
    std::shared_ptr<const PlanReply> cached;
    switch (plan_cache_.Begin(client, id, &cached, to.participant)) {
      case ReplyCache<PlanReply>::State::kDone:
        reply_instances_.Expect(client);
        Deliver(Outgoing{to, cached, nullptr, Clock::now()});  // a retry: same reply again
        return;
      case ReplyCache<PlanReply>::State::kInProgress:
        reply_instances_.Seen(client);  // back if it had left: the queued request is run
        return;  // a retry of a request being served: its reply is on the way
      case ReplyCache<PlanReply>::State::kNew:
        reply_instances_.Expect(client);  // FinishPlan() follows exactly once
        break;
    }
    const Clock::time_point received = Clock::now();
    if (shutting_down_) {
      FinishPlan(to, MakeError<PlanReply>(ReplyStatus::kShuttingDown, "the service is shutting down"));
      return;
    }
    try {
      PlanCall call = wire::DecodePlanRequest(sample);
      CheckObjectName(call.object, "object_name");
      const double deadline_ms = CheckPlanLimits(call);
      std::uint64_t revision = 0;
      std::shared_ptr<const ObjectModel> model = FindObject(call.object, &revision);
      if (!model) {
        FinishPlan(to, MakeError<PlanReply>(ReplyStatus::kUnknownObject,
                                                    "object '" + call.object + "' is not in the catalogue"));
        return;
      }
      if (pool_.LaneFull(kPlanLane)) {
        FinishPlan(to, MakeError<PlanReply>(ReplyStatus::kBusy, BusyMessage("plan", pool_.capacity())));
        return;
      }
      // The empty-region check waits for the worker (Plan() makes it): it scans
      // every sample, ms on a large object, and on this thread it held up every
      // other client's requests, loads included.
      ValidatePlanRequestFields(call.request);
      const Clock::time_point deadline =
          received + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(deadline_ms));
      WorkerPool::Job job;
      job.run = [this, to, call, model, revision, received, deadline] {
        if (LeftWhileQueued(to, /*plan=*/true)) {
          SkipLeft("plan", to, &plan_cache_);
          return;
        }
        RunPlan(to, call, *model, revision, received, deadline);
      };
      job.reject = [this, to] {
        FinishPlan(to, MakeError<PlanReply>(ReplyStatus::kShuttingDown, "the service is shutting down"));
      };
      // Still queued at its deadline: answered then, not once a worker frees up.
      // (Not necessarily because every worker is busy: on a loaded machine a free
      // worker may take longer than a tight deadline to be scheduled.)
      job.expire = [this, to, received, deadline] {
        const double waited_ms = MsBetween(received, Clock::now());
        PlanReply expired = MakeError<PlanReply>(ReplyStatus::kDeadlineExceeded,
                                                 "deadline_ms " + Format(MsBetween(received, deadline)) +
                                                     " passed while the request waited in the queue for a plan "
                                                     "worker (" + Format(waited_ms) + " ms after receipt)");
        expired.queue_ms = waited_ms;
        expired.service_ms = waited_ms;
        FinishPlan(to, std::move(expired));
      };
      job.deadline = deadline;
      if (!pool_.TrySubmit(std::move(job), kPlanLane)) {
        FinishPlan(to,
                   MakeError<PlanReply>(ReplyStatus::kBusy, BusyMessage("plan", pool_.capacity())));
      }
    } catch (const std::invalid_argument& e) {
      FinishPlan(to, MakeError<PlanReply>(ReplyStatus::kBadRequest, e.what()));
    } catch (const std::exception& e) {
      FinishPlan(to, MakeError<PlanReply>(ReplyStatus::kInternalError, e.what()));
    }
  }

  // Checks the request against the service's limits; returns the deadline in ms.
  double CheckPlanLimits(const PlanCall& call) const {
    const ServiceLimits& l = options_.limits;
    const PlanRequest& r = call.request;
    if (r.max_sets > l.max_sets) {
      throw std::invalid_argument("max_sets " + std::to_string(r.max_sets) + " exceeds the service's limit of " +
                                  std::to_string(l.max_sets));
    }
    if (r.time_budget_ms < 0) {
      throw std::invalid_argument("time_budget_ms " + Format(r.time_budget_ms) +
                                  " is negative (0: no budget beyond the deadline)");
    }
    if (!std::isfinite(r.time_budget_ms)) {
      throw std::invalid_argument("time_budget_ms " + Format(r.time_budget_ms) + " is not finite");
    }
    if (r.time_budget_ms > l.max_time_budget_ms) {
      throw std::invalid_argument("time_budget_ms " + Format(r.time_budget_ms) + " exceeds the service's limit of " +
                                  Format(l.max_time_budget_ms));
    }
    if (r.top_k > l.max_top_k) {
      throw std::invalid_argument("top_k " + std::to_string(r.top_k) + " exceeds the service's limit of " +
                                  std::to_string(l.max_top_k));
    }
    if (!std::isfinite(call.deadline_ms)) {
      throw std::invalid_argument("deadline_ms " + Format(call.deadline_ms) + " is not finite (<= 0: the service's default)");
    }
    if (call.deadline_ms > l.max_deadline_ms) {
      throw std::invalid_argument("deadline_ms " + Format(call.deadline_ms) + " exceeds the service's limit of " +
                                  Format(l.max_deadline_ms));
    }
    if (r.fingers.size() > static_cast<std::size_t>(graspd_MAX_FINGERS)) {
      throw std::invalid_argument("fingers: " + std::to_string(r.fingers.size()) + " fingers, more than " + std::to_string(graspd_MAX_FINGERS));
    }
    return call.deadline_ms > 0 ? call.deadline_ms : l.default_deadline_ms;
  }

  void TakeObjectRequest(const graspd_ObjectRequest& sample, const Id16& participant) {
    if (ForAnotherService(sample.service_id)) return;
    const Requester to{wire::ToId16(sample.client_id), sample.request_id, participant};
    if (to.client == Id16{}) {
      RefuseZeroClient<ObjectReply>("object", to);
      return;
    }
    const Id16& client = to.client;
    const std::uint64_t id = to.id;
    std::shared_ptr<const ObjectReply> cached;
    switch (object_cache_.Begin(client, id, &cached, to.participant)) {
      case ReplyCache<ObjectReply>::State::kDone:
        reply_instances_.Expect(client);
        Deliver(Outgoing{to, nullptr, cached, Clock::now()});
        return;
      case ReplyCache<ObjectReply>::State::kInProgress:
        reply_instances_.Seen(client);
        return;
      case ReplyCache<ObjectReply>::State::kNew:
        reply_instances_.Expect(client);  // FinishObject() follows exactly once
        break;
    }
    if (shutting_down_) {
      FinishObject(to, MakeError<ObjectReply>(ReplyStatus::kShuttingDown, "the service is shutting down"));
      return;
    }
    try {
      ObjectCall call = wire::DecodeObjectRequest(sample);
      CheckObjectCall(call);
      if (call.operation == ObjectCall::Operation::kUnload) {
        // Quick (no parse, nothing that blocks): answered here, so that an unload
        // never waits behind loads holding the object lane's workers.
        FinishObject(to, Unload(call.name));  // (the model's last handle asks for a trim)
        return;
      }
      WorkerPool::Job job;
      job.run = [this, to, call = std::move(call)]() mutable {
        if (LeftWhileQueued(to, /*plan=*/false)) {
          SkipLeft("object", to, &object_cache_);
          return;
        }
        RunObject(to, std::move(call));  // the upload's bytes go with RunObject's copy
        trim_requested_ = true;           // the request's and the parse's buffers
      };
      job.reject = [this, to] {
        FinishObject(to, MakeError<ObjectReply>(ReplyStatus::kShuttingDown, "the service is shutting down"));
      };
      if (!pool_.TrySubmit(std::move(job), kObjectLane)) {
        FinishObject(to, MakeError<ObjectReply>(ReplyStatus::kBusy, BusyMessage("object", pool_.capacity())));
      }
    } catch (const std::invalid_argument& e) {
      FinishObject(to, MakeError<ObjectReply>(ReplyStatus::kBadRequest, e.what()));
    } catch (const std::exception& e) {
      FinishObject(to, MakeError<ObjectReply>(ReplyStatus::kInternalError, e.what()));
    }
  }

  void CheckObjectCall(const ObjectCall& call) const {
    CheckObjectName(call.name);
    if (call.operation == ObjectCall::Operation::kUnload) return;
    if (call.sample_count != 0 && (call.sample_count < kMinSampleCount || call.sample_count > options_.max_sample_count)) {
      throw std::invalid_argument("sample_count " + std::to_string(call.sample_count) + " is not 0 (the default, " +
                                  std::to_string(options_.default_sample_count) + ") or in " +
                                  std::to_string(kMinSampleCount) + ".." + std::to_string(options_.max_sample_count));
    }
    switch (call.operation) {
      case ObjectCall::Operation::kLoadMesh: {
        if (static_cast<std::int64_t>(call.mesh_bytes.size()) > options_.limits.max_mesh_bytes) {
          throw std::invalid_argument("mesh_bytes: " + std::to_string(call.mesh_bytes.size()) +
                                      " octets exceed the service's limit of " +
                                      std::to_string(options_.limits.max_mesh_bytes));
        }
        if (call.mesh_bytes.empty()) throw std::invalid_argument("mesh_bytes: empty mesh");
        const bool hint_ok = !call.format_hint.empty() && call.format_hint.size() <= 8 &&
                             std::all_of(call.format_hint.begin(), call.format_hint.end(),
                                         [](unsigned char c) { return std::isalnum(c) != 0; });
        if (!hint_ok) {
          throw std::invalid_argument("format_hint '" + call.format_hint +
                                      "' is not a file extension such as 'stl' or 'obj'");
        }
        // assimp would sniff the bytes whatever the hint, and the catalogue would
        // then say "inline:xyz" for an STL file.
        if (!IsMeshFileExtension(call.format_hint)) {
          throw std::invalid_argument("format_hint '" + call.format_hint +
                                      "' is not a mesh format graspd reads (e.g. stl, obj, ply, off, dae, glb)");
        }
        break;
      }
      case ObjectCall::Operation::kLoadPrimitive:
        if (!IsPrimitiveSpec(call.source)) {
          throw std::invalid_argument("source '" + call.source +
                                      "' is not a primitive spec (sphere:radius=R, cylinder:radius=R,height=H, "
                                      "box:x=X,y=Y,z=Z)");
        }
        break;
      case ObjectCall::Operation::kLoadFile:
        if (canonical_root_.empty()) {
          throw std::invalid_argument("source '" + call.source +
                                      "': loading files is disabled (the service has no model root)");
        }
        break;
      case ObjectCall::Operation::kUnload:
        break;
    }
  }

  // ---- workers -------------------------------------------------------------------

  void RunPlan(const Requester& to, const PlanCall& call, const ObjectModel& model, std::uint64_t revision,
               Clock::time_point received, Clock::time_point deadline) {
    PlanReply reply;
    const Clock::time_point start = Clock::now();
    reply.queue_ms = MsBetween(received, start);
    if (start >= deadline) {
      reply.status = ReplyStatus::kDeadlineExceeded;
      reply.message = "deadline_ms " + Format(MsBetween(received, deadline)) + " passed after " +
                      Format(reply.queue_ms) + " ms in the queue";
    } else {
      try {
        PlanRequest request = call.request;
        // What is left of the deadline, less a reserve for the reply, is the
        // planner's hard limit: it returns what it has evaluated by then rather
        // than insisting on a first top_k.
        const double remaining_ms = MsBetween(start, deadline);
        const double planning_ms = remaining_ms - std::min(0.5 * remaining_ms, kReplyReserveMs + kReplyReserveShare * remaining_ms);
        const bool deadline_bound = !(request.time_budget_ms > 0) || planning_ms < request.time_budget_ms;
        // The client's own budget stays soft (a first top_k), under the hard limit.
        request.hard_limit_ms = planning_ms;
        if (deadline_bound) request.time_budget_ms = 0.0;
        request.threads = 1;  // parallelism is across requests
        request.cancel = &cancel_plans_;
        // Each worker keeps its solvers' buffers across plans (allocated once).
        thread_local PlanScratch scratch;
        reply.result = Plan(model, request, &scratch);
        if (reply.result.stats.cancelled) {
          // Stopped by a shutdown: partial grasps are not an answer to the request.
          const double ran_ms = MsBetween(start, Clock::now());
          reply.result.grasps.clear();
          reply.status = ReplyStatus::kShuttingDown;
          reply.message = "planning cancelled after " + Format(ran_ms) + " ms: the service is shutting down";
        } else if (const Clock::time_point done = Clock::now(); done > deadline) {
          // Even the work a plan always does (a first chunk of sets) overran it.
          reply.result.grasps.clear();
          reply.status = ReplyStatus::kDeadlineExceeded;
          reply.message = "deadline_ms " + Format(MsBetween(received, deadline)) + " passed while planning (" +
                          Format(MsBetween(start, done)) + " ms after " + Format(reply.queue_ms) +
                          " ms in the queue)";
        } else if (reply.result.grasps.empty() && reply.result.stats.limit_cut) {
          // Sets were found, but the deadline left no time to rank them: not "none found".
          reply.status = ReplyStatus::kDeadlineExceeded;
          reply.message = "deadline_ms " + Format(MsBetween(received, deadline)) + " left no time to rank the " +
                          std::to_string(reply.result.stats.sets) + " sets drawn";
        } else if (deadline_bound && reply.result.grasps.empty() && reply.result.stats.search_cut) {
          // The deadline, not the request's budgets, ended a search that found
          // nothing: say so rather than answer OK with no grasps.
          reply.status = ReplyStatus::kDeadlineExceeded;
          reply.message = "deadline_ms " + Format(MsBetween(received, deadline)) + " stopped the search after " +
                          FormatSetsDrawn(reply.result.stats, request.max_sets) + " with no force-closure grasp found";
        } else {
          reply.status = ReplyStatus::kOk;
          reply.object.revision = revision;
          reply.object.p_OCentroid = model.report().p_OCentroid;
          reply.object.characteristic_length = model.report().characteristic_length;
        }
      } catch (const std::invalid_argument& e) {
        reply = MakeError<PlanReply>(ReplyStatus::kBadRequest, e.what());
      } catch (const std::exception& e) {
        reply = MakeError<PlanReply>(ReplyStatus::kInternalError, std::string("planning failed: ") + e.what());
      }
      reply.queue_ms = MsBetween(received, start);
    }
    reply.service_ms = MsBetween(received, Clock::now());
    FinishPlan(to, std::move(reply));
  }

  void RunObject(const Requester& to, ObjectCall call) {
    ObjectReply reply;
    try {
      SamplingOptions sampling;
      sampling.count = call.sample_count > 0 ? call.sample_count : options_.default_sample_count;
      sampling.seed = call.sample_seed != 0 ? call.sample_seed : 1;
      std::shared_ptr<const ObjectModel> model;
      std::string source;
      // A load never replaces an object (a plan may be using it): before the
      // parse, which may take long, and again, atomically, in AddObject.
      if (FindObject(call.name)) throw std::invalid_argument(AlreadyLoaded(call.name));
      switch (call.operation) {
        case ObjectCall::Operation::kUnload:
          assert(false && "unloads are answered on receipt");
          break;
        case ObjectCall::Operation::kLoadFile: {
          const fs::path path = ResolveUnderRoot(canonical_root_, call.source);
          source = fs::relative(path, canonical_root_).string();
          // The client named the file relative to the root: its messages do too,
          // and keep the service's own layout to itself.
          try {
            model = LoadMeshSandboxed(MeshSource::FromFile(path.string()), call.unit, sampling, call.name,
                                      options_.mesh_sandbox, &cancel_loads_);
          } catch (const std::invalid_argument& e) {
            throw std::invalid_argument(ReplaceAll(e.what(), path.string(), source));
          } catch (const std::system_error& e) {  // kept apart: the host's fault, not the request's
            throw std::system_error(e.code(), ReplaceAll(e.what(), path.string(), source));
          } catch (const std::runtime_error& e) {
            throw std::runtime_error(ReplaceAll(e.what(), path.string(), source));
          }
          break;
        }
        case ObjectCall::Operation::kLoadMesh:
          model = LoadMeshSandboxed(MeshSource::FromBytes(call.mesh_bytes, call.format_hint), call.unit, sampling,
                                    call.name, options_.mesh_sandbox, &cancel_loads_);
          source = "inline:" + call.format_hint;
          break;
        case ObjectCall::Operation::kLoadPrimitive:
          model = ObjectModel::FromSpec(call.source, sampling, call.name);
          source = call.source;
          break;
      }
      AddObject(call.name, model, source, /*replace=*/false);
      reply.status = ReplyStatus::kOk;
      std::shared_lock<std::shared_mutex> lock(catalogue_mutex_);
      const auto it = catalogue_.find(call.name);
      if (it != catalogue_.end()) reply.object = it->second.info;
    } catch (const dds::DdsError& e) {
      reply = MakeError<ObjectReply>(ReplyStatus::kInternalError, e.what());
    } catch (const MeshParseCancelled&) {
      reply = MakeError<ObjectReply>(ReplyStatus::kShuttingDown,
                                     "loading '" + call.name + "' stopped: the service is shutting down");
    } catch (const std::invalid_argument& e) {
      reply = MakeError<ObjectReply>(ReplyStatus::kBadRequest, e.what());
    } catch (const std::system_error& e) {
      // The host's (descriptors, I/O, threads), not the request's: worth a retry.
      reply = MakeError<ObjectReply>(ReplyStatus::kInternalError, e.what());
    } catch (const std::runtime_error& e) {
      // An unreadable or unsupported mesh is the request's fault.
      reply = MakeError<ObjectReply>(ReplyStatus::kBadRequest, e.what());
    } catch (const std::exception& e) {
      reply = MakeError<ObjectReply>(ReplyStatus::kInternalError, e.what());
    }
    FinishObject(to, std::move(reply));
  }

  // Gives freed memory back to the system. graspd keeps freed blocks in the
  // process (see main: plans would page-fault their tables in afresh), and the
  // buffers of mesh uploads (up to 16 MiB each, several copies) stayed with it:
  // 404 MB resident after three 16 MiB uploads were unloaded, against 12 MB at
  // start. Asked for only after loads and freed models, which are rare next to
  // plans; the plan after a trim faults its tables in once more.
  static void ReleaseFreedMemory() { malloc_trim(0); }

  ObjectReply Unload(const std::string& name) {
    ObjectReply reply;
    {
      std::unique_lock<std::shared_mutex> lock(catalogue_mutex_);
      const auto it = catalogue_.find(name);
      if (it == catalogue_.end()) {
        return MakeError<ObjectReply>(ReplyStatus::kUnknownObject, "object '" + name + "' is not in the catalogue");
      }
      graspd_ObjectInfo key{};
      wire::FromId16(it->second.info.object_id, key.object_id);
      catalogue_writer_.DisposeAndUnregister(key);
      reply.object.object_id = it->second.info.object_id;
      reply.object.service_id = it->second.info.service_id;
      reply.object.report.name = name;
      catalogue_.erase(it);
    }
    reply.status = ReplyStatus::kOk;
    Log("unloaded '" + name + "'");
    PublishStatus();
    return reply;
  }

  std::shared_ptr<const ObjectModel> FindObject(const std::string& name, std::uint64_t* revision = nullptr) const {
    std::shared_lock<std::shared_mutex> lock(catalogue_mutex_);
    const auto it = catalogue_.find(name);
    if (it == catalogue_.end()) return nullptr;
    if (revision != nullptr) *revision = it->second.info.revision;
    return it->second.model;
  }

  // ---- replies -------------------------------------------------------------------

  void Count(ReplyStatus status) {
    if (status == ReplyStatus::kOk) {
      ++served_;
    } else {
      ++errors_;
      if (status == ReplyStatus::kBusy) ++busy_;
    }
  }

  // Refusals are logged, so that an operator sees why clients fail, but at most
  // kMaxLoggedRefusals a second: a flood of bad requests must not fill the log.
  // `message` already escaped.
  void LogRefusal(const char* kind, const Requester& to, ReplyStatus status, const std::string& message) {
    if (status == ReplyStatus::kOk) return;
    std::lock_guard<std::mutex> lock(refusal_log_mutex_);
    const Clock::time_point now = Clock::now();
    if (now - refusal_window_start_ >= std::chrono::seconds(1)) {
      LogRefusalsNotLogged();
      refusal_window_start_ = now;
      refusals_logged_ = 0;
    }
    if (refusals_logged_ == kMaxLoggedRefusals) {
      ++refusals_not_logged_;
      return;
    }
    ++refusals_logged_;
    Log(std::string("refused ") + kind + " request " + std::to_string(to.id) + " of client " + dds::ToHex(to.client) +
        ": " + std::string(ToString(status)) + ": " + message);
  }

  // The count of refusals a window did not log; under refusal_log_mutex_.
  void LogRefusalsNotLogged() {
    if (refusals_not_logged_ == 0) return;
    Log(std::to_string(refusals_not_logged_) + " more refusals not logged (at most " +
        std::to_string(kMaxLoggedRefusals) + " a second)");
    refusals_not_logged_ = 0;
  }

  // Called with each status and at the stop: a flood's count is logged once its
  // window ends (or the service stops), not only when a later refusal comes.
  void FlushRefusalLog(bool stopping) {
    std::lock_guard<std::mutex> lock(refusal_log_mutex_);
    if (stopping || Clock::now() - refusal_window_start_ >= std::chrono::seconds(1)) LogRefusalsNotLogged();
  }

  // Messages repeat request fields (names, paths, format hints) as sent: the
  // reply carries them escaped, as the log does, since clients print them.
  void FinishPlan(const Requester& to, PlanReply reply) {
    reply.message = EscapeControls(reply.message);
    LogRefusal("plan", to, reply.status, reply.message);
    auto shared = std::make_shared<const PlanReply>(std::move(reply));
    const bool current = shared->status == ReplyStatus::kBusy
                             ? plan_cache_.Forget(to.client, to.id, to.participant)  // a retry after BUSY is tried afresh
                             : plan_cache_.Finish(to.client, to.id, shared, to.participant);
    if (!current) {
      DropSuperseded("plan", to);
      return;
    }
    Count(shared->status);  // (a reply dropped above is not one served)
    Deliver(Outgoing{to, std::move(shared), nullptr, Clock::now()});
  }

  void FinishObject(const Requester& to, ObjectReply reply) {
    reply.message = EscapeControls(reply.message);
    LogRefusal("object", to, reply.status, reply.message);
    auto shared = std::make_shared<const ObjectReply>(std::move(reply));
    const bool current = shared->status == ReplyStatus::kBusy
                             ? object_cache_.Forget(to.client, to.id, to.participant)
                             : object_cache_.Finish(to.client, to.id, shared, to.participant);
    if (!current) {
      DropSuperseded("object", to);
      return;
    }
    Count(shared->status);
    Deliver(Outgoing{to, nullptr, std::move(shared), Clock::now()});
  }

  // The all-zero client id is no participant's GUID, the mistake of a zeroed
  // struct: every client keyed so would take the reply, and under one cache
  // entry one client's grasps went to another. Refused, never cached.
  template <typename Reply>
  void RefuseZeroClient(const char* kind, const Requester& to) {
    Reply reply = MakeError<Reply>(ReplyStatus::kBadRequest,
                                   "client_id is all zero: set it to the GUID of the participant that reads "
                                   "the replies (Cyclone: dds_get_guid), which keys them");
    LogRefusal(kind, to, reply.status, reply.message);
    Count(reply.status);
    reply_instances_.Expect(to.client);  // Write() calls Done()
    auto shared = std::make_shared<const Reply>(std::move(reply));
    if constexpr (std::is_same_v<Reply, PlanReply>) {
      Deliver(Outgoing{to, std::move(shared), nullptr, Clock::now()});
    } else {
      Deliver(Outgoing{to, nullptr, std::move(shared), Clock::now()});
    }
  }

  // A reply whose client id a newer participant has used since (a client
  // restarted with the same id) is not written: that client may reuse the id.
  void DropSuperseded(const char* kind, const Requester& to) {
    Log(std::string("dropped the ") + kind + " reply to request " + std::to_string(to.id) + " of client " +
        dds::ToHex(to.client) + ": participant " + dds::ToHex(to.participant) +
        " that sent it was replaced under that client id");
    if (reply_instances_.Done(to.client)) UnregisterClient(to.client);
  }

  // Sends a reply from the thread that finished it (no hand-off) when the
  // client's reply reader is matched; else the reply thread sends it once matched.
  void Deliver(Outgoing o) {
    if (!TrySend(o, /*timed_out=*/false)) Push(std::move(o));
  }

  // Whether a reply reader of the client is matched: the participant whose GUID
  // the client id is (as the contract asks), or else the participant of the
  // request's writer (clients that key by another id, e.g. their writer's GUID).
  bool ReaderMatched(const Outgoing& o) { return ReaderMatched(o.to, o.plan != nullptr); }
  bool ReaderMatched(const Requester& to, bool plan) {
    dds::MatchedParticipants& matched = plan ? plan_matched_ : object_matched_;
    try {
      return matched.Contains(to.client) || (to.participant != Id16{} && matched.Contains(to.participant));
    } catch (const dds::DdsError& e) {
      Log(std::string("matching query failed: ") + e.what());
      return false;
    }
  }

  // Sends `o` once its client's reply reader is matched. After
  // reply_match_timeout it is sent unmatched (a reader may still match late), or
  // dropped if the client's request writer has left meanwhile (nobody is left
  // to read it). False: it must wait.
  bool TrySend(const Outgoing& o, bool timed_out) {
    if (ReaderMatched(o)) {
      Write(o);
      return true;
    }
    if (!timed_out) return false;
    if (reply_instances_.Gone(o.to.client)) {
      if (reply_instances_.Done(o.to.client)) UnregisterClient(o.to.client);
    } else {
      Write(o);
    }
    return true;
  }

  // Writes `o`, then unregisters a client that left meanwhile.
  void Write(const Outgoing& o) {
    try {
      if (o.plan) {
        const wire::PlanReplyEncoder encoder(o.to.client, o.to.id, *o.plan);
        plan_writer_.Write(encoder.sample());
      } else {
        const wire::ObjectReplyEncoder encoder(o.to.client, o.to.id, *o.object);
        object_writer_.Write(encoder.sample());
      }
    } catch (const std::exception& e) {
      Log("reply " + std::to_string(o.to.id) + " to " + dds::ToHex(o.to.client) + " not sent: " + e.what());
    }
    if (reply_instances_.Done(o.to.client)) UnregisterClient(o.to.client);
  }

  void Push(Outgoing outgoing) {
    {
      std::lock_guard<std::mutex> lock(outbox_mutex_);
      outbox_.push_back(std::move(outgoing));
    }
    outbox_ready_.notify_one();
  }

  // The reply thread: sends each reply whose client's reply reader had not
  // matched yet once it has (a volatile reliable writer does not deliver to
  // readers it has not matched), or after reply_match_timeout regardless.
  void SendReplies() {
    std::deque<Outgoing> waiting;
    for (;;) {
      bool stopping = false;
      {
        std::unique_lock<std::mutex> lock(outbox_mutex_);
        if (waiting.empty()) {
          outbox_ready_.wait(lock, [this] { return replier_stop_ || !outbox_.empty(); });
        } else {
          outbox_ready_.wait_for(lock, std::chrono::milliseconds(5));
        }
        for (Outgoing& o : outbox_) waiting.push_back(std::move(o));
        outbox_.clear();
        stopping = replier_stop_;
      }
      if (waiting.empty()) {
        if (stopping) return;
        continue;
      }
      const Clock::time_point now = Clock::now();
      std::deque<Outgoing> still;
      for (Outgoing& o : waiting) {
        if (!TrySend(o, now - o.since >= options_.reply_match_timeout)) still.push_back(std::move(o));
      }
      waiting.swap(still);
    }
  }

  void UnregisterClient(const Id16& client) const {
    // Fails harmlessly for an instance never written (e.g. no plan reply sent).
    graspd_PlanReply plan_key{};
    wire::FromId16(client, plan_key.client_id);
    dds_unregister_instance(plan_writer_.handle(), &plan_key);
    graspd_ObjectReply object_key{};
    wire::FromId16(client, object_key.client_id);
    dds_unregister_instance(object_writer_.handle(), &object_key);
  }

  // Waits (a bounded time) until every matched reader has acknowledged every
  // reply. Seen in about 1 of 150 stops with requests in flight: deleting one of
  // our writers, whose liveliness lease equals the participant's (2 s with
  // deploy's configs, dds::kServiceLease), made a reader take this whole
  // participant for expired (Cyclone 0.10 sets the replacement lease to expire
  // at once: ddsi proxy_participant_remove_pwr_lease_locked). It rediscovered
  // graspd at the next announcement (0.5 s) and got an unacknowledged reply a
  // second time; a client may instead fail the call as ServiceLostError. With
  // every reply acknowledged before the first writer goes, no reply is left to
  // lose or repeat (the final status, written after, may be; it is superseded
  // by the writer's disposal anyway).
  void AwaitReplyAcks() {
    const Clock::time_point deadline = Clock::now() + kReplyAckWait;
    for (const dds_entity_t writer : {plan_writer_.handle(), object_writer_.handle()}) {
      const auto left = std::max(Clock::duration::zero(), deadline - Clock::now());
      const dds_return_t rc =
          dds_wait_for_acks(writer, std::chrono::duration_cast<std::chrono::nanoseconds>(left).count());
      if (rc == DDS_RETCODE_TIMEOUT) {
        Log("some replies were not acknowledged within " + std::to_string(kReplyAckWait.count()) +
            " ms of the stop (a stopped or stuck client?)");
      } else if (rc < 0) {
        Log(std::string("waiting for reply acknowledgements failed: ") + dds_strretcode(rc));
      }
    }
  }
  // As Cyclone's default writer linger duration: what a deleted writer would wait anyway.
  static constexpr std::chrono::milliseconds kReplyAckWait{1000};

  void StopReplier() {
    {
      std::lock_guard<std::mutex> lock(outbox_mutex_);
      replier_stop_ = true;
    }
    outbox_ready_.notify_one();
    if (replier_.joinable()) replier_.join();
  }

  // ---- status --------------------------------------------------------------------

  void PublishStatus() {
    ServiceInfo info;
    info.service_id = participant_.guid();
    info.version = GRASPD_VERSION;
    info.shutting_down = shutting_down_;
    {
      std::shared_lock<std::shared_mutex> lock(catalogue_mutex_);
      info.objects = static_cast<int>(catalogue_.size());
    }
    info.workers = threads();
    // Both lanes read at once, so that the plan lane's depth never exceeds the sum.
    const std::array<int, WorkerPool::kLanes> depths = pool_.lane_depths();
    info.queue_depth = depths[kPlanLane] + depths[kObjectLane];
    info.queue_capacity = pool_.capacity() * WorkerPool::kLanes;  // as queue_depth, over both lanes (split evenly)
    info.plan_queue_depth = depths[kPlanLane];
    info.in_flight = pool_.in_flight();
    info.requests_served = served_;
    info.errors = errors_;
    info.busy_rejections = busy_;
    info.uptime_s = MsBetween(started_, Clock::now()) / 1000.0;
    info.lease_ms = static_cast<double>(dds::kServiceLease.count());
    info.limits = options_.limits;
    const graspd_ServiceStatus sample = wire::EncodeServiceStatus(info);
    try {
      std::lock_guard<std::mutex> lock(status_mutex_);
      status_writer_.Write(sample);
    } catch (const dds::DdsError& e) {
      Log(std::string("status not published: ") + e.what());
    }
  }

  const ServiceOptions options_;
  const Clock::time_point started_;
  fs::path canonical_root_;
  dds::Participant participant_;
  dds::GraspdTopics topics_;
  dds::Reader<graspd_PlanRequest> plan_reader_;
  dds::Writer<graspd_PlanReply> plan_writer_;
  dds::Reader<graspd_ObjectRequest> object_reader_;
  dds::Writer<graspd_ObjectReply> object_writer_;
  dds::Writer<graspd_ObjectInfo> catalogue_writer_;
  dds::Writer<graspd_ServiceStatus> status_writer_;
  dds::GuardCondition stop_;
  dds::WaitSet waitset_;
  dds::MatchedParticipants plan_matched_, object_matched_;
  dds::WriterParticipants plan_writers_, object_writers_;  // of the requests' writers
  std::mutex plan_intake_mutex_, object_intake_mutex_;  // one drain of each reader at a time

  // Set when memory was freed that should go back to the system (a model
  // destroyed, a load's buffers): Run()'s thread trims at its next status, off
  // the DDS intake thread. Before catalogue_, whose models' deleters set it.
  std::atomic<bool> trim_requested_{false};
  mutable std::shared_mutex catalogue_mutex_;
  std::map<std::string, Entry> catalogue_;
  std::uint64_t loads_{0};  // ObjectInfo::revision of the last load (under catalogue_mutex_)
  std::mutex status_mutex_;

  ReplyCache<PlanReply> plan_cache_;
  ReplyCache<ObjectReply> object_cache_;
  ReplyInstances reply_instances_;
  std::atomic<bool> shutting_down_{false};
  std::atomic<bool> cancel_plans_{false};  // PlanRequest::cancel of every plan
  std::atomic<bool> cancel_loads_{false};  // kills the mesh parser of every load
  std::atomic<std::uint64_t> served_{0}, errors_{0}, busy_{0};
  static constexpr int kMaxLoggedRefusals = 10;
  std::mutex refusal_log_mutex_;
  Clock::time_point refusal_window_start_{};
  int refusals_logged_{0};
  std::int64_t refusals_not_logged_{0};

  std::mutex outbox_mutex_;
  std::condition_variable outbox_ready_;
  std::deque<Outgoing> outbox_;
  bool replier_stop_{false};
  std::thread replier_;

  // Last: destroyed first, so no worker runs while the rest is torn down.
  WorkerPool pool_;
};

}  // namespace internal

Service::Service(const ServiceOptions& options) : impl_(std::make_unique<internal::ServiceImpl>(options)) {}
Service::~Service() = default;

void Service::AddObject(const std::string& name, std::shared_ptr<const ObjectModel> model,
                        const std::string& source) {
  impl_->AddObject(name, std::move(model), source);
}

void Service::Run() { impl_->Run(); }
void Service::RequestStop() { impl_->RequestStop(); }
int Service::threads() const { return impl_->threads(); }

}  // namespace grasp::service
