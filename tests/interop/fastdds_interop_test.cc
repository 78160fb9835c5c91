// graspd (Cyclone DDS) serving a client of another vendor: fastdds_client, built on
// eProsima Fast DDS 2.9 with Fast DDS-Gen's types for idl/graspd.idl, runs as a
// child process on a private domain and prints what it receives as JSON lines.
// Each test checks what the Fast DDS side decoded against an independent
// reference (the core's exact test, a Cyclone client of the same service, the
// catalogue's documented key) and that every request got exactly one reply, seen
// both by the Fast DDS reader and on the wire (a ReplySpy).
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "grasp/client.h"
#include "grasp/force_closure.h"
#include "grasp/object_model.h"
#include "grasp/planner.h"
#include "harness.h"

namespace grasp::testing {
namespace {

using Json = nlohmann::json;
using std::chrono::milliseconds;
using std::chrono::seconds;

// Generous limits: they bound hangs on a loaded machine and are not timing assertions.
constexpr milliseconds kStartTimeout = seconds(30);
constexpr milliseconds kCallTimeout = seconds(60);
constexpr milliseconds kSpyTimeout = seconds(10);
constexpr milliseconds kClientRunLimit = seconds(120);
constexpr int kClientStepTimeoutMs = 30000;
// Far beyond any test's duration: the Cyclone reference client never retries.
constexpr milliseconds kNoRetry = seconds(600);
// After its last step the Fast DDS client keeps reading this long, so that a
// duplicate reply would be seen.
constexpr const char* kLinger = "linger ms=1500";

constexpr double kSurfaceTol = 1e-9;   // m, a contact's distance to the analytic surface
constexpr double kFrameTol = 1e-12;    // p_PC = X_PO p_OC, n_P = R_PO n_O
constexpr double kEpsilonRelTol = 1e-6;

// Environment that would point Fast DDS at XML profiles or a discovery server
// elsewhere; the child inherits this process's environment.
constexpr const char* kFastDdsEnvironment[] = {"FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                                               "ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT",
                                               "FASTDDS_ENVIRONMENT_FILE"};

/// The catalogue key as documented in idl/graspd.idl, computed here from scratch:
/// 128-bit FNV-1a of the UTF-8 name, most significant octet first, as hex.
// The catalogue's object id: FNV-1a over the service id's octets, then the name.
std::string Fnv1a128Hex(const Id16& service, const std::string& name) {
  __extension__ typedef unsigned __int128 U128;  // GCC and Clang have it; -Wpedantic knows it not
  const U128 kOffset = (static_cast<U128>(0x6c62272e07bb0142ULL) << 64) | 0x62b821756295c58dULL;
  const U128 kPrime = (static_cast<U128>(1) << 88) | 0x13bULL;
  U128 h = kOffset;
  for (const unsigned char c : service) {
    h ^= c;
    h *= kPrime;
  }
  for (const unsigned char c : name) {
    h ^= c;
    h *= kPrime;
  }
  std::ostringstream hex;
  for (int shift = 120; shift >= 0; shift -= 8) {
    static const char* kDigits = "0123456789abcdef";
    const unsigned byte = static_cast<unsigned>((h >> shift) & 0xff);
    hex << kDigits[byte >> 4] << kDigits[byte & 15];
  }
  return hex.str();
}

Id16 FromHex(const std::string& hex) {
  Id16 id{};
  if (hex.size() != 32) throw std::invalid_argument("id '" + hex + "' is not 32 hex digits");
  for (int i = 0; i < 16; ++i) id[i] = static_cast<std::uint8_t>(std::stoi(hex.substr(2 * i, 2), nullptr, 16));
  return id;
}

Eigen::Vector3d Vec(const Json& v) { return Eigen::Vector3d(v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>()); }

/// What one run of fastdds_client printed.
struct FastDdsRun {
  int exit_code{-1};
  std::vector<Json> events;
  std::string log;

  std::vector<Json> Of(const std::string& event) const {
    std::vector<Json> out;
    for (const Json& e : events) {
      if (e.value("event", "") == event) out.push_back(e);
    }
    return out;
  }
  std::vector<Json> Replies(const std::string& event, std::uint64_t request_id) const {
    std::vector<Json> out;
    for (const Json& e : Of(event)) {
      if (e.at("request_id").get<std::uint64_t>() == request_id) out.push_back(e);
    }
    return out;
  }
  std::optional<Json> Catalogue(const std::string& name) const {
    for (const Json& e : Of("catalogue")) {
      if (e.at("name") == name) return e;
    }
    return std::nullopt;
  }
  std::string ClientId() const {
    const std::vector<Json> p = Of("participant");
    return p.empty() ? "" : p.front().at("client_id").get<std::string>();
  }
};

/// Runs fastdds_client on `domain` with `steps` and waits for it to exit.
FastDdsRun RunFastDdsClient(int domain, const std::vector<std::string>& steps) {
  std::vector<std::string> argv{FASTDDS_CLIENT_BIN, "--domain", std::to_string(domain), "--timeout-ms",
                                std::to_string(kClientStepTimeoutMs)};
  argv.insert(argv.end(), steps.begin(), steps.end());
  ChildProcess child(argv, "fastdds_client");
  FastDdsRun run;
  const std::optional<int> status = child.WaitExit(kClientRunLimit);
  if (status && WIFEXITED(*status)) run.exit_code = WEXITSTATUS(*status);
  run.log = child.Log();
  // stdout and stderr share the log; only JSON lines are events.
  std::istringstream lines(run.log);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line.front() != '{') continue;
    run.events.push_back(Json::parse(line));
  }
  return run;
}

ClientOptions OptionsFor(int domain) {
  ClientOptions options;
  options.domain_id = domain;
  options.retry_interval = kNoRetry;
  return options;
}

class FastDdsInteropTest : public ::testing::Test {
 protected:
  void SetUp() override {
    UseProjectDdsConfig();
    for (const char* name : kFastDdsEnvironment) unsetenv(name);
    domain_ = ClaimTestDomain();
  }

  std::unique_ptr<ChildProcess> StartWithDemoObjects() {
    return StartGraspd(domain_, {"--object", std::string("cylinder=") + kCylinderSpec, "--object",
                                 std::string("sphere=") + kSphereSpec});
  }

  /// Every request id in `ids` has exactly one `event` reply in the Fast DDS
  /// client's output and exactly one on the wire, with `statuses` (in id order).
  void ExpectExactlyOneReplyEach(const FastDdsRun& run, ReplySpy& spy, const std::string& event,
                                 const std::map<std::uint64_t, ReplyStatus>& expected) {
    const std::string client_hex = run.ClientId();
    ASSERT_EQ(client_hex.size(), 32u) << run.log;
    const Id16 client = FromHex(client_hex);
    std::size_t expected_total = 0;
    for (const auto& [id, status] : expected) {
      EXPECT_EQ(run.Replies(event, id).size(), 1u) << event << " " << id << " as seen by the Fast DDS reader";
      ++expected_total;
    }
    EXPECT_EQ(run.Of(event).size(), expected_total) << "Fast DDS replies in all";
    spy.WaitForReplies(client, expected_total, kSpyTimeout);
    const auto on_wire = spy.RepliesTo(client);
    EXPECT_EQ(on_wire.size(), expected.size());
    for (const auto& [id, status] : expected) {
      const auto it = on_wire.find(id);
      ASSERT_NE(it, on_wire.end()) << "no reply to " << id << " on the wire";
      ASSERT_EQ(it->second.size(), 1u) << "replies to " << id << " on the wire";
      EXPECT_EQ(it->second.front(), status) << "request " << id;
    }
  }

  int domain_{0};
};

TEST_F(FastDdsInteropTest, CatalogueAndStatusReachAFastDdsReaderIntact) {
  const auto graspd = StartWithDemoObjects();
  Client cyclone(OptionsFor(domain_));
  ASSERT_TRUE(cyclone.WaitForService(kStartTimeout));
  // The Fast DDS client joins late: transient-local durability must deliver
  // what graspd published before it existed.
  // graspd may publish its start-up objects after the client has matched.
  const std::vector<ObjectInfo> reference = WaitForObjects(cyclone, {"cylinder", "sphere"}, kStartTimeout);
  ASSERT_EQ(reference.size(), 2u);

  const FastDdsRun run = RunFastDdsClient(domain_, {"catalogue name=cylinder", "catalogue name=sphere", "status"});
  ASSERT_EQ(run.exit_code, 0) << run.log;

  for (const ObjectInfo& ref : reference) {
    SCOPED_TRACE(ref.report.name);
    const std::optional<Json> got = run.Catalogue(ref.report.name);
    ASSERT_TRUE(got.has_value()) << run.log;
    // The key arrives intact and, being 16 octets, is its own key hash.
    EXPECT_EQ(FromHex(got->at("service_id").get<std::string>()), ref.service_id);
    EXPECT_EQ(got->at("object_id"), Fnv1a128Hex(ref.service_id, ref.report.name));
    EXPECT_EQ(got->at("instance_handle"), got->at("object_id"));
    EXPECT_EQ(got->at("source"), ref.report.source);
    EXPECT_EQ(got->at("kind"), ref.report.kind);
    EXPECT_EQ(got->at("centroid_kind"), ref.report.centroid_kind);
    EXPECT_EQ(got->at("watertight"), ref.report.watertight);
    EXPECT_EQ(got->at("triangles"), ref.report.triangles);
    EXPECT_EQ(got->at("sample_count"), ref.sample_count);
    EXPECT_EQ(got->at("revision"), ref.revision);  // after the warnings sequence
    EXPECT_GT(ref.revision, 0u);
    // Bit-identical doubles: the XCDR1 layout (8-octet alignment) is the same.
    EXPECT_EQ(got->at("area").get<double>(), ref.report.area);
    EXPECT_EQ(got->at("volume").get<double>(), ref.report.volume);
    EXPECT_EQ(got->at("characteristic_length").get<double>(), ref.report.characteristic_length);
    EXPECT_EQ(Vec(got->at("bbox_max_O")), ref.report.bbox_max_O);
    EXPECT_EQ(Vec(got->at("p_OCentroid")), ref.report.p_OCentroid);
  }
  const std::optional<Json> cylinder = run.Catalogue("cylinder");
  ASSERT_TRUE(cylinder.has_value());
  EXPECT_DOUBLE_EQ(cylinder->at("volume").get<double>(), M_PI * 0.3 * 0.3 * 1.0);  // the spec's radius, height

  const std::vector<Json> statuses = run.Of("status");
  ASSERT_FALSE(statuses.empty()) << run.log;
  const Json& status = statuses.back();
  EXPECT_EQ(status.at("state"), "RUNNING");
  EXPECT_EQ(status.at("objects"), 2);
  EXPECT_EQ(status.at("lease_ms").get<double>(), 2000.0);
  EXPECT_EQ(status.at("max_top_k"), 64);
  // The service id is a participant GUID: its entity id is 0x000001c1.
  EXPECT_EQ(status.at("service_id").get<std::string>().substr(24), "000001c1");
}

/// One plan request, as a fastdds_client step and as the equivalent PlanCall.
struct PlanCase {
  std::uint64_t id;
  int fingers;
  int top_k;
  std::int64_t sets;
  std::uint64_t seed;
  Eigen::Isometry3d X_PO;

  std::string Step() const {
    const Eigen::Quaterniond q_PO(X_PO.linear());
    std::ostringstream step;
    step.precision(17);
    step << "plan id=" << id << " object=cylinder mu=0.5 sets=" << sets << " top_k=" << top_k << " seed=" << seed
         << " fingers=" << fingers << " tx=" << X_PO.translation().x() << " ty=" << X_PO.translation().y()
         << " tz=" << X_PO.translation().z() << " qw=" << q_PO.w() << " qx=" << q_PO.x() << " qy=" << q_PO.y()
         << " qz=" << q_PO.z();
    return step.str();
  }
  PlanCall Call() const {
    PlanCall call;
    call.object = "cylinder";
    call.request.fingers = MakeUnconstrainedFingers(fingers);
    call.request.mu = 0.5;
    call.request.max_sets = sets;
    call.request.top_k = top_k;
    call.request.seed = seed;
    // As the service decodes the pose: from the quaternion sent.
    call.request.X_PO = Eigen::Isometry3d::Identity();
    call.request.X_PO.linear() = Eigen::Quaterniond(X_PO.linear()).toRotationMatrix();
    call.request.X_PO.translation() = X_PO.translation();
    return call;
  }
};

/// Checks the Fast DDS client's decoding of `reply` against `reference`, the same
/// request planned for a Cyclone client (same seed, same grasps, to the bit), and
/// every grasp against the core's exact test.
void ExpectSameGraspsPassingTheExactTest(const Json& reply, const PlanReply& reference, const PlanCall& call,
                                         const Json& object_info) {
  ASSERT_EQ(reply.at("status"), "OK") << reply.at("message");
  EXPECT_EQ(reply.at("message"), "");
  EXPECT_EQ(reply.at("stats").at("sets"), call.request.max_sets);
  // The flags between the counts and the times, where an alignment mismatch would show.
  EXPECT_EQ(reply.at("stats").at("exhaustive"), reference.result.stats.exhaustive);
  EXPECT_EQ(reply.at("stats").at("distinct_sets"), reference.result.stats.distinct_sets);
  EXPECT_EQ(reply.at("stats").at("search_cut"), reference.result.stats.search_cut);
  EXPECT_EQ(reply.at("stats").at("limit_cut"), reference.result.stats.limit_cut);
  // The planned object, after the grasps and stats: the catalogue entry's.
  const Json& planned = reply.at("planned_object");
  EXPECT_EQ(planned.at("revision"), object_info.at("revision"));
  EXPECT_EQ(Vec(planned.at("p_OCentroid")), Vec(object_info.at("p_OCentroid")));
  EXPECT_EQ(planned.at("characteristic_length").get<double>(), object_info.at("characteristic_length").get<double>());
  EXPECT_EQ(planned.at("revision"), reference.object.revision);
  const double total_ms = reply.at("stats").at("total_ms").get<double>();
  EXPECT_GT(total_ms, 0.0);
  EXPECT_LT(total_ms, 60000.0);
  const Json& grasps = reply.at("grasps");
  ASSERT_FALSE(grasps.empty());
  EXPECT_LE(grasps.size(), static_cast<std::size_t>(call.request.top_k));
  ASSERT_EQ(reference.status, ReplyStatus::kOk) << reference.message;
  ASSERT_EQ(grasps.size(), reference.result.grasps.size());

  const Eigen::Vector3d p_OCentroid = Vec(object_info.at("p_OCentroid"));
  const std::shared_ptr<const ObjectModel> local = ObjectModel::FromSpec(kCylinderSpec);
  ForceClosureOptions fc;
  fc.characteristic_length = object_info.at("characteristic_length").get<double>();
  ForceClosureSolver solver(fc);
  const std::size_t fingers = call.request.fingers.size();
  for (std::size_t g = 0; g < grasps.size(); ++g) {
    const Json& grasp = grasps[g];
    const PlannedGrasp& ref = reference.result.grasps[g];
    SCOPED_TRACE("grasp rank " + std::to_string(g + 1));
    EXPECT_EQ(grasp.at("rank"), static_cast<int>(g) + 1);
    EXPECT_EQ(grasp.at("set_index"), ref.set);
    EXPECT_EQ(grasp.at("epsilon").get<double>(), ref.epsilon);
    EXPECT_EQ(grasp.at("geometric"), ref.geometric);
    ASSERT_EQ(grasp.at("contacts").size(), fingers);
    std::vector<Contact> contacts;
    for (std::size_t c = 0; c < fingers; ++c) {
      const Json& k = grasp.at("contacts")[c];
      const Eigen::Vector3d p_OC = Vec(k.at("p_OC")), n_O = Vec(k.at("n_O"));
      EXPECT_EQ(k.at("finger"), call.request.fingers[c].finger);
      EXPECT_EQ(p_OC, ref.contacts[c].p_OC);
      EXPECT_EQ(n_O, ref.contacts[c].n_O);
      EXPECT_EQ(Vec(k.at("p_PC")), ref.contacts[c].p_PC);
      EXPECT_EQ(k.at("sample"), ref.contacts[c].sample);
      EXPECT_NEAR(local->CalcDistanceToSurface(p_OC), 0.0, kSurfaceTol);
      EXPECT_TRUE((call.request.X_PO * p_OC).isApprox(Vec(k.at("p_PC")), kFrameTol));
      EXPECT_TRUE((call.request.X_PO.linear() * n_O).isApprox(Vec(k.at("n_P")), kFrameTol));
      // Torques about the centroid, as the planner takes them.
      contacts.push_back(MakeContact(p_OC - p_OCentroid, n_O, call.request.mu));
    }
    const Grasp exact(contacts);
    EXPECT_TRUE(solver.CalcForceClosure(exact));
    const double epsilon = grasp.at("epsilon").get<double>();
    EXPECT_GT(epsilon, 0.0);
    EXPECT_NEAR(epsilon, solver.CalcEpsilon(exact), kEpsilonRelTol * std::max(1.0, epsilon));
    if (g > 0) {
      EXPECT_LE(epsilon, grasps[g - 1].at("epsilon").get<double>());
    }
  }
}

TEST_F(FastDdsInteropTest, PlanRequestsFromFastDdsGetOneOkReplyEachWhoseGraspsPassTheExactTest) {
  const auto graspd = StartWithDemoObjects();
  ReplySpy spy(domain_);
  Client cyclone(OptionsFor(domain_));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  ASSERT_TRUE(cyclone.WaitForService(kStartTimeout));

  // Four fingers and a pose other than identity, so that the planning-frame
  // fields are checked too; and five fingers with the most grasps a reply holds
  // (MAX_GRASPS), a reply of tens of kB that travels in fragments.
  Eigen::Isometry3d X_PO = Eigen::Isometry3d::Identity();
  X_PO.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  X_PO.translation() = Eigen::Vector3d(0.1, -0.2, 0.3);
  const std::vector<PlanCase> cases{{7, 4, 5, 1000, 3, X_PO}, {8, 5, 64, 5000, 1, Eigen::Isometry3d::Identity()}};
  std::vector<std::string> steps{"catalogue name=cylinder"};
  for (const PlanCase& c : cases) steps.push_back(c.Step());
  steps.push_back(kLinger);
  const FastDdsRun run = RunFastDdsClient(domain_, steps);
  ASSERT_EQ(run.exit_code, 0) << run.log;
  ExpectExactlyOneReplyEach(run, spy, "plan_reply", {{7, ReplyStatus::kOk}, {8, ReplyStatus::kOk}});
  const std::optional<Json> info = run.Catalogue("cylinder");
  ASSERT_TRUE(info.has_value());

  for (const PlanCase& c : cases) {
    SCOPED_TRACE("request " + std::to_string(c.id));
    const std::vector<Json> replies = run.Replies("plan_reply", c.id);
    ASSERT_EQ(replies.size(), 1u);
    EXPECT_EQ(replies.front().at("client_id"), run.ClientId());
    if (c.top_k == 64) {
      // About 640 octets per five-finger grasp: 32 grasps exceed one RTPS
      // message (Cyclone's 14720 octets), so the reply came in fragments.
      EXPECT_GE(replies.front().at("grasps").size(), 32u);
    }
    const PlanCall call = c.Call();
    ExpectSameGraspsPassingTheExactTest(replies.front(), cyclone.Plan(call, kCallTimeout), call, *info);
  }
}

TEST_F(FastDdsInteropTest, BadRequestsFromFastDdsGetTheirStatusAndAMessageNamingTheField) {
  const auto graspd = StartWithDemoObjects();
  ReplySpy spy(domain_);
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  const FastDdsRun run = RunFastDdsClient(
      domain_, {"catalogue name=cylinder", "plan id=1 object=cylinder mu=-1", "plan id=2 object=no_such_object",
                "plan id=3 object=cylinder top_k=0", "plan id=4 object=cylinder fingers=1",
                "plan id=5 object=cylinder qw=2", "plan id=6 object=sphere sets=200", kLinger});
  ASSERT_EQ(run.exit_code, 0) << run.log;
  ExpectExactlyOneReplyEach(run, spy, "plan_reply",
                            {{1, ReplyStatus::kBadRequest},
                             {2, ReplyStatus::kUnknownObject},
                             {3, ReplyStatus::kBadRequest},
                             {4, ReplyStatus::kBadRequest},
                             {5, ReplyStatus::kBadRequest},
                             {6, ReplyStatus::kOk}});
  const std::map<std::uint64_t, std::pair<std::string, std::vector<std::string>>> expected{
      {1, {"BAD_REQUEST", {"mu", "-1"}}},
      {2, {"UNKNOWN_OBJECT", {"no_such_object"}}},
      {3, {"BAD_REQUEST", {"top_k"}}},
      {4, {"BAD_REQUEST", {"finger"}}},
      {5, {"BAD_REQUEST", {"quaternion", "X_PO"}}},
      {6, {"OK", {}}}};
  for (const auto& [id, what] : expected) {
    const std::vector<Json> replies = run.Replies("plan_reply", id);
    ASSERT_EQ(replies.size(), 1u) << id;
    const Json& reply = replies.front();
    SCOPED_TRACE("request " + std::to_string(id) + ": " + reply.at("message").get<std::string>());
    EXPECT_EQ(reply.at("status"), what.first);
    for (const std::string& word : what.second) {
      EXPECT_NE(reply.at("message").get<std::string>().find(word), std::string::npos) << word;
    }
    if (what.first != "OK") {
      EXPECT_TRUE(reply.at("grasps").empty());
    } else {
      EXPECT_FALSE(reply.at("grasps").empty());  // the service kept serving
    }
  }
}

// Fast DDS-Gen maps the IDL's bounded sequences to unbounded vectors, so a Fast DDS
// writer can send six fingers where the IDL allows five. Cyclone 0.10.2 refuses
// such a sample when it deserializes it ("deserialization ... failed"), before
// graspd sees it, so today no reply comes; should graspd ever answer it, the
// answer must be BAD_REQUEST naming the fingers. Either way the service goes on
// serving, with exactly one reply to the next request.
TEST_F(FastDdsInteropTest, RequestBeyondAnIdlBoundIsRefusedAndTheServiceGoesOn) {
  const auto graspd = StartWithDemoObjects();
  ReplySpy spy(domain_);
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  const FastDdsRun run =
      RunFastDdsClient(domain_, {"catalogue name=cylinder", "plan id=1 object=cylinder fingers=6 wait=0",
                                 "plan id=2 object=cylinder sets=200", kLinger});
  ASSERT_EQ(run.exit_code, 0) << run.log;
  const std::vector<Json> over_bound = run.Replies("plan_reply", 1);
  ASSERT_LE(over_bound.size(), 1u);
  if (!over_bound.empty()) {
    EXPECT_EQ(over_bound.front().at("status"), "BAD_REQUEST");
    EXPECT_NE(over_bound.front().at("message").get<std::string>().find("finger"), std::string::npos);
  }
  const std::vector<Json> next = run.Replies("plan_reply", 2);
  ASSERT_EQ(next.size(), 1u) << run.log;
  EXPECT_EQ(next.front().at("status"), "OK") << next.front().at("message");
  spy.WaitForReplies(FromHex(run.ClientId()), 1 + over_bound.size(), kSpyTimeout);
  const auto on_wire = spy.RepliesTo(FromHex(run.ClientId()));
  ASSERT_EQ(on_wire.count(2), 1u);
  EXPECT_EQ(on_wire.at(2).size(), 1u);
  EXPECT_EQ(on_wire.count(1), over_bound.size());
}

TEST_F(FastDdsInteropTest, LoadAndUnloadFromFastDdsAndTheDisposeReachesItsCatalogueReader) {
  const auto graspd = StartWithDemoObjects();
  ReplySpy spy(domain_);
  Client cyclone(OptionsFor(domain_));
  ASSERT_TRUE(spy.WaitForService(kStartTimeout));
  ASSERT_TRUE(cyclone.WaitForService(kStartTimeout));
  // Two objects loaded, the FIRST one unloaded: a reader that resolved a dispose
  // to the wrong instance (as Fast DDS does without key hashes) would report the
  // second one gone.
  const FastDdsRun run = RunFastDdsClient(
      domain_, {"catalogue name=cylinder", "load id=1 name=ball_a spec=sphere:radius=0.04",
                "load id=2 name=ball_b spec=sphere:radius=0.05", "catalogue name=ball_a", "catalogue name=ball_b",
                "unload id=3 name=ball_a", "gone name=ball_a", kLinger});
  ASSERT_EQ(run.exit_code, 0) << run.log;
  ExpectExactlyOneReplyEach(run, spy, "object_reply",
                            {{1, ReplyStatus::kOk}, {2, ReplyStatus::kOk}, {3, ReplyStatus::kOk}});
  for (const std::uint64_t id : {1, 2, 3}) {
    const std::vector<Json> replies = run.Replies("object_reply", id);
    ASSERT_EQ(replies.size(), 1u);
    EXPECT_EQ(replies.front().at("status"), "OK") << replies.front().at("message");
  }
  const Json loaded = run.Replies("object_reply", 1).front().at("object");
  EXPECT_EQ(loaded.at("name"), "ball_a");
  const std::vector<ServiceInfo> services = cyclone.Services(kStartTimeout);
  ASSERT_EQ(services.size(), 1u);
  EXPECT_EQ(FromHex(loaded.at("service_id").get<std::string>()), services[0].service_id);
  EXPECT_EQ(loaded.at("object_id"), Fnv1a128Hex(services[0].service_id, "ball_a"));
  EXPECT_DOUBLE_EQ(loaded.at("volume").get<double>(), 4.0 / 3.0 * M_PI * 0.04 * 0.04 * 0.04);
  EXPECT_EQ(run.Replies("object_reply", 3).front().at("object").at("object_id"),
            Fnv1a128Hex(services[0].service_id, "ball_a"));

  const std::vector<Json> disposes = run.Of("catalogue_dispose");
  ASSERT_EQ(disposes.size(), 1u) << run.log;
  EXPECT_EQ(disposes.front().at("instance_handle"), Fnv1a128Hex(services[0].service_id, "ball_a"));
  EXPECT_EQ(disposes.front().at("name"), "ball_a");
  EXPECT_EQ(disposes.front().at("instance_state"), "not_alive_disposed");

  // The Cyclone side agrees: ball_b and the start-up objects stay, ball_a is gone.
  std::vector<std::string> names;
  for (const ObjectInfo& info : cyclone.Objects(milliseconds(2000))) names.push_back(info.report.name);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"ball_b", "cylinder", "sphere"}));
}

}  // namespace
}  // namespace grasp::testing
