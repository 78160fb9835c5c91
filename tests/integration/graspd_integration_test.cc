// graspd end to end: a real graspd child process per test, on a private DDS
// domain, driven through grasp::Client. Every test checks with a ReplySpy that
// each request sent got exactly one reply on the wire (the clients here never
// retry, except in the restart test, where retrying is the point).
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <functional>
#include <future>
#include <limits>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "grasp/client.h"
#include "grasp/dds_entities.h"
#include "grasp/force_closure.h"
#include "grasp/object_model.h"
#include "grasp/planner.h"
#include "harness.h"

namespace grasp::testing {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using Clock = std::chrono::steady_clock;

// Generous limits: they bound hangs on a loaded machine and are not timing assertions.
constexpr milliseconds kStartTimeout = seconds(30);
constexpr milliseconds kCallTimeout = seconds(60);
constexpr milliseconds kSpyTimeout = seconds(10);
// Far beyond any test's duration: a reply that needs a retry is a lost reply.
constexpr milliseconds kNoRetry = seconds(600);

constexpr double kSurfaceTol = 1e-9;     // m, a contact's distance to the analytic surface
constexpr double kSameResultTol = 1e-9;  // service vs in-process planning of the same request
constexpr double kStlVolumeRelTol = 1e-6;  // STL stores single-precision coordinates

ClientOptions OptionsFor(int domain, milliseconds retry = kNoRetry) {
  ClientOptions options;
  options.domain_id = domain;
  options.retry_interval = retry;
  return options;
}

PlanCall SmallCall(const std::string& object, std::uint64_t seed = 1) {
  PlanCall call;
  call.object = object;
  call.request.fingers = MakeUnconstrainedFingers(4);
  call.request.mu = 0.5;
  call.request.max_sets = 1000;
  call.request.top_k = 5;
  call.request.seed = seed;
  return call;
}

const ObjectInfo* Find(const std::vector<ObjectInfo>& objects, const std::string& name) {
  for (const ObjectInfo& info : objects) {
    if (info.report.name == name) return &info;
  }
  return nullptr;
}

std::vector<std::string> Names(const std::vector<ObjectInfo>& objects) {
  std::vector<std::string> names;
  for (const ObjectInfo& info : objects) names.push_back(info.report.name);
  return names;
}

/// Polls the status until `done(status)` or `timeout`; false on timeout.
/// Asserts that the spy saw exactly one reply to each of `client`'s `sent` requests.
void ExpectExactlyOneReplyEach(ReplySpy& spy, const Client& client, std::size_t sent) {
  spy.WaitForReplies(client.client_id(), sent, kSpyTimeout);
  const auto replies = spy.RepliesTo(client.client_id());
  EXPECT_EQ(replies.size(), sent) << "requests with a reply";
  for (const auto& [request_id, statuses] : replies) {
    EXPECT_EQ(statuses.size(), 1u) << "replies to request " << request_id;
  }
}

class GraspdTest : public ::testing::Test {
 protected:
  void SetUp() override {
    UseProjectDdsConfig();
    domain_ = ClaimTestDomain();
  }

  /// graspd with the paper's cylinder and sphere.
  std::unique_ptr<ChildProcess> StartWithDemoObjects(std::vector<std::string> extra = {}) {
    std::vector<std::string> args{"--object", std::string("cylinder=") + kCylinderSpec, "--object",
                                  std::string("sphere=") + kSphereSpec};
    args.insert(args.end(), extra.begin(), extra.end());
    return StartGraspd(domain_, args);
  }

  /// The same with no cap of sets (limits.max_sets 1e12): a plan of that many
  /// sets runs for its whole time budget, long enough to be seen in flight (the
  /// status comes once a second) and to be stopped under it. With the default
  /// cap of a million sets a plan ends in about 1.5 s.
  std::unique_ptr<ChildProcess> StartWithoutSetCap(std::vector<std::string> extra = {}) {
    const std::filesystem::path config = config_dir_.Write("graspd.json", "{\"limits\": {\"max_sets\": 1000000000000}}");
    extra.insert(extra.begin(), {"--config", config.string()});
    return StartWithDemoObjects(extra);
  }

  int domain_{0};
  TempDir config_dir_;
};

TEST_F(GraspdTest, PlanReplyGraspsPassTheExactTest) {
  const auto graspd = StartWithDemoObjects();
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  const std::vector<ObjectInfo> objects = WaitForObjects(client, {"cylinder"}, kStartTimeout);
  const ObjectInfo* cylinder = Find(objects, "cylinder");
  ASSERT_NE(cylinder, nullptr);

  PlanCall call = SmallCall("cylinder");
  // A pose other than identity, so that the planning-frame fields are checked too.
  call.request.X_PO.translation() = Eigen::Vector3d(0.1, -0.2, 0.3);
  call.request.X_PO.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const PlanReply reply = client.Plan(call, kCallTimeout);
  ASSERT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  EXPECT_TRUE(reply.message.empty());
  ASSERT_FALSE(reply.result.grasps.empty());
  EXPECT_LE(reply.result.grasps.size(), 5u);
  EXPECT_EQ(reply.result.stats.sets, 1000);
  EXPECT_GE(reply.result.stats.geometric + reply.result.stats.exact, reply.result.stats.unique);
  EXPECT_GE(reply.result.stats.unique, static_cast<std::int64_t>(reply.result.grasps.size()));

  const std::shared_ptr<const ObjectModel> local = ObjectModel::FromSpec(kCylinderSpec);
  ForceClosureOptions fc;
  fc.characteristic_length = cylinder->report.characteristic_length;
  ForceClosureSolver solver(fc);
  for (std::size_t g = 0; g < reply.result.grasps.size(); ++g) {
    const PlannedGrasp& grasp = reply.result.grasps[g];
    SCOPED_TRACE("grasp rank " + std::to_string(grasp.rank));
    EXPECT_EQ(grasp.rank, static_cast<int>(g) + 1);
    ASSERT_EQ(grasp.contacts.size(), 4u);
    std::vector<Contact> contacts;
    for (std::size_t c = 0; c < grasp.contacts.size(); ++c) {
      const PlannedContact& k = grasp.contacts[c];
      EXPECT_EQ(k.finger, call.request.fingers[c].finger);
      EXPECT_NEAR(local->CalcDistanceToSurface(k.p_OC), 0.0, kSurfaceTol);
      EXPECT_TRUE((call.request.X_PO * k.p_OC).isApprox(k.p_PC, 1e-12));
      EXPECT_TRUE((call.request.X_PO.linear() * k.n_O).isApprox(k.n_P, 1e-12));
      // Torques about the centroid, as the planner takes them.
      contacts.push_back(MakeContact(k.p_OC - cylinder->report.p_OCentroid, k.n_O, call.request.mu));
    }
    const Grasp exact(contacts);
    EXPECT_TRUE(solver.CalcForceClosure(exact));
    EXPECT_GT(grasp.epsilon, 0.0);
    EXPECT_NEAR(grasp.epsilon, solver.CalcEpsilon(exact), 1e-6 * std::max(1.0, grasp.epsilon));
    EXPECT_LE(grasp.min_mu, call.request.mu);
    if (g > 0) {
      EXPECT_LE(grasp.epsilon, reply.result.grasps[g - 1].epsilon);
    }
  }
  ExpectExactlyOneReplyEach(spy, client, 1);
}

TEST_F(GraspdTest, EightClientsAtOnceEachGetOnlyTheirOwnReplies) {
  constexpr int kClients = 8;
  constexpr int kCallsPerClient = 3;
  constexpr int kSamples = 4000;
  constexpr std::uint64_t kSampleSeed = 7;
  // Room for every request at once: a full queue would rightly answer BUSY.
  const TempDir config_dir;
  const std::filesystem::path config = config_dir.Write("graspd.json", "{\"queue_capacity\": 64}");
  const auto graspd = StartGraspd(domain_, {"--config", config.string()});
  Client loader(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(loader.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  ObjectCall load;
  load.operation = ObjectCall::Operation::kLoadPrimitive;
  load.name = "cyl";
  load.source = kCylinderSpec;
  load.sample_count = kSamples;
  load.sample_seed = kSampleSeed;
  const ObjectReply loaded = loader.Object(load, kCallTimeout);
  ASSERT_EQ(loaded.status, ReplyStatus::kOk) << loaded.message;
  EXPECT_EQ(loaded.object.sample_count, kSamples);

  // The same object in process: the reference each client's replies must match.
  const std::shared_ptr<const ObjectModel> local =
      ObjectModel::FromSpec(kCylinderSpec, SamplingOptions{kSamples, kSampleSeed});

  std::vector<std::unique_ptr<Client>> clients;
  for (int i = 0; i < kClients; ++i) clients.push_back(std::make_unique<Client>(OptionsFor(domain_)));
  std::vector<std::vector<PlanCall>> calls(kClients);
  std::vector<std::vector<std::future<PlanReply>>> futures(kClients);
  std::vector<std::thread> threads;
  for (int i = 0; i < kClients; ++i) {
    for (int j = 0; j < kCallsPerClient; ++j) {
      PlanCall call = SmallCall("cyl", 1000 + 10 * static_cast<std::uint64_t>(i) + static_cast<std::uint64_t>(j));
      call.request.top_k = 2 + i;  // a reply routed to the wrong client would have the wrong size
      calls[static_cast<std::size_t>(i)].push_back(call);
    }
  }
  // All clients start at once; each has its calls in flight together.
  for (int i = 0; i < kClients; ++i) {
    threads.emplace_back([&, i] {
      Client& client = *clients[static_cast<std::size_t>(i)];
      for (const PlanCall& call : calls[static_cast<std::size_t>(i)]) {
        futures[static_cast<std::size_t>(i)].push_back(client.PlanAsync(call, kCallTimeout));
      }
    });
  }
  for (std::thread& t : threads) t.join();

  for (int i = 0; i < kClients; ++i) {
    for (int j = 0; j < kCallsPerClient; ++j) {
      SCOPED_TRACE("client " + std::to_string(i) + " call " + std::to_string(j));
      const PlanCall& call = calls[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
      const PlanReply reply = futures[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)].get();
      ASSERT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
      const PlanResult expected = Plan(*local, call.request);
      ASSERT_EQ(reply.result.grasps.size(), expected.grasps.size());
      EXPECT_EQ(reply.result.stats.sets, expected.stats.sets);
      EXPECT_EQ(reply.result.stats.geometric, expected.stats.geometric);
      EXPECT_EQ(reply.result.stats.exact, expected.stats.exact);
      EXPECT_EQ(reply.result.stats.unique, expected.stats.unique);
      for (std::size_t g = 0; g < expected.grasps.size(); ++g) {
        const PlannedGrasp& a = reply.result.grasps[g];
        const PlannedGrasp& b = expected.grasps[g];
        EXPECT_NEAR(a.epsilon, b.epsilon, kSameResultTol);
        ASSERT_EQ(a.contacts.size(), b.contacts.size());
        for (std::size_t c = 0; c < a.contacts.size(); ++c) {
          EXPECT_TRUE(a.contacts[c].p_OC.isApprox(b.contacts[c].p_OC, kSameResultTol));
        }
      }
    }
  }
  ExpectExactlyOneReplyEach(spy, loader, 1);
  for (const auto& client : clients) ExpectExactlyOneReplyEach(spy, *client, kCallsPerClient);
}

struct BadCase {
  std::string label;
  std::function<void(PlanCall&, const ServiceLimits&)> mutate;
  ReplyStatus status;
  std::vector<std::string> any_of;  // the message names the field: one of these appears
};

TEST_F(GraspdTest, EveryBadRequestGetsItsStatusAndTheServiceKeepsServing) {
  const auto graspd = StartWithDemoObjects();
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  const std::vector<ServiceInfo> services = client.Services(kStartTimeout);
  ASSERT_EQ(services.size(), 1u);
  const ServiceLimits limits = services[0].limits;
  const double kNaN = std::numeric_limits<double>::quiet_NaN();

  const std::vector<BadCase> cases = {
      {"unknown object", [](PlanCall& c, const ServiceLimits&) { c.object = "no_such_object"; },
       ReplyStatus::kUnknownObject, {"no_such_object"}},
      {"mu NaN", [&](PlanCall& c, const ServiceLimits&) { c.request.mu = kNaN; }, ReplyStatus::kBadRequest,
       {"mu", "friction"}},
      {"mu 0", [](PlanCall& c, const ServiceLimits&) { c.request.mu = 0.0; }, ReplyStatus::kBadRequest,
       {"mu", "friction"}},
      {"mu -1", [](PlanCall& c, const ServiceLimits&) { c.request.mu = -1.0; }, ReplyStatus::kBadRequest,
       {"mu", "friction"}},
      {"empty region",
       [](PlanCall& c, const ServiceLimits&) {
         FingerRegion& f = c.request.fingers[1];
         f.shape = FingerRegion::Shape::kBox;
         f.box_min_P = Eigen::Vector3d(10, 10, 10);
         f.box_max_P = Eigen::Vector3d(11, 11, 11);
       },
       ReplyStatus::kBadRequest, {"index"}},
      {"malformed box (min > max)",
       [](PlanCall& c, const ServiceLimits&) {
         FingerRegion& f = c.request.fingers[2];
         f.shape = FingerRegion::Shape::kBox;
         f.box_min_P = Eigen::Vector3d(1, 1, 1);
         f.box_max_P = Eigen::Vector3d(-1, -1, -1);
       },
       ReplyStatus::kBadRequest, {"middle", "box"}},
      {"malformed sphere (radius < 0)",
       [](PlanCall& c, const ServiceLimits&) {
         FingerRegion& f = c.request.fingers[3];
         f.shape = FingerRegion::Shape::kSphere;
         f.radius = -0.1;
       },
       ReplyStatus::kBadRequest, {"radius"}},
      {"duplicate finger names", [](PlanCall& c, const ServiceLimits&) { c.request.fingers[1].finger = "thumb"; },
       ReplyStatus::kBadRequest, {"thumb", "unique", "finger"}},
      {"one finger", [](PlanCall& c, const ServiceLimits&) { c.request.fingers.resize(1); },
       ReplyStatus::kBadRequest, {"finger"}},
      {"no fingers", [](PlanCall& c, const ServiceLimits&) { c.request.fingers.clear(); },
       ReplyStatus::kBadRequest, {"finger"}},
      {"sets over the limit", [](PlanCall& c, const ServiceLimits& l) { c.request.max_sets = l.max_sets + 1; },
       ReplyStatus::kBadRequest, {"max_sets"}},
      {"sets 0", [](PlanCall& c, const ServiceLimits&) { c.request.max_sets = 0; }, ReplyStatus::kBadRequest,
       {"max_sets"}},
      {"time budget over the limit",
       [](PlanCall& c, const ServiceLimits& l) { c.request.time_budget_ms = 2 * l.max_time_budget_ms; },
       ReplyStatus::kBadRequest, {"time_budget"}},
      {"time budget NaN", [&](PlanCall& c, const ServiceLimits&) { c.request.time_budget_ms = kNaN; },
       ReplyStatus::kBadRequest, {"time_budget"}},
      {"top_k over the limit", [](PlanCall& c, const ServiceLimits& l) { c.request.top_k = l.max_top_k + 1; },
       ReplyStatus::kBadRequest, {"top_k"}},
      {"top_k 0", [](PlanCall& c, const ServiceLimits&) { c.request.top_k = 0; }, ReplyStatus::kBadRequest,
       {"top_k"}},
      {"deadline over the limit", [](PlanCall& c, const ServiceLimits& l) { c.deadline_ms = 2 * l.max_deadline_ms; },
       ReplyStatus::kBadRequest, {"deadline"}},
      {"cone edges 2", [](PlanCall& c, const ServiceLimits&) { c.request.exact.cone_edges = 2; },
       ReplyStatus::kBadRequest, {"cone_edges"}},
      {"method geometric with linearised cones",
       [](PlanCall& c, const ServiceLimits&) {
         c.request.method = Method::kGeometric;
         c.request.exact.cone_edges = 8;
       },
       ReplyStatus::kBadRequest, {"method geometric decides with circular friction cones; exact.cone_edges 8"}},
  };  // (a non-unit quaternion, which the C++ client cannot send: RawRequestsAreCheckedOnReceipt)
  std::size_t sent = 0;
  for (const BadCase& bad : cases) {
    SCOPED_TRACE(bad.label);
    PlanCall call = SmallCall("cylinder");
    bad.mutate(call, limits);
    const PlanReply reply = client.Plan(call, kCallTimeout);
    ++sent;
    EXPECT_EQ(reply.status, bad.status) << ToString(reply.status) << ": " << reply.message;
    EXPECT_TRUE(reply.result.grasps.empty());
    const bool named = std::any_of(bad.any_of.begin(), bad.any_of.end(), [&](const std::string& word) {
      return reply.message.find(word) != std::string::npos;
    });
    EXPECT_TRUE(named) << "message: " << reply.message;
  }
  // Six fingers cannot be encoded (the IDL's bound is five): refused before sending.
  PlanCall six = SmallCall("cylinder");
  six.request.fingers = MakeUnconstrainedFingers(5);
  six.request.fingers.push_back(six.request.fingers.back());
  six.request.fingers.back().finger = "sixth";
  try {
    client.Plan(six, kCallTimeout);
    ADD_FAILURE() << "six fingers were sent";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fingers"), std::string::npos) << e.what();
  }
  // A bad load, too.
  const ObjectReply bad_load = client.LoadPrimitive("bad", "sphere:radius=-1", kCallTimeout);
  ++sent;
  EXPECT_EQ(bad_load.status, ReplyStatus::kBadRequest) << bad_load.message;
  EXPECT_NE(bad_load.message.find("radius"), std::string::npos) << bad_load.message;

  // The service still serves.
  const PlanReply good = client.Plan(SmallCall("cylinder"), kCallTimeout);
  ++sent;
  EXPECT_EQ(good.status, ReplyStatus::kOk) << good.message;
  EXPECT_FALSE(good.result.grasps.empty());
  const std::vector<ServiceInfo> after = client.Services(kStartTimeout);
  ASSERT_FALSE(after.empty());
  ExpectExactlyOneReplyEach(spy, client, sent);
  EXPECT_TRUE(graspd->running());
}

// Raw samples, as a client that builds them itself (another language, another
// vendor) sends them: graspd checks them on receipt.
TEST_F(GraspdTest, RawRequestsAreCheckedOnReceipt) {
  const auto graspd = StartWithDemoObjects();
  ReplySpy raw(domain_);
  ASSERT_TRUE(raw.WaitForService(kStartTimeout));
  const PlanCall call = SmallCall("cylinder");
  // Cyclone itself refuses to write a sequence beyond its IDL bound (six fingers)
  // or an enum value outside the enumeration, so those can only come from another
  // vendor's writer; they are not sent.
  std::vector<graspd_FingerRegion> six;
  EXPECT_THROW(raw.SendRawPlanRequest(100, call,
                                      [&](graspd_PlanRequest& s) {
                                        six.assign(s.fingers._buffer, s.fingers._buffer + s.fingers._length);
                                        six.resize(6, six.back());
                                        s.fingers._buffer = six.data();
                                        s.fingers._length = s.fingers._maximum = 6;
                                      }),
               dds::DdsError);
  EXPECT_THROW(raw.SendRawPlanRequest(101, call,
                                      [](graspd_PlanRequest& s) { s.method = static_cast<graspd_PlanMethod>(7); }),
               dds::DdsError);
  // Quaternions of norm 1.01 (refused) and 1 + 1e-7 (within the 1e-6 tolerance).
  raw.SendRawPlanRequest(1, call, [](graspd_PlanRequest& s) { s.X_PO.qw = 1.01; });
  raw.SendRawPlanRequest(2, call, [](graspd_PlanRequest& s) { s.X_PO.qw = 1.0 + 1e-7; });
  // A pose position that is not finite.
  raw.SendRawPlanRequest(3, call, [](graspd_PlanRequest& s) {
    s.X_PO.position[1] = std::numeric_limits<double>::infinity();
  });
  raw.SendRawPlanRequest(4, call, [](graspd_PlanRequest&) {});
  raw.WaitForReplies(raw.id(), 4, kCallTimeout);
  const auto replies = raw.RepliesTo(raw.id());
  ASSERT_EQ(replies.size(), 4u);
  for (const auto& [id, statuses] : replies) EXPECT_EQ(statuses.size(), 1u) << "request " << id;
  EXPECT_EQ(replies.at(1), std::vector<ReplyStatus>{ReplyStatus::kBadRequest});
  EXPECT_EQ(replies.at(2), std::vector<ReplyStatus>{ReplyStatus::kOk});
  EXPECT_EQ(replies.at(3), std::vector<ReplyStatus>{ReplyStatus::kBadRequest});
  EXPECT_EQ(replies.at(4), std::vector<ReplyStatus>{ReplyStatus::kOk});
}

TEST_F(GraspdTest, ClientStartedBeforeTheServiceIsServed) {
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  std::future<PlanReply> pending = client.PlanAsync(SmallCall("sphere"), kCallTimeout);
  std::this_thread::sleep_for(milliseconds(300));  // the call is waiting for a service
  const auto graspd = StartWithDemoObjects();
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  const PlanReply reply = pending.get();
  EXPECT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  EXPECT_FALSE(reply.result.grasps.empty());
  // The spy may have matched after the reply went out; it can see at most one.
  spy.WaitForReplies(client.client_id(), 1, milliseconds(500));
  EXPECT_LE(spy.CountTo(client.client_id()), 1u);
}

TEST_F(GraspdTest, ServiceKilledAndRestartedWhileTheClientRetries) {
  auto graspd = StartWithoutSetCap();
  ClientOptions options = OptionsFor(domain_, milliseconds(300));
  options.fail_when_service_lost = false;  // keep the call through the restart
  Client client(options);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  const std::vector<ServiceInfo> services = client.Services(kStartTimeout);
  ASSERT_FALSE(services.empty());
  PlanCall slow = SmallCall("cylinder");
  slow.request.max_sets = services[0].limits.max_sets;  // no cap: the search takes 30 % of the budget
  // In flight for at least 2.1 s, so that the status (published once a second)
  // shows it before the kill; a shorter plan may end unseen on a busy machine.
  slow.request.time_budget_ms = 7000;
  std::future<PlanReply> pending = client.PlanAsync(slow, kCallTimeout);
  ASSERT_TRUE(WaitForStatus(client, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout));
  graspd->Signal(SIGKILL);
  const std::optional<int> killed = graspd->WaitExit(kStartTimeout);
  ASSERT_TRUE(killed.has_value());
  EXPECT_TRUE(WIFSIGNALED(*killed));
  EXPECT_EQ(pending.wait_for(milliseconds(0)), std::future_status::timeout) << "answered before the kill";
  graspd = StartWithoutSetCap();  // the same domain and limits; the client keeps re-sending
  const PlanReply reply = pending.get();
  EXPECT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  EXPECT_FALSE(reply.result.grasps.empty());
}

TEST_F(GraspdTest, SigtermWithRequestsInFlightAnswersEachOnceAndExitsZero) {
  constexpr int kRequests = 6;
  const auto graspd = StartWithDemoObjects({"--threads", "2"});
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  const std::vector<ServiceInfo> services = client.Services(kStartTimeout);
  ASSERT_FALSE(services.empty());
  // queue_capacity counts both lanes; plans have half of it.
  ASSERT_GE(services[0].queue_capacity / 2 + services[0].workers, kRequests) << "the test would see BUSY";
  std::vector<std::future<PlanReply>> pending;
  for (int i = 0; i < kRequests; ++i) {
    PlanCall call = SmallCall("cylinder", static_cast<std::uint64_t>(i + 1));
    call.request.max_sets = services[0].limits.max_sets;
    call.request.time_budget_ms = 1000;
    pending.push_back(client.PlanAsync(call, kCallTimeout));
  }
  // Every request has reached graspd (queued or running) before it is told to stop.
  ASSERT_TRUE(WaitForStatus(
      client, [&](const ServiceInfo& s) { return s.queue_depth + s.in_flight + static_cast<int>(s.requests_served) >= kRequests; },
      kStartTimeout));
  graspd->Signal(SIGTERM);
  int answered = 0, refused = 0;
  for (std::future<PlanReply>& f : pending) {
    const PlanReply reply = f.get();  // a TimeoutError here would be a lost request
    if (reply.status == ReplyStatus::kOk) {
      ++answered;
    } else {
      EXPECT_EQ(reply.status, ReplyStatus::kShuttingDown) << reply.message;
      ++refused;
    }
  }
  EXPECT_EQ(answered + refused, kRequests);
  const std::optional<int> status = graspd->WaitExit(kStartTimeout);
  ASSERT_TRUE(status.has_value()) << "graspd still running after SIGTERM";
  ASSERT_TRUE(WIFEXITED(*status)) << "wait status " << *status;
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  ExpectExactlyOneReplyEach(spy, client, kRequests);
}

TEST_F(GraspdTest, SigtermCancelsALongPlanAndAnswersItAtOnce) {
  const auto graspd = StartWithoutSetCap({"--threads", "1"});
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  const std::vector<ServiceInfo> services = client.Services(kStartTimeout);
  ASSERT_FALSE(services.empty());
  PlanCall endless = SmallCall("cylinder");
  endless.request.max_sets = services[0].limits.max_sets;
  endless.request.time_budget_ms = services[0].limits.max_time_budget_ms;  // 30 s by default
  endless.deadline_ms = services[0].limits.max_deadline_ms;
  ASSERT_GE(endless.request.time_budget_ms, 20000.0) << "the test needs a plan far longer than its limits below";
  std::future<PlanReply> pending = client.PlanAsync(endless, kCallTimeout);
  ASSERT_TRUE(WaitForStatus(client, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout));
  const Clock::time_point signalled = Clock::now();
  graspd->Signal(SIGTERM);
  // Limits far below the plan's budget: a shutdown that waited for the plan fails them.
  constexpr milliseconds kPrompt = seconds(8);
  ASSERT_EQ(pending.wait_for(kPrompt), std::future_status::ready) << "the running plan was not cancelled";
  const PlanReply reply = pending.get();
  EXPECT_EQ(reply.status, ReplyStatus::kShuttingDown) << reply.message;
  EXPECT_NE(reply.message.find("planning cancelled after"), std::string::npos) << reply.message;
  EXPECT_TRUE(reply.result.grasps.empty());
  const std::optional<int> status = graspd->WaitExit(kPrompt - std::chrono::duration_cast<milliseconds>(Clock::now() - signalled));
  ASSERT_TRUE(status.has_value()) << "graspd still running after SIGTERM";
  ASSERT_TRUE(WIFEXITED(*status)) << "wait status " << *status;
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  ExpectExactlyOneReplyEach(spy, client, 1);
}

// A second signal exits at once with the shell's status for it, 128 + its
// number. SIGINT and SIGTERM sent together are both pending when graspd's signal
// thread looks (standard signals of one kind would merge), lowest number first.
TEST_F(GraspdTest, ASecondSignalExitsAtOnceWithItsStatus) {
  const auto graspd = StartWithoutSetCap({"--threads", "1"});
  Client client(OptionsFor(domain_));
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  graspd->Signal(SIGINT);
  graspd->Signal(SIGTERM);
  const std::optional<int> status = graspd->WaitExit(seconds(8));
  ASSERT_TRUE(status.has_value()) << "graspd still running after two signals";
  ASSERT_TRUE(WIFEXITED(*status)) << "wait status " << *status;
  const std::string log = graspd->Log();
  EXPECT_NE(log.find("graspd: second signal, exiting at once"), std::string::npos) << log;
  EXPECT_EQ(WEXITSTATUS(*status), 128 + SIGTERM) << log;
}

// Runs `start` (starting graspd) with GRASPD_MESH_PARSER set to a parser, in
// `dir`, that never answers: every mesh parse then hangs until killed.
template <typename Start>
std::unique_ptr<ChildProcess> WithStuckParser(const TempDir& dir, Start start) {
  const std::filesystem::path parser = dir.Write("stuck-parser", "#!/bin/sh\nexec sleep 60\n");
  std::filesystem::permissions(parser, std::filesystem::perms::owner_all);
  EXPECT_EQ(setenv("GRASPD_MESH_PARSER", parser.c_str(), 1), 0);
  std::unique_ptr<ChildProcess> graspd = start();
  unsetenv("GRASPD_MESH_PARSER");
  return graspd;
}

// Whether a process whose parent is `parent` runs (from /proc/*/stat).
bool HasChildProcess(pid_t parent) {
  std::error_code error;
  for (const std::filesystem::directory_entry& entry : std::filesystem::directory_iterator("/proc", error)) {
    std::ifstream stat(entry.path() / "stat");
    std::string line;
    if (!std::getline(stat, line)) continue;
    // pid (comm) state ppid ...: comm may hold spaces, so parse after its ')'.
    const std::size_t close = line.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(line.substr(close + 1));
    std::string state;
    pid_t ppid = 0;
    if (rest >> state >> ppid && ppid == parent) return true;
  }
  return false;
}

// Start-up meshes are parsed before graspd serves; a signal meanwhile stops the
// loads (the parse in the sandbox is killed) instead of waiting for them. The
// parser here never answers, so without that graspd would wait out the
// sandbox's 30 s wall limit. `args` name a cube.stl in `dir`.
void ExpectSigtermStopsStartUpParse(int domain, const TempDir& dir, const std::vector<std::string>& args) {
  const auto graspd = WithStuckParser(dir, [&] { return StartGraspd(domain, args); });
  // Wait until graspd is parsing (its parser runs: a child of its own).
  const Clock::time_point start = Clock::now();
  bool parsing = false;
  while (!parsing && Clock::now() - start < kStartTimeout) {
    parsing = HasChildProcess(graspd->pid());
    if (!parsing) std::this_thread::sleep_for(milliseconds(20));
  }
  ASSERT_TRUE(parsing) << graspd->Log();
  const Clock::time_point signalled = Clock::now();
  graspd->Signal(SIGTERM);
  constexpr milliseconds kPrompt = seconds(10);  // far below the parse's 30 s limit
  const std::optional<int> status = graspd->WaitExit(kPrompt);
  ASSERT_TRUE(status.has_value()) << "graspd still loading " << kPrompt.count() << " ms after SIGTERM";
  ASSERT_TRUE(WIFEXITED(*status)) << "wait status " << *status;
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  EXPECT_LT(Clock::now() - signalled, kPrompt);
  const std::string log = graspd->Log();
  EXPECT_NE(log.find("stopped during start-up"), std::string::npos) << log;
  EXPECT_EQ(log.find("serving on DDS domain"), std::string::npos) << log;
}

TEST_F(GraspdTest, SigtermDuringAModelsFolderParseStopsAtOnce) {
  TempDir dir;
  std::filesystem::create_directories(dir.path() / "models");
  dir.Write("models/cube.stl", CubeStl(0.1));
  ExpectSigtermStopsStartUpParse(domain_, dir, {"--models", (dir.path() / "models").string()});
}

// A models folder's file names are anyone's: one that would forge a log line
// is skipped (before its parse) and shown escaped; the others load.
TEST_F(GraspdTest, AModelsFileWhoseNameForgesALogLineIsSkippedAndShownEscaped) {
  TempDir dir;
  std::filesystem::create_directories(dir.path() / "models");
  dir.Write("models/cube.stl", CubeStl(0.1));
  dir.Write("models/evil\ngraspd: forged.stl", CubeStl(0.1));
  const auto graspd = StartGraspd(domain_, {"--models", (dir.path() / "models").string()});
  Client client(OptionsFor(domain_));
  const std::vector<ObjectInfo> objects = WaitForObjects(client, {"cube"}, kStartTimeout);
  ASSERT_NE(Find(objects, "cube"), nullptr) << graspd->Log();
  // Start-up loads are done once it serves.
  std::string log = graspd->Log();
  for (const Clock::time_point start = Clock::now();
       log.find("serving on DDS domain") == std::string::npos && Clock::now() - start < kStartTimeout;
       log = graspd->Log()) {
    std::this_thread::sleep_for(milliseconds(20));
  }
  EXPECT_EQ(client.Objects(kCallTimeout).size(), 1u);
  EXPECT_NE(log.find("evil\\x0agraspd: forged.stl': name \"evil\\x0agraspd: forged\": control character U+000A"),
            std::string::npos)
      << log;
  EXPECT_EQ(log.find("\ngraspd: forged"), std::string::npos) << log;
}

// A broken file does not hide a good one of the same stem: the stem's files are
// tried in sorted order until one loads (mug.dae used to be taken for mug, fail,
// and leave no mug, with mug.stl named as skipped for it).
TEST_F(GraspdTest, AModelsStemWhoseFirstFileIsBrokenLoadsTheNext) {
  TempDir dir;
  std::filesystem::create_directories(dir.path() / "models");
  dir.Write("models/mug.dae", std::string("<COLLADA broken"));
  dir.Write("models/mug.stl", CubeStl(0.1));
  dir.Write("models/plate.obj", CubeStl(0.1));  // STL bytes: fails, with no other file
  const auto graspd = StartGraspd(domain_, {"--models", (dir.path() / "models").string()});
  Client client(OptionsFor(domain_));
  const std::vector<ObjectInfo> objects = WaitForObjects(client, {"mug"}, kStartTimeout);
  const ObjectInfo* mug = Find(objects, "mug");
  ASSERT_NE(mug, nullptr) << graspd->Log();
  EXPECT_EQ(std::filesystem::path(mug->report.source).filename(), "mug.stl") << mug->report.source;
  EXPECT_GT(mug->report.triangles, 0);
  std::string log = graspd->Log();
  for (const Clock::time_point start = Clock::now();
       log.find("serving on DDS domain") == std::string::npos && Clock::now() - start < kStartTimeout;
       log = graspd->Log()) {
    std::this_thread::sleep_for(milliseconds(20));
  }
  EXPECT_EQ(client.Objects(kCallTimeout).size(), 1u) << log;
  EXPECT_NE(log.find("mug.dae': "), std::string::npos) << log;
  EXPECT_NE(log.find("(trying the next file of stem 'mug')"), std::string::npos) << log;
  EXPECT_EQ(log.find("is loaded from 'mug.dae'"), std::string::npos) << log;
  EXPECT_NE(log.find("plate.obj': "), std::string::npos) << log;
  EXPECT_EQ(log.find("next file of stem 'plate'"), std::string::npos) << log;
}

// A mesh named by --object goes through the sandbox too (it used to be parsed
// in graspd, where a hanging file held start-up until a second signal).
TEST_F(GraspdTest, SigtermDuringAnObjectOptionParseStopsAtOnce) {
  TempDir dir;
  const std::filesystem::path cube = dir.Write("cube.stl", CubeStl(0.1));
  ExpectSigtermStopsStartUpParse(domain_, dir, {"--object", "cube=" + cube.string() + ":scale=mm"});
}

// With two workers the object lane has one: a load whose parse hangs holds it
// (up to the sandbox's 30 s). Unloads are answered on receipt, not queued behind it.
TEST_F(GraspdTest, AnUnloadDoesNotWaitBehindAHangingLoad) {
  TempDir dir;
  const auto graspd = WithStuckParser(dir, [&] { return StartWithDemoObjects({"--threads", "2"}); });
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  ObjectCall load;
  load.operation = ObjectCall::Operation::kLoadMesh;
  load.name = "cube";
  load.format_hint = "stl";
  load.mesh_bytes = CubeStl(0.1);
  std::future<ObjectReply> hanging =
      std::async(std::launch::async, [&client, &load] { return client.Object(load, kCallTimeout); });
  ASSERT_TRUE(WaitForStatus(client, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout));
  const Clock::time_point sent = Clock::now();
  const ObjectReply unloaded = client.Unload("sphere", kCallTimeout);
  EXPECT_EQ(unloaded.status, ReplyStatus::kOk) << unloaded.message;
  // Far below the parse's 30 s: the load is still hanging.
  EXPECT_LT(Clock::now() - sent, seconds(10));
  EXPECT_EQ(hanging.wait_for(milliseconds(0)), std::future_status::timeout);
  EXPECT_EQ(client.Unload("sphere", kCallTimeout).status, ReplyStatus::kUnknownObject);
  // Stopping kills the parse; the load is answered SHUTTING_DOWN.
  graspd->Signal(SIGTERM);
  ASSERT_EQ(hanging.wait_for(seconds(20)), std::future_status::ready);
  EXPECT_EQ(hanging.get().status, ReplyStatus::kShuttingDown);
  ASSERT_TRUE(graspd->WaitExit(seconds(20)).has_value());
}

// Plans filling every plan worker do not hold up a load: loads have a worker
// of their own.
TEST_F(GraspdTest, ALoadIsServedWhileLongPlansHoldEveryPlanWorker) {
  const auto graspd = StartWithoutSetCap({"--threads", "1"});
  Client client(OptionsFor(domain_));
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  const std::vector<ServiceInfo> services = client.Services(kStartTimeout);
  ASSERT_FALSE(services.empty());
  EXPECT_EQ(services[0].workers, 1);
  PlanCall endless = SmallCall("cylinder");
  endless.request.max_sets = services[0].limits.max_sets;
  endless.request.time_budget_ms = services[0].limits.max_time_budget_ms;  // 30 s by default
  endless.deadline_ms = services[0].limits.max_deadline_ms;
  ASSERT_GE(endless.request.time_budget_ms, 20000.0) << "the test needs a plan far longer than the load below";
  std::future<PlanReply> pending = client.PlanAsync(endless, kCallTimeout);
  ASSERT_TRUE(WaitForStatus(client, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout));
  ObjectCall load;
  load.operation = ObjectCall::Operation::kLoadPrimitive;
  load.name = "box";
  load.source = "box:x=0.1,y=0.2,z=0.3";
  const Clock::time_point sent = Clock::now();
  const ObjectReply loaded = client.Object(load, kCallTimeout);
  EXPECT_EQ(loaded.status, ReplyStatus::kOk) << loaded.message;
  EXPECT_LT(Clock::now() - sent, seconds(10));  // far below the plan's 20 s and more
  EXPECT_EQ(pending.wait_for(milliseconds(0)), std::future_status::timeout) << "the plan ended first";
  graspd->Signal(SIGTERM);
  ASSERT_EQ(pending.wait_for(seconds(20)), std::future_status::ready);
  EXPECT_EQ(pending.get().status, ReplyStatus::kShuttingDown);
  ASSERT_TRUE(graspd->WaitExit(seconds(20)).has_value());
}

TEST_F(GraspdTest, AStoppedClientDoesNotDelayTheRepliesOfOthers) {
  const auto graspd = StartWithoutSetCap();
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  // A client that never acknowledges: graspctl waiting on a long plan, stopped. Its
  // reply reader sees (and never acknowledges) every reply of the topic. The plan
  // runs for several status periods, so that the wait below sees it in flight (a
  // 3 s budget ended in 1.2 s, and a busy machine once hid it from every status).
  ChildProcess stuck({GraspctlPath(), "plan", "--domain", std::to_string(domain_), "--object", "cylinder",
                      "--mu", "0.5", "--candidates", "1000000000000", "--time-ms", "12000", "--timeout-ms", "60000"},
                     "stuck-graspctl");
  ASSERT_TRUE(WaitForStatus(client, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout));
  stuck.Signal(SIGSTOP);
  // Replies of 64 grasps (tens of kB each): a few of them unacknowledged used to
  // exceed the reply writer's history watermark and block every write until the
  // stopped client's lease (10 s) ran out.
  constexpr int kRequests = 12;
  constexpr milliseconds kPrompt = seconds(4);  // far below the 10 s lease, far above a plan
  milliseconds slowest{0};
  for (int i = 0; i < kRequests; ++i) {
    PlanCall call = SmallCall("cylinder", static_cast<std::uint64_t>(i + 1));
    call.request.top_k = 64;
    const Clock::time_point sent = Clock::now();
    const PlanReply reply = client.Plan(call, kCallTimeout);
    slowest = std::max(slowest, std::chrono::duration_cast<milliseconds>(Clock::now() - sent));
    ASSERT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  }
  EXPECT_LT(slowest, kPrompt) << "a stopped client delayed another client's replies";
  stuck.Signal(SIGCONT);
  const std::optional<int> exited = stuck.WaitExit(kCallTimeout);
  ASSERT_TRUE(exited.has_value());
  EXPECT_TRUE(WIFEXITED(*exited) && WEXITSTATUS(*exited) == 0) << stuck.Log();
  ExpectExactlyOneReplyEach(spy, client, kRequests);
}

TEST_F(GraspdTest, TwoServicesOnOneDomainAnswerEachRequestOnce) {
  const auto first = StartWithDemoObjects();
  const auto second = StartWithDemoObjects();
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  // Both statuses known: each request is addressed to one of them.
  std::vector<ServiceInfo> services;
  const Clock::time_point deadline = Clock::now() + kStartTimeout;
  while (services.size() < 2 && Clock::now() < deadline) services = client.Services(milliseconds(500));
  ASSERT_EQ(services.size(), 2u);
  ASSERT_NE(services[0].service_id, services[1].service_id);
  // Both services' reply writers must have matched the spy, or it could miss a duplicate.
  std::this_thread::sleep_for(milliseconds(500));
  constexpr int kRequests = 6;
  std::vector<std::future<PlanReply>> pending;
  for (int i = 0; i < kRequests; ++i) {
    pending.push_back(client.PlanAsync(SmallCall("sphere", static_cast<std::uint64_t>(i + 1)), kCallTimeout));
  }
  for (std::future<PlanReply>& f : pending) {
    const PlanReply reply = f.get();
    EXPECT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
  }
  std::this_thread::sleep_for(milliseconds(500));  // a second reply, if any, would arrive meanwhile
  ExpectExactlyOneReplyEach(spy, client, kRequests);
  // Every request was served once in all: the two services' counts add up.
  ASSERT_TRUE(WaitForStatus(client, [&](const ServiceInfo&) {
    std::uint64_t served = 0;
    for (const ServiceInfo& s : client.Services(milliseconds(200))) served += s.requests_served;
    return served == static_cast<std::uint64_t>(kRequests);
  }, seconds(5)));
}

TEST_F(GraspdTest, ServiceKilledDuringAPlanFailsTheCallSoonAndLaterCallsWork) {
  auto graspd = StartWithoutSetCap();
  Client client(OptionsFor(domain_));  // fails when the service is lost (the default)
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  const std::vector<ServiceInfo> services = client.Services(kStartTimeout);
  ASSERT_FALSE(services.empty());
  PlanCall endless = SmallCall("cylinder");
  endless.request.max_sets = services[0].limits.max_sets;
  endless.request.time_budget_ms = services[0].limits.max_time_budget_ms;
  endless.deadline_ms = services[0].limits.max_deadline_ms;
  std::future<PlanReply> pending = client.PlanAsync(endless, kCallTimeout);
  ASSERT_TRUE(WaitForStatus(client, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout));
  graspd->Signal(SIGKILL);
  ASSERT_TRUE(graspd->WaitExit(kStartTimeout).has_value());
  // The participant lease is 2 s (deploy's config); the call's timeout 60 s.
  constexpr milliseconds kSoon = seconds(15);
  ASSERT_EQ(pending.wait_for(kSoon), std::future_status::ready) << "the call waited on a dead service";
  try {
    pending.get();
    FAIL() << "a reply from a killed service";
  } catch (const ServiceLostError& e) {
    EXPECT_NE(std::string(e.what()).find("graspd "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(" lost"), std::string::npos) << e.what();
    // What decides how soon: the participant's lease, which the config sets.
    EXPECT_NE(std::string(e.what()).find("participant's lease ends: LeaseDuration"), std::string::npos) << e.what();
  }
  graspd = StartWithDemoObjects();  // back: new calls are served again
  const Id16 killed = services[0].service_id;
  ASSERT_TRUE(WaitForStatus(client, [&](const ServiceInfo& s) { return s.service_id != killed; }, kStartTimeout));
  const PlanReply reply = client.Plan(SmallCall("sphere"), kCallTimeout);
  EXPECT_EQ(reply.status, ReplyStatus::kOk) << reply.message;
}

// A graspd that hangs (stopped) during a plan fails the call within about the
// 2 s lease, every time. A trial's client saw 9.9 s in most runs with Cyclone's
// default participant lease (10 s), although the writers' liveliness lease is
// 2 s; deploy's configs now set the participant lease to 2 s too. (This test's
// timing did not hit that case on the development machine: it checks the bound.)
TEST_F(GraspdTest, AServiceHungDuringAPlanFailsTheCallWithinTheLease) {
  const auto graspd = StartWithDemoObjects();
  constexpr std::chrono::milliseconds kNoticed{6000};  // the 2 s lease, and room for a loaded machine
  for (int stop = 0; stop < 2; ++stop) {
    // A new client, as each graspctl run, whose service hangs soon after it
    // matched (before the service's first liveliness message for its writers).
    Client client(OptionsFor(domain_, seconds(5)));  // graspctl's retry interval
    ASSERT_TRUE(client.WaitForService(kStartTimeout));
    PlanCall slow = SmallCall("cylinder");
    slow.request.max_sets = 1000000;
    slow.request.time_budget_ms = 20000;  // far longer than the stop
    slow.deadline_ms = 30000;
    std::future<PlanReply> pending = client.PlanAsync(slow, seconds(60));
    std::this_thread::sleep_for(milliseconds(200));
    graspd->Signal(SIGSTOP);
    const auto stopped = std::chrono::steady_clock::now();
    const bool failed = pending.wait_for(3 * kNoticed) == std::future_status::ready;
    const auto noticed = std::chrono::duration_cast<milliseconds>(std::chrono::steady_clock::now() - stopped);
    graspd->Signal(SIGCONT);
    ASSERT_TRUE(failed) << "stop " << stop << ": the call still waits on a hung service";
    EXPECT_THROW(pending.get(), ServiceLostError) << "stop " << stop;
    EXPECT_LT(noticed, kNoticed) << "stop " << stop;
    const auto resumed = std::chrono::steady_clock::now();
    while (!client.ServiceAlive() && std::chrono::steady_clock::now() - resumed < kStartTimeout) {
      std::this_thread::sleep_for(milliseconds(20));
    }
    ASSERT_TRUE(client.ServiceAlive()) << "stop " << stop << ": not alive again after SIGCONT";
  }
}

TEST_F(GraspdTest, CatalogueLateJoinerSeesTheObjects) {
  const auto graspd = StartWithDemoObjects();
  {
    Client first(OptionsFor(domain_));
    ReplySpy spy(domain_);
    ASSERT_TRUE(first.WaitForService(kStartTimeout));
    ASSERT_TRUE(spy.WaitForService(kStartTimeout));
    const ObjectReply box = first.LoadPrimitive("box", "box:x=0.2,y=0.3,z=0.4", kCallTimeout);
    ASSERT_EQ(box.status, ReplyStatus::kOk) << box.message;
    EXPECT_EQ(box.object.report.kind, "box");
    EXPECT_EQ(box.object.object_id, ObjectIdOf(box.object.service_id, "box"));
    ExpectExactlyOneReplyEach(spy, first, 1);
  }  // the loading client is gone; the catalogue is the service's

  Client late(OptionsFor(domain_));
  ASSERT_TRUE(late.WaitForService(kStartTimeout));
  const std::vector<ObjectInfo> objects = late.Objects(kStartTimeout);
  EXPECT_EQ(Names(objects), (std::vector<std::string>{"box", "cylinder", "sphere"}));
  const ObjectInfo* cylinder = Find(objects, "cylinder");
  ASSERT_NE(cylinder, nullptr);
  EXPECT_EQ(cylinder->report.kind, "cylinder");
  EXPECT_EQ(cylinder->object_id, ObjectIdOf(cylinder->service_id, "cylinder"));
  const std::vector<ServiceInfo> services = late.Services(kStartTimeout);
  ASSERT_EQ(services.size(), 1u);
  EXPECT_EQ(cylinder->service_id, services[0].service_id);
  EXPECT_TRUE(cylinder->report.bbox_max_O.isApprox(Eigen::Vector3d(0.3, 0.3, 0.5), 1e-12));
  EXPECT_GT(cylinder->sample_count, 0);
  const ObjectInfo* box = Find(objects, "box");
  ASSERT_NE(box, nullptr);
  EXPECT_NEAR(box->report.area, 2 * (0.2 * 0.3 + 0.3 * 0.4 + 0.2 * 0.4), 1e-12);
  EXPECT_EQ(services[0].objects, 3);
  EXPECT_FALSE(services[0].shutting_down);

  ASSERT_EQ(late.Unload("box", kCallTimeout).status, ReplyStatus::kOk);
  Client later(OptionsFor(domain_));
  ASSERT_TRUE(later.WaitForService(kStartTimeout));
  EXPECT_EQ(Names(later.Objects(kStartTimeout)), (std::vector<std::string>{"cylinder", "sphere"}));
}

// A binary STL of the cube [0, size]^3 with each face cut into k x k squares
// (12 k^2 triangles, 50 bytes each), wound outward and watertight.
std::string GridCubeStl(double size, int k) {
  struct Face {
    Eigen::Vector3d origin, u, v;  // u x v points out
  };
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY(), z = Eigen::Vector3d::UnitZ();
  const Face faces[6] = {{Eigen::Vector3d::Zero(), y, x}, {size * z, x, y},       {Eigen::Vector3d::Zero(), x, z},
                         {size * y, z, x},               {Eigen::Vector3d::Zero(), z, y}, {size * x, y, z}};
  std::string stl(80, ' ');
  const std::uint32_t count = 12u * static_cast<std::uint32_t>(k * k);
  stl.append(reinterpret_cast<const char*>(&count), 4);
  const auto put = [&stl](const Eigen::Vector3d& p) {
    for (int a = 0; a < 3; ++a) {
      const float f = static_cast<float>(p[a]);
      stl.append(reinterpret_cast<const char*>(&f), 4);
    }
  };
  for (const Face& f : faces) {
    const auto at = [&](int i, int j) -> Eigen::Vector3d {
      return f.origin + (size * i / k) * f.u + (size * j / k) * f.v;
    };
    for (int i = 0; i < k; ++i) {
      for (int j = 0; j < k; ++j) {
        for (const std::array<Eigen::Vector3d, 3>& t :
             {std::array<Eigen::Vector3d, 3>{at(i, j), at(i + 1, j), at(i + 1, j + 1)},
              std::array<Eigen::Vector3d, 3>{at(i, j), at(i + 1, j + 1), at(i, j + 1)}}) {
          put(f.u.cross(f.v));
          for (const Eigen::Vector3d& p : t) put(p);
          stl.append(2, '\0');
        }
      }
    }
  }
  return stl;
}

// Resident memory of `pid`, kB (0 if unreadable).
long ResidentKb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
  }
  return 0;
}

// graspd keeps freed memory for its plans' sake, and the buffers of mesh uploads
// used to stay with it: 404 MB resident after three 16 MiB uploads had been
// unloaded, against 12 MB at start. Unloading now gives memory back.
TEST_F(GraspdTest, UnloadingUploadsGivesTheirMemoryBack) {
  const auto graspd = StartWithDemoObjects();
  Client client(OptionsFor(domain_));
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ObjectCall upload;
  upload.operation = ObjectCall::Operation::kLoadMesh;
  upload.format_hint = "stl";
  upload.mesh_bytes = GridCubeStl(0.1, 90);  // 97,200 triangles, 4.9 MB
  upload.sample_count = 1000;
  for (const char* name : {"big1", "big2"}) {
    upload.name = name;
    const ObjectReply loaded = client.Object(upload, kCallTimeout);
    ASSERT_EQ(loaded.status, ReplyStatus::kOk) << loaded.message;
    EXPECT_TRUE(loaded.object.report.watertight);
  }
  const long loaded_kb = ResidentKb(graspd->pid());
  for (const char* name : {"big1", "big2"}) ASSERT_EQ(client.Unload(name, kCallTimeout).status, ReplyStatus::kOk);
  ASSERT_GT(loaded_kb, 0);
  // Two models of ~100k triangles and the uploads' buffers, against what is left:
  // without giving memory back the two were equal. (Memory goes back at
  // graspd's next status after the unload, within a second: waited for, not timed.)
  long unloaded_kb = ResidentKb(graspd->pid());
  for (const Clock::time_point start = Clock::now();
       unloaded_kb >= loaded_kb * 3 / 4 && Clock::now() - start < kCallTimeout; unloaded_kb = ResidentKb(graspd->pid())) {
    std::this_thread::sleep_for(milliseconds(20));
  }
  EXPECT_LT(unloaded_kb, loaded_kb * 3 / 4) << "loaded " << loaded_kb << " kB, unloaded " << unloaded_kb << " kB";
}

TEST_F(GraspdTest, LoadAndUnloadRoundTripAndPathsOutsideTheRootAreRefused) {
  TempDir root, outside;
  root.Write("cube.stl", CubeStl(0.1));
  const std::filesystem::path outside_file = outside.Write("outside.stl", CubeStl(0.1));
  std::filesystem::create_symlink(outside_file, root.path() / "link.stl");
  const TempDir config_dir;
  const std::filesystem::path config = config_dir.Write(
      "graspd.json", "{\"model_root\": \"" + root.path().string() +
                         "\", \"objects\": [{\"name\": \"start\", \"spec\": \"cube.stl\"}]}");
  const auto graspd = StartGraspd(domain_, {"--config", config.string()});
  Client client(OptionsFor(domain_));
  ReplySpy spy(domain_);
  ASSERT_TRUE(client.WaitForService(kStartTimeout));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  std::size_t sent = 0;
  // A mesh of the start-up config is reported as one loaded on request would be:
  // by its path relative to the model root.
  const std::vector<ObjectInfo> at_start = client.Objects(kStartTimeout);
  ASSERT_EQ(at_start.size(), 1u);
  EXPECT_EQ(at_start[0].report.source, "cube.stl");

  ObjectCall file;
  file.operation = ObjectCall::Operation::kLoadFile;
  file.name = "cube";
  file.source = "cube.stl";
  const ObjectReply loaded = client.Object(file, kCallTimeout);
  ++sent;
  ASSERT_EQ(loaded.status, ReplyStatus::kOk) << loaded.message;
  EXPECT_EQ(loaded.object.report.kind, "mesh");
  EXPECT_EQ(loaded.object.report.source, "cube.stl");
  EXPECT_EQ(loaded.object.report.triangles, 12);
  EXPECT_TRUE(loaded.object.report.watertight);
  EXPECT_NEAR(loaded.object.report.volume, 1e-3, 1e-3 * kStlVolumeRelTol);

  const PlanReply planned = client.Plan(SmallCall("cube"), kCallTimeout);
  ++sent;
  EXPECT_EQ(planned.status, ReplyStatus::kOk) << planned.message;
  EXPECT_FALSE(planned.result.grasps.empty());

  for (const std::string& bad : {std::string("../") + outside.path().filename().string() + "/outside.stl",
                                 outside_file.string(), std::string("link.stl"), std::string("missing.stl")}) {
    SCOPED_TRACE(bad);
    ObjectCall escape = file;
    escape.name = "escape";
    escape.source = bad;
    const ObjectReply refused = client.Object(escape, kCallTimeout);
    ++sent;
    EXPECT_EQ(refused.status, ReplyStatus::kBadRequest) << refused.message;
    EXPECT_NE(refused.message.find(bad), std::string::npos) << refused.message;
  }

  ObjectCall inline_mesh;
  inline_mesh.operation = ObjectCall::Operation::kLoadMesh;
  inline_mesh.name = "uploaded";
  inline_mesh.format_hint = "stl";
  inline_mesh.mesh_bytes = CubeStl(0.2);
  const ObjectReply uploaded = client.Object(inline_mesh, kCallTimeout);
  ++sent;
  ASSERT_EQ(uploaded.status, ReplyStatus::kOk) << uploaded.message;
  EXPECT_EQ(uploaded.object.report.triangles, 12);
  EXPECT_NEAR(uploaded.object.report.volume, 8e-3, 8e-3 * kStlVolumeRelTol);

  EXPECT_EQ(Names(client.Objects(kStartTimeout)), (std::vector<std::string>{"cube", "start", "uploaded"}));
  const ObjectReply unloaded = client.Unload("cube", kCallTimeout);
  ++sent;
  EXPECT_EQ(unloaded.status, ReplyStatus::kOk) << unloaded.message;
  const PlanReply gone = client.Plan(SmallCall("cube"), kCallTimeout);
  ++sent;
  EXPECT_EQ(gone.status, ReplyStatus::kUnknownObject) << gone.message;
  const ObjectReply again = client.Unload("cube", kCallTimeout);
  ++sent;
  EXPECT_EQ(again.status, ReplyStatus::kUnknownObject) << again.message;
  // The dispose reaches this client's catalogue reader shortly after the reply.
  std::vector<std::string> names;
  for (int i = 0; i < 100; ++i) {
    names = Names(client.Objects(milliseconds(500)));
    if (names.size() == 2) break;
    std::this_thread::sleep_for(milliseconds(50));
  }
  EXPECT_EQ(names, (std::vector<std::string>{"start", "uploaded"}));
  ExpectExactlyOneReplyEach(spy, client, sent);
}

}  // namespace
}  // namespace grasp::testing
