// graspctl's online verbs against a real graspd: output, --json and exit codes
// (0 done, 1 refused by the service or no reply, 2 bad usage).
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "grasp/dds_entities.h"
#include "harness.h"

namespace grasp::testing {
namespace {

using nlohmann::json;
using std::chrono::seconds;

constexpr std::chrono::milliseconds kStartTimeout = seconds(30);

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

json ParseJson(const CommandResult& r) {
  try {
    return json::parse(r.out);
  } catch (const json::exception& e) {
    ADD_FAILURE() << "not JSON (" << e.what() << "): " << r.out << "\nstderr: " << r.err;
    return json::object();
  }
}

class GraspctlTest : public ::testing::Test {
 protected:
  void SetUp() override {
    UseProjectDdsConfig();
    domain_ = ClaimTestDomain();
  }

  /// Starts graspd with the paper's cylinder and sphere and waits until graspctl sees it.
  void StartService() {
    graspd_ = StartGraspd(domain_, {"--object", std::string("cylinder=") + kCylinderSpec, "--object",
                                    std::string("sphere=") + kSphereSpec});
    const CommandResult r = Run({"status", "--timeout-ms", std::to_string(kStartTimeout.count())});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }

  /// True once graspd reports a request being planned (so a kill lands mid-plan).
  bool PlanInFlight() const {
    ClientOptions options;
    options.domain_id = domain_;
    Client observer(options);
    return WaitForStatus(observer, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout);
  }

  CommandResult Run(std::vector<std::string> args) const {
    args.push_back("--domain");
    args.push_back(std::to_string(domain_));
    return RunGraspctl(args);
  }

  int domain_{0};
  std::unique_ptr<ChildProcess> graspd_;
};

TEST_F(GraspctlTest, StatusAndObjectsReadableAndJson) {
  ASSERT_NO_FATAL_FAILURE(StartService());
  const CommandResult text = Run({"status"});
  EXPECT_EQ(text.exit_code, 0) << text.err;
  EXPECT_TRUE(Contains(text.out, "running")) << text.out;
  EXPECT_TRUE(Contains(text.out, "objects 2")) << text.out;
  EXPECT_TRUE(Contains(text.out, "(plans 0/")) << text.out;

  const CommandResult status = Run({"status", "--json"});
  ASSERT_EQ(status.exit_code, 0) << status.err;
  const json s = ParseJson(status);
  ASSERT_EQ(s["services"].size(), 1u) << status.out;
  EXPECT_EQ(s["services"][0]["objects"], 2);
  EXPECT_EQ(s["services"][0]["state"], "running");
  EXPECT_EQ(s["services"][0]["plan_queue_depth"], 0);
  EXPECT_GT(s["services"][0]["limits"]["max_sets"].get<long long>(), 0);

  const CommandResult objects = Run({"objects", "--json"});
  ASSERT_EQ(objects.exit_code, 0) << objects.err;
  const json o = ParseJson(objects);
  ASSERT_EQ(o["objects"].size(), 2u) << objects.out;
  EXPECT_EQ(o["objects"][0]["name"], "cylinder");
  EXPECT_EQ(o["objects"][0]["kind"], "cylinder");
  EXPECT_EQ(o["objects"][1]["name"], "sphere");
  EXPECT_NEAR(o["objects"][1]["characteristic_length"].get<double>(), 0.5, 1e-9);

  const CommandResult listing = Run({"objects"});
  EXPECT_EQ(listing.exit_code, 0) << listing.err;
  EXPECT_TRUE(Contains(listing.out, "cylinder")) << listing.out;
  EXPECT_TRUE(Contains(listing.out, "sphere")) << listing.out;
}

TEST_F(GraspctlTest, LoadAndUnloadVerbs) {
  ASSERT_NO_FATAL_FAILURE(StartService());
  const CommandResult load = Run({"load", "--name", "box", "--primitive", "box:x=0.1,y=0.2,z=0.3", "--json"});
  ASSERT_EQ(load.exit_code, 0) << load.err;
  const json l = ParseJson(load);
  EXPECT_EQ(l["status"], "OK");
  EXPECT_EQ(l["object"]["name"], "box");
  EXPECT_EQ(l["object"]["kind"], "box");

  TempDir dir;
  const std::string stl = dir.Write("cube.stl", CubeStl(0.1)).string();
  const CommandResult upload = Run({"load", "--name", "cube", "--mesh", stl});
  EXPECT_EQ(upload.exit_code, 0) << upload.err;
  EXPECT_TRUE(Contains(upload.out, "loaded cube")) << upload.out;
  EXPECT_TRUE(Contains(upload.out, "triangles 12")) << upload.out;

  const json o = ParseJson(Run({"objects", "--json"}));
  EXPECT_EQ(o["objects"].size(), 4u) << o.dump();

  const CommandResult unload = Run({"unload", "--name", "box"});
  EXPECT_EQ(unload.exit_code, 0) << unload.err;
  EXPECT_TRUE(Contains(unload.out, "unloaded box")) << unload.out;

  // Unloading it again is refused by the service: exit 2 (the same request fails
  // again), status name and message.
  const CommandResult again = Run({"unload", "--name", "box", "--json"});
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_TRUE(Contains(again.err, "UNKNOWN_OBJECT")) << again.err;
  EXPECT_TRUE(Contains(again.err, "box")) << again.err;
  EXPECT_EQ(ParseJson(again)["status"], "UNKNOWN_OBJECT");

  // A file path when the service has no model root (or outside it) is refused.
  const CommandResult file = Run({"load", "--name", "x", "--file", "/etc/passwd"});
  EXPECT_EQ(file.exit_code, 2);
  EXPECT_TRUE(Contains(file.err, "BAD_REQUEST")) << file.err;

  // A loaded name is not replaced: the cylinder stays.
  const CommandResult taken = Run({"load", "--name", "cylinder", "--primitive", "sphere:radius=0.1"});
  EXPECT_EQ(taken.exit_code, 2);
  EXPECT_TRUE(Contains(taken.err, "BAD_REQUEST: object 'cylinder' is already loaded; unload it first")) << taken.err;
  for (const json& object : ParseJson(Run({"objects", "--json"}))["objects"]) {
    if (object["name"] == "cylinder") {
      EXPECT_EQ(object["kind"], "cylinder");
    }
  }

  // Usage errors exit 2 without asking the service.
  EXPECT_EQ(Run({"load", "--name", "x"}).exit_code, 2);
  EXPECT_EQ(Run({"load", "--primitive", "sphere:radius=1"}).exit_code, 2);
  EXPECT_EQ(Run({"load", "--name", "x", "--mesh", "/nonexistent/file.stl"}).exit_code, 2);
  EXPECT_EQ(Run({"unload"}).exit_code, 2);
}

TEST_F(GraspctlTest, PlanPrintsTheRankedTableAndJson) {
  ASSERT_NO_FATAL_FAILURE(StartService());
  const CommandResult table =
      Run({"plan", "--object", "cylinder", "--mu", "0.5", "--candidates", "1000", "--top", "3", "--seed", "4"});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_TRUE(Contains(table.out, "rank")) << table.out;
  EXPECT_TRUE(Contains(table.out, "thumb")) << table.out;

  const CommandResult plan = Run({"plan", "--object", "cylinder", "--mu", "0.5", "--candidates", "1000", "--top",
                                  "3", "--seed", "4", "--json"});
  ASSERT_EQ(plan.exit_code, 0) << plan.err;
  const json p = ParseJson(plan);
  ASSERT_TRUE(p.contains("grasps")) << plan.out;
  ASSERT_GE(p["grasps"].size(), 1u);
  EXPECT_LE(p["grasps"].size(), 3u);
  EXPECT_EQ(p["grasps"][0]["rank"], 1);
  EXPECT_EQ(p["grasps"][0]["contacts"].size(), 4u);
  EXPECT_EQ(p["grasps"][0]["contacts"][0]["finger"], "thumb");
  EXPECT_EQ(p["stats"]["sets"], 1000);
  EXPECT_EQ(p["object"]["name"], "cylinder");
  EXPECT_GT(p["stats"]["unverified"].get<int>(), 0);  // the lazy exact test, over DDS too

  // --classify-all travels in the request: every set tested, the same grasps.
  const CommandResult all = Run({"plan", "--object", "cylinder", "--mu", "0.5", "--candidates", "1000", "--top",
                                 "3", "--seed", "4", "--classify-all", "--json"});
  ASSERT_EQ(all.exit_code, 0) << all.err;
  const json a = ParseJson(all);
  EXPECT_EQ(a["request"]["classify_all"], true);
  EXPECT_EQ(a["stats"]["unverified"], 0);
  EXPECT_GT(a["stats"]["exact"].get<int>(), p["stats"]["exact"].get<int>());
  ASSERT_EQ(a["grasps"].size(), p["grasps"].size());
  for (std::size_t g = 0; g < p["grasps"].size(); ++g) {
    EXPECT_EQ(a["grasps"][g]["set"], p["grasps"][g]["set"]);
    EXPECT_EQ(a["grasps"][g]["epsilon"], p["grasps"][g]["epsilon"]);
  }

  // With a workspace file: two fingers on the sphere's upper half, two on the lower.
  TempDir dir;
  const std::string workspace = dir.Write("ws.json", R"({"fingers": [
      {"name": "thumb", "box": {"min": [-1, -1, 0], "max": [1, 1, 1]}},
      {"name": "index", "box": {"min": [-1, -1, -1], "max": [1, 1, 0]}},
      {"name": "middle", "box": {"min": [-1, -1, -1], "max": [1, 1, 0]}},
      {"name": "ring", "box": {"min": [-1, -1, 0], "max": [1, 1, 1]}}]})").string();
  const json w = ParseJson(Run({"plan", "--object", "sphere", "--mu", "0.5", "--candidates", "1000", "--workspace",
                                workspace, "--json"}));
  ASSERT_TRUE(w.contains("grasps")) << w.dump();
  for (const json& g : w["grasps"]) {
    EXPECT_GE(g["contacts"][0]["point_planning"][2].get<double>(), 0.0);
    EXPECT_LE(g["contacts"][1]["point_planning"][2].get<double>(), 0.0);
  }
}

TEST_F(GraspctlTest, PlanErrorsAndExitCodes) {
  ASSERT_NO_FATAL_FAILURE(StartService());
  const CommandResult unknown = Run({"plan", "--object", "teapot", "--mu", "0.5", "--candidates", "100"});
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_TRUE(Contains(unknown.err, "UNKNOWN_OBJECT")) << unknown.err;
  EXPECT_TRUE(Contains(unknown.err, "teapot")) << unknown.err;

  const CommandResult bad_mu = Run({"plan", "--object", "cylinder", "--mu", "-1", "--json"});
  EXPECT_EQ(bad_mu.exit_code, 2);
  EXPECT_TRUE(Contains(bad_mu.err, "BAD_REQUEST")) << bad_mu.err;
  EXPECT_EQ(ParseJson(bad_mu)["status"], "BAD_REQUEST");
  // graspd's message repeats the request's bytes (here not UTF-8): --json still
  // prints a JSON document (such bytes replaced), rather than failing on it.
  const CommandResult bad_bytes = Run({"load", "--name", "x", "--primitive", "sphere:radius=\xff", "--json"});
  EXPECT_EQ(bad_bytes.exit_code, 2) << bad_bytes.err;
  EXPECT_EQ(ParseJson(bad_bytes)["status"], "BAD_REQUEST") << bad_bytes.out;

  TempDir dir;
  const std::string quat = dir.Write("quat.json", R"({"pose": {"position": [0, 0, 0],
      "orientation": [1.1, 0, 0, 0]}})").string();
  const CommandResult bad_quat = Run({"plan", "--object", "cylinder", "--mu", "0.5", "--workspace", quat});
  EXPECT_EQ(bad_quat.exit_code, 2) << "a non-unit quaternion in a local file is bad input";
  EXPECT_TRUE(Contains(bad_quat.err, "quaternion") || Contains(bad_quat.err, "orientation")) << bad_quat.err;

  EXPECT_EQ(Run({"plan", "--mu", "0.5"}).exit_code, 2);                           // no --object
  EXPECT_EQ(Run({"plan", "--object", "cylinder"}).exit_code, 2);                  // no --mu
  EXPECT_EQ(Run({"plan", "--object", "cylinder", "--mu", "nan"}).exit_code, 2);   // not a finite number
  EXPECT_EQ(Run({"plan", "--object", "cylinder", "--mu", "0.5", "--bogus", "1"}).exit_code, 2);
  // Not wrapped into the wire's 32 bits (4294967297 used to become top 1).
  const CommandResult huge_top = Run({"plan", "--object", "cylinder", "--mu", "0.5", "--top", "4294967297"});
  EXPECT_EQ(huge_top.exit_code, 2);
  EXPECT_TRUE(Contains(huge_top.err, "option --top 4294967297 does not fit 32 bits")) << huge_top.err;
  const CommandResult huge_timeout = Run({"status", "--timeout-ms", "9223372036854775807"});
  EXPECT_EQ(huge_timeout.exit_code, 2);
  EXPECT_TRUE(Contains(huge_timeout.err, "option --timeout-ms must be in 1..604800000")) << huge_timeout.err;
  // A time budget must be > 0, as with --local (0 would mean none on the wire).
  for (const char* time_ms : {"-5", "0"}) {
    const CommandResult bad_time = Run({"plan", "--object", "cylinder", "--mu", "0.5", "--time-ms", time_ms});
    EXPECT_EQ(bad_time.exit_code, 2) << time_ms;
    EXPECT_TRUE(Contains(bad_time.err, "option --time-ms must be > 0")) << bad_time.err;
  }
  EXPECT_EQ(RunGraspctl({"status", "--domain", "233"}).exit_code, 2);
}

TEST_F(GraspctlTest, PlanFailsSoonWhenGraspdDiesMidPlan) {
  // A fresh graspctl (no earlier call that would have read graspd's status) must
  // notice the loss by liveliness rather than wait for its timeout.
  ASSERT_NO_FATAL_FAILURE(StartService());
  std::vector<std::string> args = {GraspctlPath(), "plan", "--object", "cylinder", "--mu", "0.5",
                                   "--candidates", "1000000", "--time-ms", "30000", "--timeout-ms", "60000",
                                   "--domain", std::to_string(domain_)};
  ChildProcess plan(args, "graspctl_plan");
  ASSERT_TRUE(PlanInFlight());
  graspd_->Signal(SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  // The liveliness lease is 2 s (about 3 s here when idle), the timeout 60 s:
  // half the timeout tells them apart even on a machine loaded by parallel tests
  // (10 s was once exceeded by 40 ms under ctest -j2).
  constexpr double kSoonS = 30.0;
  const std::optional<int> status = plan.WaitExit(std::chrono::seconds(40));
  ASSERT_TRUE(status.has_value()) << "graspctl still waiting 40 s after graspd died";
  const double waited_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  ASSERT_TRUE(WIFEXITED(*status));
  EXPECT_EQ(WEXITSTATUS(*status), 1) << plan.Log();
  EXPECT_TRUE(Contains(plan.Log(), "lost")) << plan.Log();
  EXPECT_LT(waited_s, kSoonS);
}

// The report printed with a plan is the planned object's: a name reloaded while
// the plan ran used to print the new object's report (a sphere's centroid and L
// for grasps on a cylinder), which users take to re-check the grasps.
TEST_F(GraspctlTest, APlanWhoseObjectIsReloadedMeanwhileShowsThePlannedObject) {
  // No cap of sets, so that the plan runs for its whole time budget.
  const TempDir config_dir;
  const std::filesystem::path config =
      config_dir.Write("graspd.json", "{\"limits\": {\"max_sets\": 1000000000000}}");
  graspd_ = StartGraspd(domain_, {"--config", config.string()});
  ASSERT_EQ(Run({"status", "--timeout-ms", std::to_string(kStartTimeout.count())}).exit_code, 0);
  ASSERT_EQ(Run({"load", "--name", "victim", "--primitive", "cylinder:radius=0.03,height=0.1"}).exit_code, 0);
  // Idle first: the load's own status reads in flight (graspd republishes once a
  // second), and the unload must not overtake the plan.
  ClientOptions observer_options;
  observer_options.domain_id = domain_;
  Client observer(observer_options);
  ASSERT_TRUE(WaitForStatus(observer, [](const ServiceInfo& s) { return s.in_flight == 0; }, kStartTimeout));
  ChildProcess plan({GraspctlPath(), "plan", "--object", "victim", "--mu", "0.5", "--candidates", "1000000000",
                     "--time-ms", "5000", "--top", "1", "--json", "--domain", std::to_string(domain_)},
                    "graspctl_plan");
  ASSERT_TRUE(WaitForStatus(observer, [](const ServiceInfo& s) { return s.in_flight >= 1; }, kStartTimeout));
  ASSERT_EQ(Run({"unload", "--name", "victim"}).exit_code, 0);
  ASSERT_EQ(Run({"load", "--name", "victim", "--primitive", "sphere:radius=0.2"}).exit_code, 0);
  const std::optional<int> status = plan.WaitExit(kStartTimeout);
  ASSERT_TRUE(status.has_value()) << plan.Log();
  ASSERT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << plan.Log();
  const std::string log = plan.Log();
  const std::size_t brace = log.find('{');
  ASSERT_NE(brace, std::string::npos) << log;
  const json out = json::parse(log.substr(brace));
  const json& object = out.at("object");
  // The cylinder's L, sqrt(0.03^2 + 0.05^2), and only what the reply says of it.
  EXPECT_NEAR(object.at("characteristic_length").get<double>(), std::hypot(0.03, 0.05), 1e-12) << object;
  EXPECT_FALSE(object.contains("kind")) << object;
  EXPECT_FALSE(object.contains("volume")) << object;
  ASSERT_EQ(object.at("warnings").size(), 1u) << object;
  EXPECT_TRUE(Contains(object.at("warnings")[0].get<std::string>(),
                       "the catalogue no longer holds the object this plan ran on"))
      << object;
  // Unchanged, the entry's report is shown, with no warning.
  const CommandResult now = Run({"plan", "--object", "victim", "--mu", "0.5", "--candidates", "1000", "--top", "1"});
  ASSERT_EQ(now.exit_code, 0) << now.err;
  EXPECT_TRUE(Contains(now.out, "object victim (sphere): centroid")) << now.out;
  EXPECT_TRUE(Contains(now.out, "L 0.2 m")) << now.out;
  EXPECT_FALSE(Contains(now.out, "no longer holds")) << now.out;
  const CommandResult as_json =
      Run({"plan", "--object", "victim", "--mu", "0.5", "--candidates", "1000", "--top", "1", "--json"});
  ASSERT_EQ(as_json.exit_code, 0) << as_json.err;
  const json entry = ParseJson(as_json).at("object");
  EXPECT_EQ(entry.at("kind"), "sphere");
  EXPECT_GT(entry.at("revision").get<std::uint64_t>(), object.at("revision").get<std::uint64_t>());
}

TEST_F(GraspctlTest, WaitThroughRestartGetsTheReplyFromTheRestartedService) {
  ASSERT_NO_FATAL_FAILURE(StartService());
  std::vector<std::string> args = {GraspctlPath(), "plan", "--object", "cylinder", "--mu", "0.5",
                                   "--candidates", "1000000", "--time-ms", "30000", "--timeout-ms", "60000",
                                   "--wait-through-restart", "--json", "--domain", std::to_string(domain_)};
  ChildProcess plan(args, "graspctl_plan");
  ASSERT_TRUE(PlanInFlight());
  graspd_->Signal(SIGKILL);
  ASSERT_TRUE(graspd_->WaitExit(std::chrono::seconds(5)).has_value());
  // Past the 2 s liveliness lease, so the client has seen the loss.
  std::this_thread::sleep_for(std::chrono::milliseconds(3000));
  ASSERT_TRUE(plan.running()) << plan.Log();
  graspd_ = StartGraspd(domain_, {"--object", std::string("cylinder=") + kCylinderSpec});
  const std::optional<int> status = plan.WaitExit(std::chrono::seconds(40));
  ASSERT_TRUE(status.has_value()) << "no answer from the restarted graspd";
  ASSERT_TRUE(WIFEXITED(*status));
  EXPECT_EQ(WEXITSTATUS(*status), 0) << plan.Log();
  EXPECT_TRUE(Contains(plan.Log(), "\"grasps\"")) << plan.Log();
}

// Two graspd on one domain, each with an object of its own. Each graspctl run is
// a new client whose statuses and catalogue arrive a service at a time; its plan
// and unload must still go to the holder (before the client waited for one, 6
// of 12 such plans were answered UNKNOWN_OBJECT by the other service).
TEST_F(GraspctlTest, EachRunFindsTheServiceHoldingItsObject) {
  // "both" names a different object on each service (loaded at start-up, as a
  // deployment might): the report printed must be the answering service's.
  graspd_ = StartGraspd(domain_, {"--object", std::string("cylinder=") + kCylinderSpec, "--object",
                                  "both=sphere:radius=0.2"});
  const std::unique_ptr<ChildProcess> second =
      StartGraspd(domain_, {"--object", "ball=sphere:radius=0.05", "--object", "both=box:x=0.1,y=0.1,z=0.1"});
  ClientOptions options;
  options.domain_id = domain_;
  Client observer(options);
  ASSERT_TRUE(WaitForStatus(observer, [&](const ServiceInfo&) { return observer.Services(kStartTimeout).size() == 2; },
                            kStartTimeout));
  for (int run = 0; run < 6; ++run) {
    for (const char* object : {"cylinder", "ball"}) {
      const CommandResult r = Run({"plan", "--object", object, "--mu", "0.5", "--candidates", "200", "--top", "1"});
      EXPECT_EQ(r.exit_code, 0) << "run " << run << ", " << object << ": " << r.err;
    }
  }
  std::map<std::string, double> length_of;  // service id (hex) -> L of its "both"
  for (const ObjectInfo& info : observer.Objects(kStartTimeout)) {
    if (info.report.name == "both") length_of[grasp::dds::ToHex(info.service_id)] = info.report.characteristic_length;
  }
  ASSERT_EQ(length_of.size(), 2u);
  for (int run = 0; run < 6; ++run) {
    const CommandResult r = Run({"plan", "--object", "both", "--mu", "0.5", "--candidates", "200", "--top", "1",
                                 "--seed", std::to_string(run + 1), "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const json out = ParseJson(r);
    const std::string service = out["service"]["service_id"].get<std::string>();
    ASSERT_EQ(length_of.count(service), 1u) << service;
    EXPECT_EQ(out["object"]["characteristic_length"].get<double>(), length_of[service]) << "run " << run;
  }
  const CommandResult unload = Run({"unload", "--name", "ball"});
  EXPECT_EQ(unload.exit_code, 0) << unload.err;
}

// A time budget alone asks for as many sets as the service accepts, and the
// default --candidates no more than it accepts: with two services of different
// limits, the limit of the one that serves (each holds its own object, so which
// serves is known).
TEST_F(GraspctlTest, SetCountsFollowTheServingServicesLimit) {
  constexpr std::int64_t kSmallLimit = 5000;
  const TempDir dir;
  const std::filesystem::path config =
      dir.Write("small.json", R"({"limits": {"max_sets": )" + std::to_string(kSmallLimit) + "}}");
  graspd_ = StartGraspd(domain_, {"--object", "large=sphere:radius=0.1"});
  const std::unique_ptr<ChildProcess> small =
      StartGraspd(domain_, {"--config", config.string(), "--object", std::string("cylinder=") + kCylinderSpec});
  ClientOptions options;
  options.domain_id = domain_;
  Client observer(options);
  ASSERT_TRUE(WaitForStatus(observer, [&](const ServiceInfo&) { return observer.Services(kStartTimeout).size() == 2; },
                            kStartTimeout));
  std::int64_t large_limit = 0;
  for (const ServiceInfo& s : observer.Services(kStartTimeout)) large_limit = std::max(large_limit, s.limits.max_sets);
  ASSERT_GT(large_limit, kSmallLimit);
  // Without --candidates or --time-ms, the default 10,000 sets, lowered to a
  // smaller limit rather than refused, and said so.
  const CommandResult by_default = Run({"plan", "--object", "cylinder", "--mu", "0.5", "--top", "1"});
  ASSERT_EQ(by_default.exit_code, 0) << by_default.err;
  EXPECT_NE(by_default.out.find("note: 5000 sets, graspd's limit (max_sets), not the default 10000 of --candidates"),
            std::string::npos)
      << by_default.out;
  const CommandResult large_default = Run({"plan", "--object", "large", "--mu", "0.5", "--top", "1", "--json"});
  ASSERT_EQ(large_default.exit_code, 0) << large_default.err;
  EXPECT_EQ(ParseJson(large_default)["request"]["max_sets"].get<std::int64_t>(), 10000);
  // Asked for explicitly, more than the limit is refused.
  const CommandResult explicit_sets =
      Run({"plan", "--object", "cylinder", "--mu", "0.5", "--top", "1", "--candidates", "10000"});
  EXPECT_EQ(explicit_sets.exit_code, 2) << explicit_sets.out;
  EXPECT_NE(explicit_sets.err.find("max_sets 10000 exceeds the service's limit of 5000"), std::string::npos)
      << explicit_sets.err;
  for (int run = 0; run < 3; ++run) {
    for (const auto& [object, limit] : {std::pair<std::string, std::int64_t>{"cylinder", kSmallLimit}, {"large", large_limit}}) {
      const CommandResult r = Run({"plan", "--object", object, "--mu", "0.5", "--time-ms", "20", "--top", "1",
                                   "--seed", std::to_string(run + 1), "--json"});
      ASSERT_EQ(r.exit_code, 0) << "run " << run << ", " << object << ": " << r.err;
      EXPECT_EQ(ParseJson(r)["request"]["max_sets"].get<std::int64_t>(), limit) << "run " << run << ", " << object;
    }
  }
}

// A load that times out on a graspd may still be running there, and end: the
// message says so (the object may appear in the catalogue after all).
TEST_F(GraspctlTest, ALoadThatTimesOutSaysItMayStillComplete) {
  TempDir dir;
  const std::filesystem::path parser = dir.Write("stuck-parser", "#!/bin/sh\nexec sleep 60\n");
  std::filesystem::permissions(parser, std::filesystem::perms::owner_all);
  const std::filesystem::path cube = dir.Write("cube.stl", CubeStl(0.1));
  ASSERT_EQ(setenv("GRASPD_MESH_PARSER", parser.c_str(), 1), 0);
  graspd_ = StartGraspd(domain_, {});
  unsetenv("GRASPD_MESH_PARSER");
  ASSERT_EQ(Run({"status", "--timeout-ms", std::to_string(kStartTimeout.count())}).exit_code, 0);
  const CommandResult r = Run({"load", "--name", "cube", "--mesh", cube.string(), "--timeout-ms", "1000"});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(Contains(r.err, "no reply from graspd within 1000 ms")) << r.err;
  EXPECT_TRUE(Contains(r.err, "; a load graspd had started, or starts within 1 s, may still complete: see graspctl objects")) << r.err;
}

TEST_F(GraspctlTest, NoServiceTimesOutWithExitOne) {
  // Nothing runs on this test's domain.
  for (const std::vector<std::string>& verb :
       {std::vector<std::string>{"status"}, std::vector<std::string>{"objects"},
        std::vector<std::string>{"unload", "--name", "x"},
        std::vector<std::string>{"load", "--name", "x", "--primitive", "sphere:radius=0.1"},
        std::vector<std::string>{"plan", "--object", "cylinder", "--mu", "0.5"}}) {
    std::vector<std::string> args = verb;
    args.insert(args.end(), {"--timeout-ms", "300"});
    const CommandResult r = Run(args);
    EXPECT_EQ(r.exit_code, 1) << verb[0] << ": " << r.err;
    // status and objects find no service at all, and say so.
    const bool finds_services = verb[0] == "status" || verb[0] == "objects";
    EXPECT_TRUE(Contains(r.err, finds_services ? "no graspd found on DDS domain " : "no reply from graspd within 300 ms"))
        << verb[0] << ": " << r.err;
    if (finds_services) {
      EXPECT_TRUE(Contains(r.err, " within 300 ms (none running there")) << r.err;
    }
    // With no graspd there is no load that may still complete.
    EXPECT_FALSE(Contains(r.err, "may still complete")) << r.err;
    // Scripts reading --json's stdout see the failure too.
    args.push_back("--json");
    const CommandResult j = Run(args);
    EXPECT_EQ(j.exit_code, 1) << verb[0] << ": " << j.err;
    EXPECT_EQ(ParseJson(j)["status"], "TIMEOUT") << verb[0] << ": " << j.out;
  }
}

}  // namespace
}  // namespace grasp::testing
