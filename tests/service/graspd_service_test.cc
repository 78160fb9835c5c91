// graspd and grasp::Client in one process, over DDS on loopback, each test on its
// own domain id.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <limits>
#include <optional>
#include <thread>

#include <gtest/gtest.h>

#include "graspd.h"
#include "graspd_service.h"
#include "grasp/client.h"
#include "grasp/dds_entities.h"
#include "grasp/graspd_topics.h"
#include "grasp/wire_codec.h"
#include "test_client.h"
#include "test_domain.h"

namespace grasp::service {
namespace {

using std::chrono::milliseconds;
constexpr milliseconds kCallTimeout{20000};
constexpr double kTol = 1e-12;

using grasp::testing::ClaimTestDomain;

PlanCall SphereCall(std::int64_t max_sets = 300) {
  PlanCall call;
  call.object = "ball";
  for (const char* name : {"thumb", "index", "middle", "ring"}) {
    FingerRegion region;
    region.finger = name;
    call.request.fingers.push_back(region);
  }
  call.request.mu = 0.5;
  call.request.max_sets = max_sets;
  call.request.top_k = 3;
  call.request.seed = 11;
  return call;
}

// Waits until the service's status satisfies `done` (the status is republished
// every period), so tests do not depend on how fast requests travel.
bool WaitForStatus(Client& client, const std::function<bool(const ServiceInfo&)>& done) {
  return grasp::testing::WaitForStatus(client, done, kCallTimeout);
}

class GraspdServiceTest : public ::testing::Test {
 protected:
  void StartService(ServiceOptions options = {}) {
    options.domain_id = domain_;
    if (options.threads == 0) options.threads = 2;
    options.status_period = milliseconds(100);
    options.default_sample_count = 2000;
    service_ = std::make_unique<Service>(options);
    SamplingOptions sampling;
    sampling.count = 2000;
    ball_ = ObjectModel::MakeSphere(0.05, sampling, "ball");
    service_->AddObject("ball", ball_);
    service_->AddObject("crate", ObjectModel::MakeBox(Eigen::Vector3d(0.1, 0.2, 0.3), sampling, "crate"));
    runner_ = std::thread([this] { service_->Run(); });
  }
  void StopService() {
    if (!service_) return;
    service_->RequestStop();
    runner_.join();
    service_.reset();
  }
  void TearDown() override { StopService(); }
  // Waits until the service's status shows a request being planned.
  // Until a request runs; with `served` >= 0, as seen by a status published after
  // that many replies (not a stale one from before the previous request ended).
  void WaitForInFlight(std::int64_t served = -1) {
    ASSERT_TRUE(WaitForStatus(client(), [served](const ServiceInfo& s) {
      return s.in_flight > 0 && (served < 0 || s.requests_served == static_cast<std::uint64_t>(served));
    })) << "no request started";
  }
  Client& client() {
    if (!client_) {
      ClientOptions options;
      options.domain_id = domain_;
      client_ = std::make_unique<Client>(options);
    }
    return *client_;
  }

  const int domain_ = ClaimTestDomain();
  std::shared_ptr<const ObjectModel> ball_;
  std::unique_ptr<Service> service_;
  std::thread runner_;
  std::unique_ptr<Client> client_;
};

// A client speaking the wire types directly, as a foreign implementation would.
// A participant with a request writer and a reply reader of one request/reply
// pair, both matched with the service (or kCallTimeout passed).
template <typename Request, typename Reply>
class RawEndpoints {
 protected:
  RawEndpoints(int domain, const dds_topic_descriptor_t* request_type, const char* request_topic,
               const dds_topic_descriptor_t* reply_type, const char* reply_topic)
      : participant_(domain),
        request_topic_(participant_, request_type, request_topic, dds::RequestReplyQos()),
        reply_topic_(participant_, reply_type, reply_topic, dds::RequestReplyQos()),
        writer_(participant_, request_topic_, dds::RequestReplyQos()),
        reader_(participant_, reply_topic_, dds::RequestReplyQos()) {
    const auto deadline = std::chrono::steady_clock::now() + kCallTimeout;
    while ((writer_.MatchedReaders() == 0 || reader_.MatchedWriters() == 0) &&
           std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(milliseconds(10));
    }
  }

  dds::Participant participant_;
  dds::Topic request_topic_, reply_topic_;
  dds::Writer<Request> writer_;
  dds::Reader<Reply> reader_;
};

class RawClient : public RawEndpoints<graspd_PlanRequest, graspd_PlanReply> {
 public:
  explicit RawClient(int domain)
      : RawEndpoints(domain, &graspd_PlanRequest_desc, graspd_TOPIC_PLAN_REQUEST, &graspd_PlanReply_desc,
                     graspd_TOPIC_PLAN_REPLY) {}
  Id16 id() const { return participant_.guid(); }
  void Send(const graspd_PlanRequest& sample) const { writer_.Write(sample); }
  void Dispose(const graspd_PlanRequest& sample) const {
    dds::Check(dds_dispose(writer_.handle(), &sample), "dds_dispose");
  }
  void Unregister(const graspd_PlanRequest& sample) const {
    dds::Check(dds_unregister_instance(writer_.handle(), &sample), "dds_unregister_instance");
  }
  // The next reply to `request_id` under `client` (default: this participant's
  // GUID), or a reply with status kInternalError and message "timeout".
  PlanReply Receive(std::uint64_t request_id, std::optional<Id16> client = std::nullopt) {
    const Id16 key = client.value_or(id());
    const auto deadline = std::chrono::steady_clock::now() + kCallTimeout;
    while (std::chrono::steady_clock::now() < deadline) {
      const dds::LoanedSamples<graspd_PlanReply> samples = reader_.Take();
      for (int i = 0; i < samples.size(); ++i) {
        if (samples.info(i).valid_data && wire::ToId16(samples[i].client_id) == key) {
          received_.push_back({samples[i].request_id, wire::DecodePlanReply(samples[i])});
        }
      }
      for (auto it = received_.begin(); it != received_.end(); ++it) {
        if (it->first == request_id) {
          PlanReply reply = it->second;
          received_.erase(it);
          return reply;
        }
      }
      std::this_thread::sleep_for(milliseconds(5));
    }
    PlanReply timeout;
    timeout.message = "timeout";
    return timeout;
  }

  // Replies to `request_id` under `client` received so far (taken now), as Receive() would return them.
  int CountReceived(std::uint64_t request_id, const Id16& client) {
    const dds::LoanedSamples<graspd_PlanReply> samples = reader_.Take();
    for (int i = 0; i < samples.size(); ++i) {
      if (samples.info(i).valid_data && wire::ToId16(samples[i].client_id) == client) {
        received_.push_back({samples[i].request_id, wire::DecodePlanReply(samples[i])});
      }
    }
    return static_cast<int>(std::count_if(received_.begin(), received_.end(),
                                          [request_id](const auto& r) { return r.first == request_id; }));
  }

 private:
  std::vector<std::pair<std::uint64_t, PlanReply>> received_;
};

// The same for object requests.
class RawObjectClient : public RawEndpoints<graspd_ObjectRequest, graspd_ObjectReply> {
 public:
  explicit RawObjectClient(int domain)
      : RawEndpoints(domain, &graspd_ObjectRequest_desc, graspd_TOPIC_OBJECT_REQUEST, &graspd_ObjectReply_desc,
                     graspd_TOPIC_OBJECT_REPLY) {}
  void Send(std::uint64_t request_id, const ObjectCall& call) const {
    const wire::ObjectRequestEncoder encoder(participant_.guid(), request_id, call);
    writer_.Write(encoder.sample());
  }
  void Send(const graspd_ObjectRequest& sample) const { writer_.Write(sample); }
  // The next reply to `request_id` under `client` (default: this participant's
  // GUID), or one with status kInternalError and message "timeout".
  ObjectReply Receive(std::uint64_t request_id, std::optional<Id16> client = std::nullopt) {
    const Id16 key = client.value_or(participant_.guid());
    const auto deadline = std::chrono::steady_clock::now() + kCallTimeout;
    while (std::chrono::steady_clock::now() < deadline) {
      const dds::LoanedSamples<graspd_ObjectReply> samples = reader_.Take();
      for (int i = 0; i < samples.size(); ++i) {
        if (samples.info(i).valid_data && wire::ToId16(samples[i].client_id) == key &&
            samples[i].request_id == request_id) {
          return wire::DecodeObjectReply(samples[i]);
        }
      }
      std::this_thread::sleep_for(milliseconds(5));
    }
    ObjectReply timeout;
    timeout.message = "timeout";
    return timeout;
  }
};

// A status the service published after this call: the latest one is read, and
// the next different one (the uptime changes every period) was published after
// that read. So counts in it include every reply received before the call.
ServiceInfo FreshStatus(Client& client) {
  const std::vector<ServiceInfo> first = client.Services(kCallTimeout);
  if (first.empty()) return ServiceInfo{};
  const auto deadline = std::chrono::steady_clock::now() + kCallTimeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const std::vector<ServiceInfo> now = client.Services(kCallTimeout);
    if (!now.empty() && now[0].uptime_s != first[0].uptime_s) return now[0];
    std::this_thread::sleep_for(milliseconds(10));
  }
  return ServiceInfo{};
}

TEST_F(GraspdServiceTest, LateJoinerSeesCatalogueAndStatus) {
  StartService();
  std::this_thread::sleep_for(milliseconds(200));  // the client joins late
  const std::vector<ObjectInfo> objects = client().Objects(milliseconds(5000));
  ASSERT_EQ(objects.size(), 2u);
  EXPECT_EQ(objects[0].report.name, "ball");
  const std::vector<ServiceInfo> holders = client().Services(milliseconds(5000));
  ASSERT_EQ(holders.size(), 1u);
  EXPECT_EQ(objects[0].service_id, holders[0].service_id);
  EXPECT_EQ(objects[0].object_id, ObjectIdOf(holders[0].service_id, "ball"));
  EXPECT_EQ(objects[0].report.kind, "sphere");
  EXPECT_EQ(objects[0].sample_count, 2000);
  EXPECT_EQ(objects[1].report.name, "crate");
  const std::vector<ServiceInfo> services = client().Services(milliseconds(5000));
  ASSERT_EQ(services.size(), 1u);
  EXPECT_EQ(services[0].objects, 2);
  EXPECT_EQ(services[0].workers, 2);
  EXPECT_FALSE(services[0].shutting_down);
  EXPECT_FALSE(services[0].version.empty());
  EXPECT_EQ(services[0].lease_ms, 2000.0);
  EXPECT_TRUE(client().ServiceAlive());
}

TEST_F(GraspdServiceTest, PlanMatchesTheInProcessPlanner) {
  StartService();
  const PlanCall call = SphereCall();
  const PlanReply reply = client().Plan(call, kCallTimeout);
  ASSERT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  // Independent reference: the core planner run here on the same object and seed.
  PlanRequest local = call.request;
  local.threads = 1;
  const PlanResult expected = Plan(*ball_, local);
  ASSERT_FALSE(expected.grasps.empty());
  ASSERT_EQ(reply.result.grasps.size(), expected.grasps.size());
  for (std::size_t g = 0; g < expected.grasps.size(); ++g) {
    EXPECT_EQ(reply.result.grasps[g].rank, expected.grasps[g].rank);
    EXPECT_NEAR(reply.result.grasps[g].epsilon, expected.grasps[g].epsilon, kTol);
    ASSERT_EQ(reply.result.grasps[g].contacts.size(), 4u);
    for (std::size_t c = 0; c < 4; ++c) {
      EXPECT_TRUE(reply.result.grasps[g].contacts[c].p_OC.isApprox(expected.grasps[g].contacts[c].p_OC, kTol));
    }
  }
  EXPECT_EQ(reply.result.stats.sets, expected.stats.sets);
  EXPECT_GE(reply.service_ms, reply.queue_ms);
}

TEST_F(GraspdServiceTest, BadRequestsNameTheFieldAndTheServiceKeepsServing) {
  ServiceOptions options;
  options.limits.max_sets = 1000;
  options.limits.max_time_budget_ms = 500;
  options.limits.max_top_k = 5;
  StartService(options);
  const auto expect = [&](PlanCall call, ReplyStatus status, const std::string& text) {
    const PlanReply reply = client().Plan(call, kCallTimeout);
    EXPECT_EQ(reply.status, status) << ToString(reply.status) << ": " << reply.message;
    EXPECT_NE(reply.message.find(text), std::string::npos) << reply.message;
    EXPECT_TRUE(reply.result.grasps.empty());
  };
  PlanCall call = SphereCall();
  call.object = "anvil";
  expect(call, ReplyStatus::kUnknownObject, "object 'anvil' is not in the catalogue");
  // A request field the message repeats comes back escaped: clients print it.
  call = SphereCall();
  call.request.fingers[1].finger = "in\x1b[2Jdex";
  call.request.fingers[1].shape = FingerRegion::Shape::kSphere;
  call.request.fingers[1].center_P = Eigen::Vector3d(5, 5, 5);
  call.request.fingers[1].radius = 0.1;
  expect(call, ReplyStatus::kBadRequest, "finger 1 name \"in\\x1b[2Jdex\": control character U+001B at byte 2");
  call = SphereCall();
  call.request.mu = std::numeric_limits<double>::quiet_NaN();
  expect(call, ReplyStatus::kBadRequest, "mu");
  call = SphereCall();
  call.request.mu = -0.2;
  expect(call, ReplyStatus::kBadRequest, "mu");
  call = SphereCall();
  call.request.max_sets = 5000;
  expect(call, ReplyStatus::kBadRequest, "max_sets 5000 exceeds the service's limit of 1000");
  call = SphereCall();
  call.request.time_budget_ms = 900;
  expect(call, ReplyStatus::kBadRequest, "time_budget_ms 900 exceeds the service's limit of 500");
  call = SphereCall();
  call.request.time_budget_ms = -5;  // 0 is "no budget"; a negative one is nothing
  expect(call, ReplyStatus::kBadRequest, "time_budget_ms -5 is negative");
  call = SphereCall();
  call.request.time_budget_ms = std::numeric_limits<double>::quiet_NaN();
  expect(call, ReplyStatus::kBadRequest, "time_budget_ms nan is not finite");
  call = SphereCall();
  call.request.time_budget_ms = std::numeric_limits<double>::infinity();
  expect(call, ReplyStatus::kBadRequest, "time_budget_ms inf is not finite");
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity()}) {
    call = SphereCall();
    call.deadline_ms = bad;
    expect(call, ReplyStatus::kBadRequest, "is not finite (<= 0: the service's default)");
  }
  call = SphereCall();
  call.object = "";
  expect(call, ReplyStatus::kBadRequest, "object_name \"\": a name must not be empty");
  call.object = "ball\n";
  expect(call, ReplyStatus::kBadRequest, "object_name \"ball\\x0a\": control character U+000A at byte 4");
  call = SphereCall();  // the planning frame far from everything
  call.request.X_PO.translation() = Eigen::Vector3d(1e300, 0, 0);
  expect(call, ReplyStatus::kBadRequest, "X_PO translation");
  call = SphereCall();
  call.request.top_k = 6;
  expect(call, ReplyStatus::kBadRequest, "top_k 6 exceeds the service's limit of 5");
  call = SphereCall();
  call.deadline_ms = 1e9;
  expect(call, ReplyStatus::kBadRequest, "deadline_ms");
  call = SphereCall();
  call.request.fingers.resize(1);
  expect(call, ReplyStatus::kBadRequest, "finger");
  call = SphereCall();  // a region far from the object holds no sample
  call.request.fingers[2].shape = FingerRegion::Shape::kSphere;
  call.request.fingers[2].center_P = Eigen::Vector3d(5, 5, 5);
  call.request.fingers[2].radius = 0.01;
  expect(call, ReplyStatus::kBadRequest, "finger 'middle' region contains no surface sample");
  call = SphereCall();
  call.request.fingers[1].shape = FingerRegion::Shape::kBox;
  call.request.fingers[1].box_min_P = Eigen::Vector3d(1, 1, 1);
  call.request.fingers[1].box_max_P = Eigen::Vector3d(0, 0, 0);
  expect(call, ReplyStatus::kBadRequest, "box min");

  // A non-unit quaternion can only come from a foreign client: send it raw.
  RawClient raw(domain_);
  const wire::PlanRequestEncoder encoder(raw.id(), 1, SphereCall());
  graspd_PlanRequest sample = encoder.sample();
  sample.X_PO.qw = 0.9;
  raw.Send(sample);
  const PlanReply reply = raw.Receive(1);
  EXPECT_EQ(reply.status, ReplyStatus::kBadRequest) << reply.message;
  EXPECT_NE(reply.message.find("X_PO quaternion"), std::string::npos) << reply.message;

  const PlanReply good = client().Plan(SphereCall(), kCallTimeout);
  EXPECT_EQ(good.status, ReplyStatus::kOk) << good.message;
  EXPECT_FALSE(good.result.grasps.empty());
}

// Refusals are logged with the reason, at most 10 a second: a flood of bad
// requests neither goes unseen nor fills the log.
TEST_F(GraspdServiceTest, RefusalsAreLoggedAtMostTenASecond) {
  StartService();
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  PlanCall bad = SphereCall();
  bad.request.mu = -1.0;
  ::testing::internal::CaptureStderr();
  const auto started = std::chrono::steady_clock::now();
  for (int i = 0; i < 15; ++i) ASSERT_EQ(client().Plan(bad, kCallTimeout).status, ReplyStatus::kBadRequest);
  const bool within_a_second = std::chrono::steady_clock::now() - started < std::chrono::milliseconds(900);
  // The count is logged once the window ends, with no later refusal to prompt it
  // (a status comes every 100 ms here).
  std::this_thread::sleep_for(std::chrono::milliseconds(1300));
  const std::string before_next = ::testing::internal::GetCapturedStderr();
  if (within_a_second) {
    EXPECT_NE(before_next.find("5 more refusals not logged (at most 10 a second)"), std::string::npos) << before_next;
  }
  ::testing::internal::CaptureStderr();
  ASSERT_EQ(client().Plan(bad, kCallTimeout).status, ReplyStatus::kBadRequest);  // the next window
  const std::string log = before_next + ::testing::internal::GetCapturedStderr();
  std::size_t lines = 0;
  for (std::size_t at = log.find("refused plan request"); at != std::string::npos;
       at = log.find("refused plan request", at + 1)) {
    ++lines;
  }
  EXPECT_NE(log.find("of client " + grasp::dds::ToHex(client().client_id()) +
                     ": BAD_REQUEST: "),
            std::string::npos)
      << log;
  EXPECT_GE(lines, 11u) << log;  // ten, then the one of the next window
  if (within_a_second) {
    EXPECT_EQ(lines, 11u) << log;
    EXPECT_NE(log.find("5 more refusals not logged (at most 10 a second)"), std::string::npos) << log;
  }
}

TEST_F(GraspdServiceTest, RetriedRequestIdGetsTheSameReplyWithoutPlanningAgain) {
  StartService();
  RawClient raw(domain_);
  const wire::PlanRequestEncoder encoder(raw.id(), 42, SphereCall());
  raw.Send(encoder.sample());
  const PlanReply first = raw.Receive(42);
  ASSERT_EQ(first.status, ReplyStatus::kOk) << first.message;
  raw.Send(encoder.sample());  // the retry
  const PlanReply second = raw.Receive(42);
  ASSERT_EQ(second.status, ReplyStatus::kOk) << second.message;
  EXPECT_EQ(second.service_ms, first.service_ms);  // the cached reply, not a new plan
  ASSERT_EQ(second.result.grasps.size(), first.result.grasps.size());
  for (std::size_t g = 0; g < first.result.grasps.size(); ++g) {
    EXPECT_EQ(second.result.grasps[g].epsilon, first.result.grasps[g].epsilon);
  }
  // The service counted one request served.
  EXPECT_EQ(FreshStatus(client()).requests_served, 1u);
  // A different id from the same client is planned anew.
  const wire::PlanRequestEncoder other(raw.id(), 43, SphereCall());
  raw.Send(other.sample());
  const PlanReply third = raw.Receive(43);
  EXPECT_EQ(third.status, ReplyStatus::kOk);
  EXPECT_NE(third.service_ms, first.service_ms);
}

TEST_F(GraspdServiceTest, ClientRetriesWhileServingAreNotPlannedTwice) {
  StartService();
  ClientOptions options;
  options.domain_id = domain_;
  options.retry_interval = milliseconds(50);  // many retries while the plan runs
  Client eager(options);
  PlanCall slow = SphereCall(1000000);
  slow.request.time_budget_ms = 600;
  const PlanReply reply = eager.Plan(slow, kCallTimeout);
  ASSERT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  // A retry planned a second time would have run concurrently (two workers) and
  // ended within the same time budget: wait that long, then read a fresh status.
  std::this_thread::sleep_for(milliseconds(static_cast<int>(slow.request.time_budget_ms)));
  const ServiceInfo status = FreshStatus(eager);
  EXPECT_EQ(status.requests_served, 1u);
  EXPECT_EQ(status.errors, 0u);
}

TEST_F(GraspdServiceTest, ClientsComingAndGoingAreServedAndForgotten) {
  StartService();
  for (int round = 0; round < 4; ++round) {
    RawClient raw(domain_);
    const wire::PlanRequestEncoder encoder(raw.id(), 1, SphereCall());
    raw.Send(encoder.sample());
    const PlanReply reply = raw.Receive(1);
    EXPECT_EQ(reply.status, ReplyStatus::kOk) << "round " << round << ": " << reply.message;
  }  // each raw client leaves: the service drops its replies and instances
  EXPECT_EQ(FreshStatus(client()).requests_served, 4u);
  EXPECT_EQ(client().Plan(SphereCall(), kCallTimeout).status, ReplyStatus::kOk);
}

// Disposing or unregistering one's request instance (or a stranger doing it
// under one's id) forgets the cached replies but loses no reply: the client's
// reply reader is still matched.
TEST_F(GraspdServiceTest, RequestsWhoseInstanceIsDisposedOrUnregisteredAreAnswered) {
  StartService();
  RawClient raw(domain_);
  // In flight for several status periods (the search alone takes 30 % of the
  // budget), so that it is seen running before the instance goes.
  PlanCall slow = SphereCall(1000000);
  slow.request.time_budget_ms = 1000;
  for (const std::uint64_t id : {1u, 2u}) {
    // Idle first: a status from between reply 1's count and the end of its job
    // reads in flight with one served, as if request 2 ran.
    ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) { return s.in_flight == 0; }));
    const wire::PlanRequestEncoder encoder(raw.id(), id, slow);
    raw.Send(encoder.sample());
    ASSERT_NO_FATAL_FAILURE(WaitForInFlight(static_cast<std::int64_t>(id) - 1));
    id == 1 ? raw.Dispose(encoder.sample()) : raw.Unregister(encoder.sample());
    const PlanReply reply = raw.Receive(id);
    EXPECT_EQ(reply.status, ReplyStatus::kOk) << "request " << id << ": " << reply.message;
    EXPECT_FALSE(reply.result.grasps.empty()) << "request " << id;
  }
}

// A client id that is not its participant's GUID (a foreign client keying by its
// writer's GUID, say): the reply goes out once the reply reader of the request
// writer's participant is matched, not after reply_match_timeout. The timeout
// here is far beyond the call's, so a reply held for it fails the test.
TEST_F(GraspdServiceTest, AClientIdThatIsNotAParticipantGuidIsAnsweredOnceItsReaderMatches) {
  ServiceOptions options;
  options.reply_match_timeout = 10 * kCallTimeout;
  StartService(options);
  RawClient raw(domain_);
  Id16 other{};
  other.fill(0x5a);
  const wire::PlanRequestEncoder encoder(other, 7, SphereCall());
  raw.Send(encoder.sample());
  const PlanReply reply = raw.Receive(7, other);
  EXPECT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
}

// The all-zero client id (a zeroed struct) is refused, for plans and object
// requests alike, and never cached: two such clients used to share one cache
// entry and take each other's grasps.
TEST_F(GraspdServiceTest, AnAllZeroClientIdIsRefused) {
  StartService();
  RawClient raw(domain_);
  const Id16 zero{};
  for (const std::uint64_t id : {1u, 1u}) {  // twice: a retry is refused again, not answered from a cache
    const wire::PlanRequestEncoder encoder(zero, id, SphereCall());
    raw.Send(encoder.sample());
    const PlanReply reply = raw.Receive(id, zero);
    EXPECT_EQ(reply.status, ReplyStatus::kBadRequest) << reply.message;
    EXPECT_NE(reply.message.find("client_id is all zero"), std::string::npos) << reply.message;
    EXPECT_TRUE(reply.result.grasps.empty());
  }
  RawObjectClient objects(domain_);
  ObjectCall load;
  load.operation = ObjectCall::Operation::kLoadPrimitive;
  load.name = "zero_box";
  load.source = "box:x=0.1,y=0.1,z=0.1";
  const wire::ObjectRequestEncoder load_request(zero, 2, load);
  objects.Send(load_request.sample());
  const ObjectReply object_reply = objects.Receive(2, zero);
  EXPECT_EQ(object_reply.status, ReplyStatus::kBadRequest) << object_reply.message;
  EXPECT_NE(object_reply.message.find("client_id is all zero"), std::string::npos) << object_reply.message;
  // Nothing was loaded, and the same requests under a real id are served.
  const wire::PlanRequestEncoder own(raw.id(), 1, SphereCall());
  raw.Send(own.sample());
  const PlanReply good = raw.Receive(1);
  EXPECT_EQ(good.status, ReplyStatus::kOk) << good.message;
  EXPECT_FALSE(good.result.grasps.empty());
  objects.Send(2, load);
  const ObjectReply loaded = objects.Receive(2);
  EXPECT_EQ(loaded.status, ReplyStatus::kOk) << loaded.message;
}

// A client restarted with the same client id, within the old participant's
// lease, reusing its request ids: the new participant's requests are planned
// anew (the old run's replies used to come back, status OK), and a reply of the
// old run still being planned is not sent under the reused id.
TEST_F(GraspdServiceTest, AClientIdReusedByANewParticipantIsANewClient) {
  ServiceOptions options;
  options.reply_match_timeout = 10 * kCallTimeout;
  StartService(options);
  Id16 fixed{};
  fixed.fill(0x3c);
  RawClient old_run(domain_);
  PlanCall one = SphereCall();
  one.request.top_k = 1;
  const wire::PlanRequestEncoder first(fixed, 1, one);
  old_run.Send(first.sample());
  const PlanReply old_reply = old_run.Receive(1, fixed);
  ASSERT_EQ(old_reply.status, ReplyStatus::kOk) << old_reply.message;
  ASSERT_EQ(old_reply.result.grasps.size(), 1u);
  PlanCall slow = SphereCall(1000000);
  slow.request.time_budget_ms = 500;
  const wire::PlanRequestEncoder slow_request(fixed, 2, slow);
  old_run.Send(slow_request.sample());
  ASSERT_NO_FATAL_FAILURE(WaitForInFlight());

  RawClient new_run(domain_);  // the restart: the old participant still lives
  PlanCall five = SphereCall();
  five.request.top_k = 5;
  five.request.seed = 12;
  const wire::PlanRequestEncoder again(fixed, 1, five);
  new_run.Send(again.sample());
  const PlanReply new_reply = new_run.Receive(1, fixed);
  ASSERT_EQ(new_reply.status, ReplyStatus::kOk) << new_reply.message;
  EXPECT_EQ(new_reply.result.grasps.size(), 5u) << "the old run's cached reply came back";
  EXPECT_NE(new_reply.service_ms, old_reply.service_ms);
  const wire::PlanRequestEncoder quick(fixed, 2, five);
  new_run.Send(quick.sample());
  const PlanReply quick_reply = new_run.Receive(2, fixed);
  ASSERT_EQ(quick_reply.status, ReplyStatus::kOk) << quick_reply.message;
  EXPECT_EQ(quick_reply.result.grasps.size(), 5u);
  // The old run's id 2 ends within its budget; its reply must not follow.
  ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) { return s.in_flight == 0; }));
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_EQ(new_run.CountReceived(2, fixed), 0) << "a second reply to id 2: the old run's";
}

TEST_F(GraspdServiceTest, ClientsLeavingBeforeTheirReplyLeaveNoReplyInstance) {
  StartService();
  // Every client's reply reader sees every reply: an instance the service never
  // unregisters stays alive in such a reader for good. This one observes.
  dds::Participant observer(domain_);
  dds::Topic topic(observer, &graspd_PlanReply_desc, graspd_TOPIC_PLAN_REPLY, dds::RequestReplyQos());
  dds::Reader<graspd_PlanReply> replies(observer, topic, dds::RequestReplyQos());
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  const auto match_deadline = std::chrono::steady_clock::now() + kCallTimeout;
  while (replies.MatchedWriters() == 0 && std::chrono::steady_clock::now() < match_deadline) {
    std::this_thread::sleep_for(milliseconds(10));
  }
  std::vector<Id16> departed;
  for (int round = 0; round < 3; ++round) {
    auto raw = std::make_unique<RawClient>(domain_);
    departed.push_back(raw->id());
    PlanCall slow = SphereCall(1000000);
    slow.request.time_budget_ms = 1000;  // seen running (the status comes every 100 ms)
    const wire::PlanRequestEncoder encoder(raw->id(), 1, slow);
    raw->Send(encoder.sample());
    ASSERT_NO_FATAL_FAILURE(WaitForInFlight(round));
    raw.reset();  // leaves while its plan runs
    ASSERT_TRUE(WaitForStatus(client(), [&](const ServiceInfo& s) {
      return s.requests_served >= static_cast<std::uint64_t>(round + 1);
    })) << "round " << round;
  }
  // A client that stays keeps its instance: the observer does see instances.
  ASSERT_EQ(client().Plan(SphereCall(), kCallTimeout).status, ReplyStatus::kOk);
  // Unregistrations travel like data: wait until the departed clients' instances
  // are gone (a leaked one never goes, and the check below names it).
  std::vector<Id16> alive;
  const auto deadline = std::chrono::steady_clock::now() + kCallTimeout;
  for (;;) {
    alive.clear();
    replies.PurgeNotAlive();
    const dds::LoanedSamples<graspd_PlanReply> samples = replies.ReadAlive();
    for (int i = 0; i < samples.size(); ++i) alive.push_back(wire::ToId16(samples[i].client_id));
    const bool any_departed = std::any_of(departed.begin(), departed.end(), [&](const Id16& id) {
      return std::find(alive.begin(), alive.end(), id) != alive.end();
    });
    if (!any_departed || std::chrono::steady_clock::now() >= deadline) break;
    std::this_thread::sleep_for(milliseconds(20));
  }
  EXPECT_NE(std::find(alive.begin(), alive.end(), client().client_id()), alive.end());
  for (const Id16& id : departed) {
    EXPECT_EQ(std::find(alive.begin(), alive.end(), id), alive.end()) << "leaked instance of " << dds::ToHex(id);
  }
}

TEST_F(GraspdServiceTest, FullQueueAnswersBusyAtOnce) {
  ServiceOptions options;
  options.threads = 1;
  options.queue_capacity = 1;
  StartService(options);
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  PlanCall slow = SphereCall(1000000);
  slow.request.time_budget_ms = 1500;  // keeps the single worker busy
  std::vector<std::future<PlanReply>> replies;
  replies.push_back(client().PlanAsync(slow, kCallTimeout));
  ASSERT_NO_FATAL_FAILURE(WaitForInFlight());
  slow.request.time_budget_ms = 100;
  for (int i = 0; i < 4; ++i) replies.push_back(client().PlanAsync(slow, kCallTimeout));
  // A full queue is found at once (the region checks, which scan every sample,
  // ms on a large object, wait for the worker): a flood is refused as fast as it
  // comes. Later, with room, the same request gets its BAD_REQUEST from a worker.
  PlanCall nowhere = SphereCall();
  nowhere.request.fingers[1].shape = FingerRegion::Shape::kSphere;
  nowhere.request.fingers[1].center_P = Eigen::Vector3d(5, 0, 0);
  nowhere.request.fingers[1].radius = 0.1;
  // (PlanAsync sends from its own thread: wait until the queue is seen full, by
  // three BUSY replies, so that this request comes after them.)
  const auto give_up = std::chrono::steady_clock::now() + kCallTimeout;
  for (int answered = 0; answered < 3 && std::chrono::steady_clock::now() < give_up;) {
    std::this_thread::sleep_for(milliseconds(5));
    answered = static_cast<int>(std::count_if(replies.begin() + 1, replies.end(), [](std::future<PlanReply>& f) {
      return f.wait_for(milliseconds(0)) == std::future_status::ready;
    }));
  }
  const PlanReply nowhere_busy = client().Plan(nowhere, kCallTimeout);
  int ok = 0, busy = 0;
  for (auto& f : replies) {
    const PlanReply reply = f.get();
    if (reply.status == ReplyStatus::kOk) ++ok;
    if (reply.status == ReplyStatus::kBusy) {
      ++busy;
      EXPECT_NE(reply.message.find("the plan queue is full (1 plan requests queued, its capacity)"),
                std::string::npos)
          << reply.message;
    }
  }
  // The running request and the one queued are served; the queue of one was full
  // for the other three.
  EXPECT_EQ(ok, 2);
  EXPECT_EQ(busy, 3);
  EXPECT_EQ(nowhere_busy.status, ReplyStatus::kBusy) << nowhere_busy.message;
  const PlanReply nowhere_bad = client().Plan(nowhere, kCallTimeout);
  EXPECT_EQ(nowhere_bad.status, ReplyStatus::kBadRequest);
  EXPECT_NE(nowhere_bad.message.find("finger 'index' region contains no surface sample"), std::string::npos)
      << nowhere_bad.message;
}

// A flood of plans fills the plan lane only: a load still gets a place in its
// own lane, and lanes are served in turn, so it is answered after the running
// plan, before the queued ones (in one FIFO it would wait for all of them).
TEST_F(GraspdServiceTest, PlanFloodNeitherFillsNorStarvesTheObjectLane) {
  ServiceOptions options;
  options.threads = 1;
  options.queue_capacity = 2;  // per lane
  StartService(options);
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  PlanCall slow = SphereCall(1000000);
  // Each keeps the single worker busy for most of a second or more: a budget paces
  // only the search, and a 1 s one once ended in 250 ms, before the others came.
  slow.request.time_budget_ms = 3000;
  std::vector<std::future<PlanReply>> plans;
  plans.push_back(client().PlanAsync(slow, kCallTimeout));
  ASSERT_NO_FATAL_FAILURE(WaitForInFlight());
  for (int i = 0; i < 3; ++i) plans.push_back(client().PlanAsync(slow, kCallTimeout));  // 2 queued, 1 BUSY
  const ObjectReply load = client().LoadPrimitive("extra", "sphere:radius=0.04", kCallTimeout);
  EXPECT_EQ(load.status, ReplyStatus::kOk) << load.message;
  int pending = 0;
  for (auto& f : plans) pending += f.wait_for(milliseconds(0)) == std::future_status::ready ? 0 : 1;
  EXPECT_GE(pending, 1) << "the load waited for every queued plan";
  int ok = 0, busy = 0;
  for (auto& f : plans) {
    const ReplyStatus status = f.get().status;
    ok += status == ReplyStatus::kOk ? 1 : 0;
    busy += status == ReplyStatus::kBusy ? 1 : 0;
  }
  EXPECT_EQ(ok, 3);  // the running one and the two queued
  EXPECT_EQ(busy, 1);
}

TEST_F(GraspdServiceTest, DeadlinePassedInTheQueueIsReported) {
  ServiceOptions options;
  options.threads = 1;
  StartService(options);
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  PlanCall slow = SphereCall(1000000);
  slow.request.time_budget_ms = 1500;
  std::future<PlanReply> first = client().PlanAsync(slow, kCallTimeout);
  ASSERT_NO_FATAL_FAILURE(WaitForInFlight());
  PlanCall hurried = SphereCall();
  hurried.deadline_ms = 50;
  const PlanReply late = client().Plan(hurried, kCallTimeout);
  EXPECT_EQ(late.status, ReplyStatus::kDeadlineExceeded) << late.message;
  EXPECT_NE(late.message.find("in the queue"), std::string::npos) << late.message;
  EXPECT_GE(late.queue_ms, hurried.deadline_ms);  // it waited till its deadline, and says so
  EXPECT_EQ(late.service_ms, late.queue_ms);
  // Answered at its deadline, not once the worker was free.
  EXPECT_EQ(first.wait_for(std::chrono::milliseconds(0)), std::future_status::timeout);
  EXPECT_EQ(first.get().status, ReplyStatus::kOk);
}

TEST_F(GraspdServiceTest, DeadlineThatStopsAFruitlessSearchIsReported) {
  ServiceOptions options;
  options.limits.max_sets = std::int64_t{1} << 40;  // never reached: only the deadline ends it
  StartService(options);
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  // Two point contacts never close, so only a budget ends the search. Its 4e6
  // distinct sets (2 fingers, 2000 samples) are drawn once each, in ~100 ms on
  // a calm machine: a 300 ms deadline let it finish ("none found", OK).
  PlanCall two = SphereCall(options.limits.max_sets);
  two.request.fingers.resize(2);
  two.deadline_ms = 25;
  const PlanReply cut = client().Plan(two, kCallTimeout);
  EXPECT_EQ(cut.status, ReplyStatus::kDeadlineExceeded) << ToString(cut.status) << ": " << cut.message;
  EXPECT_NE(cut.message.find("stopped the search after"), std::string::npos) << cut.message;
  EXPECT_GT(cut.result.stats.sets, 0);
  // The same search ended by its own budget of sets is an answer: none found.
  PlanCall finished = SphereCall(300);
  finished.request.fingers.resize(2);
  const PlanReply none = client().Plan(finished, kCallTimeout);
  EXPECT_EQ(none.status, ReplyStatus::kOk) << none.message;
  EXPECT_TRUE(none.result.grasps.empty());
  EXPECT_EQ(none.result.stats.sets, 300);
}

// A load never replaces a loaded object; a retry of a load (same request id)
// still gets its own reply, from the cache, not "already loaded".
TEST_F(GraspdServiceTest, LoadingALoadedNameIsRefused) {
  StartService();
  const ObjectReply again = client().LoadPrimitive("ball", "sphere:radius=0.1", kCallTimeout);
  EXPECT_EQ(again.status, ReplyStatus::kBadRequest) << ToString(again.status);
  EXPECT_EQ(again.message, "object 'ball' is already loaded; unload it first");
  constexpr double kRadiusTol = 1e-12;
  for (const ObjectInfo& info : client().Objects(milliseconds(5000))) {
    if (info.report.name == "ball") {
      EXPECT_NEAR(info.report.characteristic_length, 0.05, kRadiusTol) << "the ball was replaced";
    }
  }
  RawObjectClient raw(domain_);
  ObjectCall load;
  load.operation = ObjectCall::Operation::kLoadPrimitive;
  load.name = "can";
  load.source = "cylinder:radius=0.03,height=0.1";
  raw.Send(7, load);
  const ObjectReply first = raw.Receive(7);
  ASSERT_EQ(first.status, ReplyStatus::kOk) << first.message;
  raw.Send(7, load);  // the retry
  const ObjectReply retried = raw.Receive(7);
  EXPECT_EQ(retried.status, ReplyStatus::kOk) << retried.message;
  EXPECT_EQ(retried.object.object_id, first.object.object_id);
  raw.Send(8, load);  // a new request for the same name
  const ObjectReply second = raw.Receive(8);
  EXPECT_EQ(second.status, ReplyStatus::kBadRequest);
  EXPECT_EQ(second.message, "object 'can' is already loaded; unload it first");
  // Once unloaded, the name may be loaded again.
  EXPECT_EQ(client().Unload("ball", kCallTimeout).status, ReplyStatus::kOk);
  EXPECT_EQ(client().LoadPrimitive("ball", "sphere:radius=0.1", kCallTimeout).status, ReplyStatus::kOk);
}

// Loads take up to the parser's wall limit: with two workers, two slow loads
// run one at a time and a plan still gets a worker; a shutdown kills the running
// parser rather than wait for it, and answers both loads SHUTTING_DOWN.
TEST_F(GraspdServiceTest, SlowLoadsLeaveAWorkerToPlansAndShutdownKillsThem) {
  const std::filesystem::path script =
      std::filesystem::temp_directory_path() / ("graspd_hang_parser_" + std::to_string(::getpid()) + ".sh");
  std::ofstream(script) << "#!/bin/sh\nsleep 120 &\nexec sleep 120\n";
  std::filesystem::permissions(script, std::filesystem::perms::owner_all);
  ServiceOptions options;
  options.threads = 2;
  options.mesh_sandbox.parser_path = script.string();
  options.mesh_sandbox.wall_seconds = 120;  // never reached: only the shutdown ends the parse
  StartService(options);
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  const auto upload = [this](const std::string& name) {
    return std::async(std::launch::async, [this, name] {
      ObjectCall mesh;
      mesh.operation = ObjectCall::Operation::kLoadMesh;
      mesh.name = name;
      mesh.format_hint = "stl";
      mesh.mesh_bytes = "solid x\nendsolid x\n";
      return client().Object(mesh, kCallTimeout);
    });
  };
  std::future<ObjectReply> first = upload("slow1");
  std::future<ObjectReply> second = upload("slow2");
  // One load runs, the other waits for the object lane's only worker.
  // The status tells the queued load from a queued plan.
  ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) {
    return s.in_flight == 1 && s.queue_depth == 1 && s.plan_queue_depth == 0;
  })) << "the loads did not start and queue";
  const PlanReply plan = client().Plan(SphereCall(), kCallTimeout);
  EXPECT_EQ(plan.status, ReplyStatus::kOk) << ToString(plan.status) << ": " << plan.message;
  StopService();
  for (std::future<ObjectReply>* f : {&first, &second}) {
    ASSERT_EQ(f->wait_for(kCallTimeout), std::future_status::ready);
    const ObjectReply reply = f->get();
    EXPECT_EQ(reply.status, ReplyStatus::kShuttingDown) << ToString(reply.status) << ": " << reply.message;
    EXPECT_NE(reply.message.find("shutting down"), std::string::npos) << reply.message;
  }
  std::filesystem::remove(script);
}

// A client that leaves while its requests wait in the queue (graspctl timing
// out behind long loads, then exiting) has them skipped when their turn comes:
// its load used to run anyway and put an object in the catalogue that the user
// had been told was not loaded.
TEST_F(GraspdServiceTest, QueuedRequestsOfAClientThatLeftAreNotRun) {
  const std::filesystem::path script =
      std::filesystem::temp_directory_path() / ("graspd_slow_parser_" + std::to_string(::getpid()) + ".sh");
  std::ofstream(script) << "#!/bin/sh\nsleep 3\nexit 3\n";  // a slow parse that then fails
  std::filesystem::permissions(script, std::filesystem::perms::owner_all);
  ServiceOptions options;
  options.threads = 1;  // one plan worker, one object worker
  options.mesh_sandbox.parser_path = script.string();
  options.reply_match_timeout = milliseconds(200);  // the grace after leaving, well inside the 3 s ahead
  StartService(options);
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  const ServiceInfo before = FreshStatus(client());
  PlanCall slow = SphereCall(1000000);
  slow.request.time_budget_ms = 3000;
  std::future<PlanReply> plan = client().PlanAsync(slow, kCallTimeout);
  ObjectCall mesh;
  mesh.operation = ObjectCall::Operation::kLoadMesh;
  mesh.name = "slow";
  mesh.format_hint = "stl";
  mesh.mesh_bytes = "solid x\nendsolid x\n";
  std::future<ObjectReply> load =
      std::async(std::launch::async, [this, &mesh] { return client().Object(mesh, kCallTimeout); });
  ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) { return s.in_flight == 2; }))
      << "the plan and the load did not start";
  // A client that disposes its request but still reads is not one that left.
  RawClient disposer(domain_);
  const wire::PlanRequestEncoder disposed(disposer.id(), 1, SphereCall());
  disposer.Send(disposed.sample());
  disposer.Dispose(disposed.sample());
  {
    ClientOptions leaver_options;
    leaver_options.domain_id = domain_;
    Client leaver(leaver_options);
    ASSERT_TRUE(leaver.WaitForService(kCallTimeout));
    std::future<PlanReply> queued_plan = leaver.PlanAsync(SphereCall(), milliseconds(200));
    EXPECT_THROW(leaver.LoadPrimitive("left_box", "box:x=0.1,y=0.1,z=0.1", milliseconds(200)), TimeoutError);
    EXPECT_THROW(queued_plan.get(), TimeoutError);
    ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) {
      return s.in_flight == 2 && s.queue_depth == 3 && s.plan_queue_depth == 2;
    })) << "the leaver's plan and load did not queue";
  }  // the leaver's participant ends
  ASSERT_EQ(plan.wait_for(kCallTimeout), std::future_status::ready);
  EXPECT_EQ(plan.get().status, ReplyStatus::kOk);
  ASSERT_EQ(load.wait_for(kCallTimeout), std::future_status::ready);
  EXPECT_NE(load.get().status, ReplyStatus::kOk);  // the script's parse failed
  const PlanReply disposer_reply = disposer.Receive(1);
  EXPECT_EQ(disposer_reply.status, ReplyStatus::kOk) << disposer_reply.message;
  EXPECT_FALSE(disposer_reply.result.grasps.empty());
  ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) { return s.in_flight == 0 && s.queue_depth == 0; }));
  const ServiceInfo after = FreshStatus(client());
  // The slow plan and the disposer's; the leaver's two are neither served nor answered.
  EXPECT_EQ(after.requests_served, before.requests_served + 2) << "the leaver's plan was run";
  EXPECT_EQ(after.errors, before.errors + 1);  // the failed load
  for (const ObjectInfo& object : client().Objects(kCallTimeout)) {
    EXPECT_NE(object.report.name, "left_box") << "the leaver's load was run";
  }
  EXPECT_EQ(client().LoadPrimitive("left_box", "box:x=0.1,y=0.1,z=0.1", kCallTimeout).status, ReplyStatus::kOk);
  std::filesystem::remove(script);
}

// A plan says which object its grasps are on: a name unloaded and reloaded
// while the plan ran is another object, with another revision, and a client
// reading the catalogue then showed the new object's report for the old one's
// grasps.
TEST_F(GraspdServiceTest, APlanReplyNamesTheObjectItRanOn) {
  constexpr double kLengthTol = 1e-12;
  StartService();
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  const auto entry = [this](const std::string& name) {
    for (const ObjectInfo& info : client().Objects(kCallTimeout)) {
      if (info.report.name == name) return info;
    }
    return ObjectInfo{};
  };
  ASSERT_EQ(client().LoadPrimitive("victim", "cylinder:radius=0.03,height=0.1", kCallTimeout).status,
            ReplyStatus::kOk);
  const ObjectInfo cylinder = entry("victim");
  ASSERT_GT(cylinder.revision, 0u);
  EXPECT_NE(cylinder.revision, entry("ball").revision);
  PlanCall slow = SphereCall(1000000);
  slow.object = "victim";
  slow.request.time_budget_ms = 1500;
  // Idle first, so that the status seen next in flight is the plan's, not the load's.
  ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) { return s.in_flight == 0; }));
  const std::uint64_t served = FreshStatus(client()).requests_served;
  std::future<PlanReply> plan = client().PlanAsync(slow, kCallTimeout);
  ASSERT_NO_FATAL_FAILURE(WaitForInFlight(static_cast<std::int64_t>(served)));
  ASSERT_EQ(client().Unload("victim", kCallTimeout).status, ReplyStatus::kOk);
  ASSERT_EQ(client().LoadPrimitive("victim", "sphere:radius=0.2", kCallTimeout).status, ReplyStatus::kOk);
  const ObjectInfo sphere = entry("victim");
  EXPECT_GT(sphere.revision, cylinder.revision);
  const PlanReply reply = plan.get();
  ASSERT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  EXPECT_EQ(reply.object.revision, cylinder.revision);
  EXPECT_NEAR(reply.object.characteristic_length, cylinder.report.characteristic_length, kLengthTol);
  EXPECT_EQ(reply.object.p_OCentroid, cylinder.report.p_OCentroid);
  ASSERT_FALSE(reply.result.grasps.empty());
  for (const PlannedContact& c : reply.result.grasps[0].contacts) {
    EXPECT_LE(c.p_OC.norm(), cylinder.report.characteristic_length + kLengthTol) << "not on the cylinder";
  }
  // A plan now runs on the sphere, and says so.
  PlanCall quick = SphereCall();
  quick.object = "victim";
  const PlanReply now = client().Plan(quick, kCallTimeout);
  ASSERT_EQ(now.status, ReplyStatus::kOk) << now.message;
  EXPECT_EQ(now.object.revision, sphere.revision);
  EXPECT_NEAR(now.object.characteristic_length, 0.2, kLengthTol);
}

TEST_F(GraspdServiceTest, ShutdownAnswersEveryRequest) {
  ServiceOptions options;
  options.threads = 1;
  options.queue_capacity = 8;
  StartService(options);
  ASSERT_TRUE(client().WaitForService(kCallTimeout));
  PlanCall slow = SphereCall(1000000);
  slow.request.time_budget_ms = 8000;  // far longer than the test waits before stopping
  std::vector<std::future<PlanReply>> replies;
  replies.push_back(client().PlanAsync(slow, kCallTimeout));
  ASSERT_NO_FATAL_FAILURE(WaitForInFlight());
  for (int i = 0; i < 3; ++i) replies.push_back(client().PlanAsync(slow, kCallTimeout));
  // Until the three are queued (the status counts them), so that the queued
  // path is the one tested; requests arriving later are answered alike.
  ASSERT_TRUE(WaitForStatus(client(), [](const ServiceInfo& s) { return s.plan_queue_depth == 3 && s.queue_depth == 3; }));
  StopService();  // returns only after every reply is sent
  int shutting_down = 0, cancelled = 0;
  for (auto& f : replies) {
    ASSERT_EQ(f.wait_for(kCallTimeout), std::future_status::ready);
    const PlanReply reply = f.get();
    if (reply.status == ReplyStatus::kShuttingDown) ++shutting_down;
    if (reply.message.find("planning cancelled after") != std::string::npos) {
      ++cancelled;
      EXPECT_TRUE(reply.result.grasps.empty()) << "a cancelled plan's partial grasps are not sent";
    }
  }
  // The running plan is cancelled rather than waited for; the queued ones are rejected.
  EXPECT_EQ(shutting_down, 4);
  EXPECT_EQ(cancelled, 1);
}

// Two services on one domain, both holding "ball", each one object of its own:
// the catalogue has an instance per service and object, plans and unloads go to
// a holder, and unloading one service's ball leaves the other's in the catalogue.
TEST_F(GraspdServiceTest, SeveralServicesKeepTheirOwnCatalogueEntries) {
  StartService();  // ball and crate
  ServiceOptions options;
  options.domain_id = domain_;
  options.threads = 1;
  options.status_period = milliseconds(100);
  Service second(options);
  SamplingOptions sampling;
  sampling.count = 2000;
  second.AddObject("ball", ObjectModel::MakeSphere(0.05, sampling, "ball"));
  second.AddObject("mug", ObjectModel::MakeCylinder(0.04, 0.1, sampling, "mug"));
  std::thread second_runner([&] { second.Run(); });
  struct Stop {
    Service& service;
    std::thread& runner;
    ~Stop() {
      service.RequestStop();
      runner.join();
    }
  } stop{second, second_runner};

  const auto services_deadline = std::chrono::steady_clock::now() + kCallTimeout;
  while (client().Services(kCallTimeout).size() < 2 && std::chrono::steady_clock::now() < services_deadline) {
    std::this_thread::sleep_for(milliseconds(20));
  }
  ASSERT_EQ(client().Services(kCallTimeout).size(), 2u);
  // A client that has just joined lists both at its first call, not only the
  // service whose status arrived first.
  for (int round = 0; round < 3; ++round) {
    ClientOptions fresh_options;
    fresh_options.domain_id = domain_;
    Client fresh(fresh_options);
    EXPECT_EQ(fresh.Services(kCallTimeout).size(), 2u) << "round " << round;
  }
  const auto balls = [&] {
    std::vector<Id16> holders;
    for (const ObjectInfo& info : client().Objects(kCallTimeout)) {
      if (info.report.name == "ball") holders.push_back(info.service_id);
    }
    return holders;
  };
  const std::vector<Id16> before = balls();
  ASSERT_EQ(before.size(), 2u);
  EXPECT_NE(before[0], before[1]);
  const auto holder = [&](const std::string& name) {
    for (const ObjectInfo& info : client().Objects(kCallTimeout)) {
      if (info.report.name == name) return info.service_id;
    }
    return Id16{};
  };
  // Each plan is routed to the one service that holds its object, also by a new
  // client whose catalogue history is still arriving (as every graspctl run's),
  // and the reply says which service answered.
  for (const char* name : {"crate", "mug", "crate", "mug"}) {
    PlanCall call = SphereCall();
    call.object = name;
    const PlanReply reply = client().Plan(call, kCallTimeout);
    EXPECT_EQ(reply.status, ReplyStatus::kOk) << name << ": " << reply.message;
    EXPECT_EQ(reply.service_id, holder(name)) << name;
    ClientOptions fresh_options;
    fresh_options.domain_id = domain_;
    Client fresh(fresh_options);
    const PlanReply fresh_reply = fresh.Plan(call, kCallTimeout);
    EXPECT_EQ(fresh_reply.status, ReplyStatus::kOk) << name << " from a new client: " << fresh_reply.message;
    EXPECT_EQ(fresh_reply.service_id, holder(name)) << name << " from a new client";
  }
  // A load of a name one service holds goes to that one, which refuses it: one
  // name must not come to mean two objects (the second service used to load it).
  // (Each service holds one of the two names: one of them is not the service a
  // load would go to otherwise.)
  for (const char* name : {"mug", "crate", "mug", "crate"}) {
    ClientOptions fresh_options;
    fresh_options.domain_id = domain_;
    Client fresh(fresh_options);
    // (Its catalogue first: a load waits for it only 0.5 s, which a loaded test
    // machine may take.)
    ASSERT_FALSE(fresh.Objects(kCallTimeout).empty());
    const ObjectReply again = fresh.LoadPrimitive(name, "box:x=0.1,y=0.1,z=0.1", kCallTimeout);
    EXPECT_EQ(again.status, ReplyStatus::kBadRequest) << name << ": " << again.message;
    EXPECT_EQ(again.service_id, holder(name)) << name;
  }
  const ObjectReply unloaded = client().Unload("ball", kCallTimeout);
  ASSERT_EQ(unloaded.status, ReplyStatus::kOk) << unloaded.message;
  // The dispose reaches the catalogue reader shortly after the reply.
  std::vector<Id16> after;
  const auto deadline = std::chrono::steady_clock::now() + kCallTimeout;
  do {
    after = balls();
    if (after.size() == 1) break;
    std::this_thread::sleep_for(milliseconds(20));
  } while (std::chrono::steady_clock::now() < deadline);
  ASSERT_EQ(after.size(), 1u);
  EXPECT_NE(after[0], unloaded.object.service_id);
  EXPECT_EQ(client().Plan(SphereCall(), kCallTimeout).status, ReplyStatus::kOk);  // the other ball
}

TEST_F(GraspdServiceTest, LoadAndUnloadObjects) {
  const std::filesystem::path root =
      std::filesystem::temp_directory_path() / ("graspd_root_" + std::to_string(getpid()));
  std::filesystem::create_directories(root);
  ServiceOptions options;
  options.model_root = root;
  StartService(options);
  const ObjectReply loaded = client().LoadPrimitive("can", "cylinder:radius=0.03,height=0.1", kCallTimeout);
  ASSERT_EQ(loaded.status, ReplyStatus::kOk) << loaded.message;
  EXPECT_EQ(loaded.object.report.kind, "cylinder");
  EXPECT_EQ(loaded.object.object_id, ObjectIdOf(loaded.object.service_id, "can"));
  EXPECT_NE(loaded.object.service_id, Id16{});
  EXPECT_EQ(client().Objects(milliseconds(5000)).size(), 3u);
  EXPECT_EQ(client().Plan([] {
                     PlanCall c = SphereCall();
                     c.object = "can";
                     return c;
                   }(),
                   kCallTimeout)
                .status,
            ReplyStatus::kOk);

  // Fewer samples than fingers could ever be placed apart on: refused.
  ObjectCall sparse;
  sparse.operation = ObjectCall::Operation::kLoadPrimitive;
  sparse.name = "sparse";
  sparse.source = "sphere:radius=0.1";
  sparse.sample_count = 3;
  const ObjectReply too_few = client().Object(sparse, kCallTimeout);
  EXPECT_EQ(too_few.status, ReplyStatus::kBadRequest);
  EXPECT_NE(too_few.message.find("sample_count 3 is not 0 (the default"), std::string::npos) << too_few.message;

  // A name that would forge a log line or drive a terminal is refused, not published.
  const ObjectReply forged = client().LoadPrimitive("a\ngraspd: stopped\x1b[2J", "sphere:radius=0.1", kCallTimeout);
  EXPECT_EQ(forged.status, ReplyStatus::kBadRequest);
  EXPECT_NE(forged.message.find("name \"a\\x0agraspd: stopped\\x1b[2J\": control character U+000A at byte 1"),
            std::string::npos)
      << forged.message;

  const ObjectReply refused = client().LoadPrimitive("evil", "/etc/passwd", kCallTimeout);
  EXPECT_EQ(refused.status, ReplyStatus::kBadRequest);
  EXPECT_NE(refused.message.find("not a primitive spec"), std::string::npos) << refused.message;

  ObjectCall file;
  file.operation = ObjectCall::Operation::kLoadFile;
  file.name = "escape";
  file.source = "../../etc/passwd";
  const ObjectReply outside = client().Object(file, kCallTimeout);
  EXPECT_EQ(outside.status, ReplyStatus::kBadRequest);
  EXPECT_NE(outside.message.find("outside the model root"), std::string::npos) << outside.message;

  // An ASCII STL tetrahedron, uploaded inline.
  ObjectCall mesh;
  mesh.operation = ObjectCall::Operation::kLoadMesh;
  mesh.name = "tetra";
  mesh.format_hint = "stl";
  mesh.sample_count = 500;
  mesh.mesh_bytes =
      "solid t\n"
      "facet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0 0.1 0\nvertex 0.1 0 0\nendloop\nendfacet\n"
      "facet normal 0 -1 0\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0 0.1\nendloop\nendfacet\n"
      "facet normal -1 0 0\nouter loop\nvertex 0 0 0\nvertex 0 0 0.1\nvertex 0 0.1 0\nendloop\nendfacet\n"
      "facet normal 1 1 1\nouter loop\nvertex 0.1 0 0\nvertex 0 0.1 0\nvertex 0 0 0.1\nendloop\nendfacet\n"
      "endsolid t\n";
  // A hint that names no mesh format is refused (assimp would sniff the bytes
  // and the catalogue would say "inline:xyz").
  ObjectCall mislabelled = mesh;
  mislabelled.name = "mislabelled";
  mislabelled.format_hint = "xyz";
  const ObjectReply unknown_format = client().Object(mislabelled, kCallTimeout);
  EXPECT_EQ(unknown_format.status, ReplyStatus::kBadRequest);
  EXPECT_NE(unknown_format.message.find("format_hint 'xyz' is not a mesh format graspd reads"), std::string::npos)
      << unknown_format.message;

  const ObjectReply uploaded = client().Object(mesh, kCallTimeout);
  ASSERT_EQ(uploaded.status, ReplyStatus::kOk) << uploaded.message;
  EXPECT_EQ(uploaded.object.report.triangles, 4);
  EXPECT_EQ(uploaded.object.report.source, "inline:stl");
  EXPECT_EQ(uploaded.object.sample_count, 500);

  // A file under the root loads, named as asked, with a source relative to the root.
  {
    std::ofstream out(root / "tetra.stl");
    out << mesh.mesh_bytes;
  }
  file.name = "tetra_file";
  file.source = "tetra.stl";
  const ObjectReply from_file = client().Object(file, kCallTimeout);
  ASSERT_EQ(from_file.status, ReplyStatus::kOk) << from_file.message;
  EXPECT_EQ(from_file.object.report.source, "tetra.stl");
  // A file that does not parse is named as the client named it, without the
  // service's root (its layout is not the client's business).
  {
    std::ofstream out(root / "notamesh.txt");
    out << "no mesh format holds this\n";
  }
  file.name = "notamesh";
  file.source = "notamesh.txt";
  const ObjectReply unparsed = client().Object(file, kCallTimeout);
  EXPECT_EQ(unparsed.status, ReplyStatus::kBadRequest);
  EXPECT_NE(unparsed.message.find("cannot load mesh 'notamesh.txt'"), std::string::npos) << unparsed.message;
  EXPECT_EQ(unparsed.message.find(std::filesystem::canonical(root).string()), std::string::npos) << unparsed.message;

  const ObjectReply unloaded = client().Unload("can", kCallTimeout);
  EXPECT_EQ(unloaded.status, ReplyStatus::kOk) << unloaded.message;
  const ObjectReply again = client().Unload("can", kCallTimeout);
  EXPECT_EQ(again.status, ReplyStatus::kUnknownObject);
  // Fields repeated in a message come back escaped: clients print them.
  const ObjectReply forged_spec = client().LoadPrimitive("orb", "sphere\r\x1b[1Aok", kCallTimeout);
  EXPECT_EQ(forged_spec.status, ReplyStatus::kBadRequest);
  EXPECT_NE(forged_spec.message.find("source 'sphere\\x0d\\x1b[1Aok' is not a primitive spec"), std::string::npos)
      << forged_spec.message;
  EXPECT_EQ(forged_spec.message.find('\x1b'), std::string::npos) << forged_spec.message;
  std::vector<std::string> names;
  for (const ObjectInfo& o : client().Objects(milliseconds(5000))) names.push_back(o.report.name);
  EXPECT_EQ(names, (std::vector<std::string>{"ball", "crate", "tetra", "tetra_file"}));
  // A late joiner does not see the unloaded object either.
  ClientOptions late_options;
  late_options.domain_id = domain_;
  Client late(late_options);
  EXPECT_EQ(late.Objects(milliseconds(5000)).size(), 4u);
  std::filesystem::remove_all(root);
}

TEST_F(GraspdServiceTest, ACrashingMeshParserCostsOnlyThatLoad) {
  // The parser stands in for assimp aborting on a hostile upload: graspd answers
  // that request with the crash and goes on serving.
  const std::filesystem::path script =
      std::filesystem::temp_directory_path() / ("graspd_abort_parser_" + std::to_string(::getpid()) + ".sh");
  std::ofstream(script) << "#!/bin/sh\nkill -ABRT $$\n";
  std::filesystem::permissions(script, std::filesystem::perms::owner_all);
  ServiceOptions options;
  options.mesh_sandbox.parser_path = script.string();
  StartService(options);
  ObjectCall mesh;
  mesh.operation = ObjectCall::Operation::kLoadMesh;
  mesh.name = "hostile";
  mesh.format_hint = "ply";
  mesh.mesh_bytes = "ply\nformat ascii 1.0\nend_header\n";
  const ObjectReply crashed = client().Object(mesh, kCallTimeout);
  EXPECT_EQ(crashed.status, ReplyStatus::kBadRequest);
  EXPECT_NE(crashed.message.find("mesh parser crashed (signal 6"), std::string::npos) << crashed.message;
  EXPECT_NE(crashed.message.find("hostile"), std::string::npos) << crashed.message;
  // Still serving: a plan on a bundled object, and a primitive load.
  const PlanReply plan = client().Plan(SphereCall(), kCallTimeout);
  EXPECT_EQ(plan.status, ReplyStatus::kOk) << plan.message;
  ObjectCall primitive;
  primitive.operation = ObjectCall::Operation::kLoadPrimitive;
  primitive.name = "can";
  primitive.source = "cylinder:radius=0.03,height=0.1";
  EXPECT_EQ(client().Object(primitive, kCallTimeout).status, ReplyStatus::kOk);
  std::filesystem::remove(script);
}

// A model root that is not a folder stops the service, saying what it is: a
// link to nothing (a share not mounted) is named as such.
TEST(GraspdServiceOptionsTest, AModelRootThatIsNoFolderIsRefusedSayingWhatItIs) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("graspd_root_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "file") << "x";
  std::filesystem::create_symlink(dir / "unmounted", dir / "share");
  const auto message = [&](const std::filesystem::path& root) {
    ServiceOptions options;
    options.domain_id = ClaimTestDomain();
    options.model_root = root;
    try {
      Service service(options);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_EQ(message(dir / "share"), "model root '" + (dir / "share").string() +
                                        "' is not a directory: No such file or directory (a symbolic link to '" +
                                        (dir / "unmounted").string() + "')");
  EXPECT_EQ(message(dir / "file"), "model root '" + (dir / "file").string() + "' is not a directory");
  std::filesystem::create_symlink("share", dir / "chain");  // a relative link, to the link above
  EXPECT_EQ(message(dir / "chain"), "model root '" + (dir / "chain").string() +
                                        "' is not a directory: No such file or directory (a symbolic link to '" +
                                        (dir / "share").string() + "')");
  std::filesystem::remove_all(dir);
}

// Options Cyclone would take silently (-1 is its default domain, 0) or fail
// on with a bare return code are refused naming the field.
TEST(GraspClient, RefusesOptionsOutOfRange) {
  for (const int domain : {-1, kMaxDomainId + 1}) {
    ClientOptions options;
    options.domain_id = domain;
    try {
      Client client(options);
      FAIL() << "domain " << domain << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()), "ClientOptions::domain_id " + std::to_string(domain) + " is not in 0..232");
    }
  }
  ClientOptions options;
  options.domain_id = ClaimTestDomain();
  options.retry_interval = milliseconds(0);
  EXPECT_THROW(Client client(options), std::invalid_argument);
}

TEST(GraspClient, TimesOutWithoutAService) {
  ClientOptions options;
  options.domain_id = ClaimTestDomain();
  Client client(options);
  EXPECT_FALSE(client.WaitForService(milliseconds(200)));
  try {
    client.Plan(SphereCall(), milliseconds(300));
    FAIL() << "no timeout";
  } catch (const TimeoutError& e) {
    EXPECT_NE(std::string(e.what()).find("no graspd matched on DDS domain " + std::to_string(options.domain_id)),
              std::string::npos)
        << e.what();
  }
  EXPECT_TRUE(client.Objects(milliseconds(100)).empty());
  EXPECT_FALSE(client.ServiceAlive());
}

TEST(GraspClient, NoticesADeadService) {
  ServiceOptions options;
  options.domain_id = ClaimTestDomain();
  options.threads = 1;
  ClientOptions client_options;
  client_options.domain_id = options.domain_id;
  Client client(client_options);
  {
    Service service(options);
    std::thread runner([&] { service.Run(); });
    ASSERT_TRUE(client.WaitForService(kCallTimeout));
    ASSERT_EQ(client.Services(milliseconds(5000)).size(), 1u);
    EXPECT_TRUE(client.ServiceAlive());
    service.RequestStop();
    runner.join();
  }
  const auto deadline = std::chrono::steady_clock::now() + kCallTimeout;
  while (client.ServiceAlive() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(milliseconds(20));
  }
  EXPECT_FALSE(client.ServiceAlive());
  EXPECT_TRUE(client.Services(milliseconds(100)).empty());
}

// A service that matches and never answers: the endpoints of graspd, and its
// RUNNING status if asked for.
struct MuteService {
  MuteService(int domain, bool with_status)
      : participant(domain),
        topics(participant),
        plan_requests(participant, topics.plan_request, dds::RequestReplyQos()),
        object_requests(participant, topics.object_request, dds::RequestReplyQos()),
        plan_replies(participant, topics.plan_reply, dds::ReplyWriterQos(dds::kServiceLease)),
        object_replies(participant, topics.object_reply, dds::ReplyWriterQos(dds::kServiceLease)),
        status(participant, topics.status, dds::StatusWriterQos()) {
    if (with_status) {
      ServiceInfo info;
      info.service_id = participant.guid();
      status.Write(wire::EncodeServiceStatus(info));
    }
  }
  dds::Participant participant;
  dds::GraspdTopics topics;
  dds::Reader<graspd_PlanRequest> plan_requests;
  dds::Reader<graspd_ObjectRequest> object_requests;
  dds::Writer<graspd_PlanReply> plan_replies;
  dds::Writer<graspd_ObjectReply> object_replies;
  dds::Writer<graspd_ServiceStatus> status;
};

// A service that leaves (its reply writers unmatched) while a call waits for
// it fails the call at once, whether the call named it (its status was known)
// or was sent to any service (none known), and whichever joined first.
TEST(GraspClient, ACallFailsSoonWhenItsServiceLeaves) {
  constexpr milliseconds kSoon{3000};  // far below the call's timeout
  for (const bool with_status : {true, false}) {
    for (const bool service_first : {true, false}) {
      SCOPED_TRACE(std::string(with_status ? "status known" : "no status") +
                   (service_first ? ", service first" : ", client first"));
      const int domain = ClaimTestDomain();
      ClientOptions options;
      options.domain_id = domain;
      std::unique_ptr<MuteService> mute;
      if (service_first) mute = std::make_unique<MuteService>(domain, with_status);
      Client client(options);
      if (!mute) mute = std::make_unique<MuteService>(domain, with_status);
      ASSERT_TRUE(client.WaitForService(kCallTimeout));
      PlanCall call = SphereCall();
      std::future<PlanReply> reply = client.PlanAsync(call, kCallTimeout);
      std::this_thread::sleep_for(milliseconds(800));  // past the client's wait for a status
      ASSERT_NE(reply.wait_for(milliseconds(0)), std::future_status::ready);
      const auto left = std::chrono::steady_clock::now();
      mute.reset();
      ASSERT_EQ(reply.wait_for(kCallTimeout), std::future_status::ready);
      EXPECT_THROW(reply.get(), ServiceLostError);
      EXPECT_LT(std::chrono::steady_clock::now() - left, kSoon);
    }
  }
}

}  // namespace
}  // namespace grasp::service
