#include "grasp/client.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "graspd.h"
#include "grasp/dds_entities.h"
#include "grasp/graspd_topics.h"
#include "grasp/wire_codec.h"

namespace grasp {
namespace internal {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr milliseconds kMatchPoll{10};
constexpr milliseconds kRetryPoll{50};
constexpr int kMaxCatalogue = 1024;  // objects read at once (all services together)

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
        catalogue_reader_(participant_, topics_.catalogue, dds::CatalogueQos(), kMaxCatalogue),
        status_reader_(participant_, topics_.status, dds::StatusReaderQos()),
        stop_(participant_),
        plan_ready_(plan_reader_),
        object_ready_(object_reader_),
        waitset_(participant_) {
    waitset_.Attach(stop_, 0);
    waitset_.Attach(plan_ready_, 1);
    waitset_.Attach(object_ready_, 2);
    receiver_ = std::thread([this] { Receive(); });
  }

  ~ClientImpl() {
    stop_.Set(true);
    receiver_.join();
  }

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
    const wire::PlanRequestEncoder encoder(client_id(), id, call);  // throws before anything is sent
    return Call(plan_pending_, encoder.sample(), plan_writer_, id, deadline, "plan request");
  }

  ObjectReply Object(const ObjectCall& call, milliseconds timeout) {
    const Clock::time_point deadline = Clock::now() + timeout;
    const std::uint64_t id = next_id_++;
    const wire::ObjectRequestEncoder encoder(client_id(), id, call);
    return Call(object_pending_, encoder.sample(), object_writer_, id, deadline, "object request");
  }

  std::vector<ObjectInfo> Objects(milliseconds timeout) const {
    // Transient-local history arrives some time after matching, and Cyclone cannot
    // tell when it is complete; a service's status says how many objects it has, so
    // wait until at least that many are known.
    const Clock::time_point deadline = Clock::now() + timeout;
    int expected = 0;
    for (const ServiceInfo& service : Services(Remaining(deadline))) expected = std::max(expected, service.objects);
    for (;;) {
      std::vector<ObjectInfo> out = ReadCatalogue();
      if (static_cast<int>(out.size()) >= expected || Clock::now() >= deadline) return out;
      std::this_thread::sleep_for(kMatchPoll);
    }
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
    std::sort(out.begin(), out.end(),
              [](const ObjectInfo& a, const ObjectInfo& b) { return a.report.name < b.report.name; });
    return out;
  }

  std::vector<ServiceInfo> Services(milliseconds timeout) const {
    const Clock::time_point deadline = Clock::now() + timeout;
    WaitForWriter(status_reader_, deadline);
    std::vector<ServiceInfo> out;
    for (;;) {
      status_reader_.PurgeNotAlive();
      const dds::LoanedSamples<graspd_ServiceStatus> samples = status_reader_.ReadAlive();
      for (int i = 0; i < samples.size(); ++i) {
        if (!samples.info(i).valid_data) continue;
        try {
          out.push_back(wire::DecodeServiceStatus(samples[i]));
        } catch (const std::invalid_argument&) {
        }
      }
      if (!out.empty() || Clock::now() >= deadline) return out;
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

  template <typename Reply, typename Sample>
  Reply Call(Pending<Reply>& pending, const Sample& sample, const dds::Writer<Sample>& writer, std::uint64_t id,
             Clock::time_point deadline, const char* what) {
    if (!WaitForService(deadline)) {
      throw TimeoutError(std::string("no graspd matched on DDS domain ") + std::to_string(options_.domain_id) +
                         " before the " + what + " timed out");
    }
    std::future<Reply> future;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      future = pending[id].get_future();
    }
    bool lost = false;  // the service went away after the last send
    Clock::time_point next_send = Clock::now();
    for (;;) {
      if (Clock::now() >= next_send) {
        writer.Write(sample);  // first send, or a retry with the same id (idempotent)
        next_send = Clock::now() + options_.retry_interval;
        lost = false;
      }
      if (future.wait_until(std::min(deadline, Clock::now() + kRetryPoll)) == std::future_status::ready) {
        return future.get();
      }
      if (Clock::now() >= deadline) {
        std::lock_guard<std::mutex> lock(mutex_);
        pending.erase(id);
        throw TimeoutError(std::string("no reply to ") + what + " " + std::to_string(id) + " from graspd in time");
      }
      // A request in flight to a service that died is lost with it: as soon as a
      // service is matched again (e.g. restarted), send the same id again.
      const bool matched = WaitForService(Clock::now());
      if (!matched) lost = true;
      if (lost && matched) next_send = Clock::now();
    }
  }

  template <typename Sample, typename Reply, typename Decode>
  void Drain(const dds::Reader<Sample>& reader, Pending<Reply>& pending, Decode decode) {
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
        std::lock_guard<std::mutex> lock(mutex_);
        const auto it = pending.find(s.request_id);
        if (it == pending.end()) continue;  // a duplicate reply to a retry, or timed out
        it->second.set_value(std::move(reply));
        pending.erase(it);
      }
    }
  }

  void Receive() {
    for (;;) {
      waitset_.Wait(std::chrono::nanoseconds(-1));
      if (stop_.triggered()) return;
      try {
        Drain(plan_reader_, plan_pending_, wire::DecodePlanReply);
        Drain(object_reader_, object_pending_, wire::DecodeObjectReply);
      } catch (const dds::DdsError&) {
        // Keep receiving; a failing take is retried on the next trigger.
      }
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
  dds::GuardCondition stop_;
  dds::ReadCondition plan_ready_, object_ready_;
  dds::WaitSet waitset_;
  std::mutex mutex_;
  Pending<PlanReply> plan_pending_;
  Pending<ObjectReply> object_pending_;
  std::atomic<std::uint64_t> next_id_{1};
  std::thread receiver_;
};

}  // namespace internal

Client::Client(const ClientOptions& options) : impl_(std::make_unique<internal::ClientImpl>(options)) {}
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
