// The workspace/plan JSON layer (in-process) and `graspctl plan --local` (the
// built binary, found next to this test: BUILD/tests/.. -> BUILD/bin/graspctl, or
// through the GRASPCTL environment variable).
#include "graspctl_runner.h"
#include "grasp/workspace_json.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "grasp/planner.h"
#include "expect_invalid.h"

namespace grasp {
namespace {

using Eigen::Vector3d;
using nlohmann::json;

constexpr double kTol = 1e-12;
// The CLI prints JSON numbers with full precision; frames agree to rounding.
constexpr double kFrameTol = 1e-9;

using testing::ExpectInvalid;

constexpr const char* kExample = R"({
  "pose": {"position": [0.1, 0.2, 0.3], "orientation": [0.7071067811865476, 0, 0, 0.7071067811865476]},
  "fingers": [
    {"name": "thumb", "box": {"min": [-1, -1, 0.4], "max": [1, 1, 1]},
     "approach": {"direction": [0, 0, -2], "angle_deg": 60}},
    {"name": "index", "sphere": {"center": [0.1, 0.2, -0.2], "radius": 0.35}},
    {"name": "middle"},
    {"name": "ring"}
  ]
})";

TEST(WorkspaceJsonTest, ParsesTheDocumentedExample) {
  const Workspace w = ParseWorkspaceText(kExample);
  EXPECT_LT((w.X_PO.translation() - Vector3d(0.1, 0.2, 0.3)).norm(), kTol);
  // 90 degrees about z.
  EXPECT_LT((w.X_PO.linear() * Vector3d::UnitX() - Vector3d::UnitY()).norm(), kTol);
  ASSERT_EQ(w.fingers.size(), 4u);
  EXPECT_EQ(w.fingers[0].finger, "thumb");
  EXPECT_EQ(w.fingers[0].shape, FingerRegion::Shape::kBox);
  EXPECT_LT((w.fingers[0].box_min_P - Vector3d(-1, -1, 0.4)).norm(), kTol);
  EXPECT_TRUE(w.fingers[0].has_approach);
  EXPECT_LT((w.fingers[0].approach_P - Vector3d(0, 0, -1)).norm(), kTol);
  EXPECT_NEAR(w.fingers[0].approach_angle, std::numbers::pi / 3, kTol);
  EXPECT_EQ(w.fingers[1].shape, FingerRegion::Shape::kSphere);
  EXPECT_NEAR(w.fingers[1].radius, 0.35, kTol);
  EXPECT_EQ(w.fingers[2].shape, FingerRegion::Shape::kAnywhere);
  EXPECT_FALSE(w.fingers[2].has_approach);
}

TEST(WorkspaceJsonTest, DefaultsAndRoundTrip) {
  const Workspace empty = ParseWorkspaceText("{}");
  EXPECT_TRUE(empty.X_PO.isApprox(Eigen::Isometry3d::Identity()));
  ASSERT_EQ(empty.fingers.size(), 4u);
  EXPECT_EQ(empty.fingers[3].finger, "ring");
  const Workspace w = ParseWorkspaceText(kExample);
  const Workspace back = ParseWorkspace(WorkspaceToJson(w));
  EXPECT_TRUE(back.X_PO.isApprox(w.X_PO, kTol));
  ASSERT_EQ(back.fingers.size(), w.fingers.size());
  for (std::size_t i = 0; i < w.fingers.size(); ++i) {
    EXPECT_EQ(back.fingers[i].finger, w.fingers[i].finger);
    EXPECT_EQ(back.fingers[i].shape, w.fingers[i].shape);
    EXPECT_EQ(back.fingers[i].has_approach, w.fingers[i].has_approach);
    EXPECT_NEAR(back.fingers[i].approach_angle, w.fingers[i].approach_angle, kTol);
    EXPECT_LT((back.fingers[i].center_P - w.fingers[i].center_P).norm(), kTol);
    EXPECT_NEAR(back.fingers[i].radius, w.fingers[i].radius, kTol);
  }
}

TEST(WorkspaceJsonTest, ErrorsNameTheFingerAndTheField) {
  const auto parse = [](const std::string& text) { return [text] { ParseWorkspaceText(text); }; };
  ExpectInvalid(parse(R"({"pose": {"orientation": [1, 0.1, 0, 0]}})"), "pose.orientation");
  ExpectInvalid(parse(R"({"pose": {"orientation": [1, 0.1, 0, 0]}})"), "unit quaternion");
  ExpectInvalid(parse(R"({"pose": {"orientation": [1.002, 0, 0, 0]}})"), "has norm 1.002");
  // Off by less than 1e-3, e.g. written with four decimals, is accepted and normalised.
  const Eigen::Isometry3d X_PO =
      ParseWorkspaceText(R"({"pose": {"orientation": [0.7071, 0.7071, 0, 0]}})").X_PO;
  EXPECT_LT((X_PO.linear().transpose() * X_PO.linear() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(X_PO.linear()(2, 1), 1.0, 1e-12);  // 90 degrees about x
  ExpectInvalid(parse(R"({"pose": {"position": [0, 0]}})"), "pose.position must be an array of 3");
  ExpectInvalid(parse(R"({"pose": {"positon": [0, 0, 0]}})"), "unknown key 'positon'");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"}]})"), "fingers has 1 entry; 2 to 5 are supported");
  // Wrong values are shown by their kind, not printed whole: a 100,000-deep
  // array used to exhaust the stack while being reported.
  const std::string nested = std::string(100000, '[') + std::string(100000, ']');
  ExpectInvalid(parse("{\"fingers\": [{\"name\": " + nested + "}, {\"name\": \"b\"}]}"),
                "name must be a non-empty string, got an array of 1");
  ExpectInvalid(parse(R"({"fingers": [{"name": "a"}, {"name": "b"}, {"name": "c"}, {"name": "d"},
                                       {"name": "e"}, {"name": "f"}]})"),
                "fingers has 6 entries");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"},
                        {"name": "index", "sphere": {"center": [0, 0, 0], "radius": -0.1}}]})"),
                "fingers[1] 'index': sphere.radius -0.1");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb", "box": {"min": [0, 2, 0], "max": [1, 1, 1]}},
                        {"name": "index"}]})"),
                "fingers[0] 'thumb': box.min[1] 2 exceeds box.max[1] 1");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb", "box": {"min": [0, 0, 0]}}, {"name": "index"}]})"),
                "fingers[0] 'thumb': box.max is missing");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"}, {"name": "index",
                        "approach": {"direction": [0, 0, 1], "angle_deg": 200}}]})"),
                "fingers[1] 'index': approach.angle_deg 200");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"}, {"name": "index",
                        "approach": {"direction": [0, 0, 0], "angle_deg": 20}}]})"),
                "fingers[1] 'index': approach.direction");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"}, {"name": "index", "sphere": {"center": [0, 0, 0],
                        "radius": 1}, "box": {"min": [0, 0, 0], "max": [1, 1, 1]}}]})"),
                "fingers[1] 'index': has both box and sphere");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"}, {"name": "thumb"}]})"),
                "fingers[1] 'thumb': name is also used by fingers[0]");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"}, {"radius": 1}]})"), "fingers[1]: name is missing");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb"}, {"name": "index", "sphere": {"center": [0, "x", 0],
                        "radius": 1}}]})"),
                "fingers[1] 'index': sphere.center[1] must be a number");
  ExpectInvalid(parse("{\"fingers\": ["), "is not valid JSON");
  ExpectInvalid(parse(R"({"pose": {"position": [0, 0, 0]}, "pose": {"position": [1, 0, 0]}})"),
                "has the key 'pose' twice");
  ExpectInvalid(parse(R"({"fingers": [{"name": "thumb", "name": "index"}, {"name": "ring"}]})"),
                "has the key 'name' twice");
  // The same key in different objects is fine.
  EXPECT_EQ(ParseWorkspaceText(R"({"fingers": [{"name": "thumb"}, {"name": "index"}]})").fingers.size(), 2u);
}

TEST(WorkspaceJsonTest, PlanResultJsonHasTheDocumentedFields) {
  const auto sphere = ObjectModel::MakeSphere(0.5, SamplingOptions{2000, 3});
  PlanRequest request;
  request.fingers = MakeUnconstrainedFingers(4);
  request.max_sets = 300;
  request.top_k = 2;
  const PlanResult result = Plan(*sphere, request);
  ASSERT_EQ(result.grasps.size(), 2u);
  const json out = PlanResultToJson(result, sphere->report());
  EXPECT_EQ(out.at("object").at("kind"), "sphere");
  EXPECT_NEAR(out.at("object").at("characteristic_length").get<double>(), 0.5, 1e-9);
  ASSERT_EQ(out.at("grasps").size(), 2u);
  const json& g = out.at("grasps")[0];
  EXPECT_EQ(g.at("rank"), 1);
  EXPECT_EQ(g.at("epsilon").get<double>(), result.grasps[0].epsilon);
  EXPECT_EQ(g.at("min_mu").get<double>(), result.grasps[0].min_mu);
  ASSERT_EQ(g.at("contacts").size(), 4u);
  for (const char* key : {"finger", "point", "normal", "point_planning", "normal_planning", "triangle"}) {
    EXPECT_TRUE(g.at("contacts")[0].contains(key)) << key;
  }
  EXPECT_EQ(g.at("contacts")[0].at("finger"), "thumb");
  for (const char* key : {"sets", "coplanar", "antipodal", "geometric", "exact", "unverified", "sample_ms", "classify_ms",
                          "rank_ms", "total_ms"}) {
    EXPECT_TRUE(out.at("stats").contains(key)) << key;
  }
  EXPECT_EQ(out.at("stats").at("sets"), 300);
  EXPECT_EQ(out.at("stats").at("exhaustive"), false);
  EXPECT_EQ(out.at("stats").at("distinct_sets"), 0);
  EXPECT_EQ(out.at("stats").at("search_cut"), false);
  EXPECT_EQ(out.at("stats").at("limit_cut"), false);
  PlannedGrasp nan_mu = result.grasps[0];
  nan_mu.min_mu = std::nan("");
  EXPECT_TRUE(PlannedGraspToJson(nan_mu).at("min_mu").is_null());
}

// ---------------------------------------------------------------------------
// The binary.

using testing::CommandRun;
using testing::RunGraspctl;
std::filesystem::path WriteTemp(const std::string& name, const std::string& text) {
  return testing::WriteTempFile(name, text);
}

Vector3d ToVector(const json& a) { return Vector3d(a[0].get<double>(), a[1].get<double>(), a[2].get<double>()); }

TEST(PlanCommandTest, LocalJsonOnASphere) {
  const CommandRun run = RunGraspctl(
      "plan --local --object sphere:radius=0.5 --mu 0.5 --candidates 400 --top 3 --seed 5 --threads 1 "
      "--samples 3000 --json");
  ASSERT_EQ(run.status, 0) << run.err;
  const json out = json::parse(run.out);
  EXPECT_EQ(out.at("object").at("kind"), "sphere");
  EXPECT_EQ(out.at("stats").at("sets"), 400);
  ASSERT_EQ(out.at("grasps").size(), 3u);
  double previous = 1e9;
  for (const json& g : out.at("grasps")) {
    EXPECT_LE(g.at("epsilon").get<double>(), previous);
    previous = g.at("epsilon").get<double>();
    ASSERT_EQ(g.at("contacts").size(), 4u);
    for (const json& c : g.at("contacts")) EXPECT_NEAR(ToVector(c.at("point")).norm(), 0.5, kFrameTol);
  }
  // Same seed on two threads: the same grasps.
  const CommandRun two = RunGraspctl(
      "plan --local --object sphere:radius=0.5 --mu 0.5 --candidates 400 --top 3 --seed 5 --threads 2 "
      "--samples 3000 --json");
  ASSERT_EQ(two.status, 0) << two.err;
  const json out2 = json::parse(two.out);
  for (std::size_t g = 0; g < 3; ++g) {
    EXPECT_EQ(out2.at("grasps")[g].at("set"), out.at("grasps")[g].at("set"));
    EXPECT_EQ(out2.at("grasps")[g].at("epsilon"), out.at("grasps")[g].at("epsilon"));
  }
}

// --sample-seed 0 is read as graspd reads it (0 on the wire: the default, 1), so a
// local plan and a load of the same object sample the same points.
TEST(PlanCommandTest, SampleSeedZeroIsTheDefaultAsOnGraspd) {
  const auto plan = [](const std::string& seed) {
    const CommandRun run = RunGraspctl("plan --local --object box:x=0.1,y=0.08,z=0.06 --mu 0.5 --candidates 300 "
                                       "--top 2 --threads 1 --samples 500 --json" + seed);
    EXPECT_EQ(run.status, 0) << run.err;
    return json::parse(run.out).at("grasps");
  };
  const json zero = plan(" --sample-seed 0"), one = plan(" --sample-seed 1"), two = plan(" --sample-seed 2");
  EXPECT_EQ(zero, one);
  EXPECT_NE(zero, two);
}

// A time budget alone draws at most graspd's default limit of sets, not without
// bound (memory grew past 1 GB in 30 s); --candidates still sets the count.
TEST(PlanCommandTest, ATimeBudgetAloneDrawsBoundedSets) {
  const std::string base = "plan --local --object sphere:radius=0.5 --mu 0.5 --samples 500 --threads 1 --json";
  const CommandRun alone = RunGraspctl(base + " --time-ms 1");
  ASSERT_EQ(alone.status, 0) << alone.err;
  EXPECT_EQ(json::parse(alone.out).at("request").at("max_sets"), 1000000);
  const CommandRun both = RunGraspctl(base + " --time-ms 1 --candidates 300");
  ASSERT_EQ(both.status, 0) << both.err;
  EXPECT_EQ(json::parse(both.out).at("request").at("max_sets"), 300);
}

// --classify-all gives every set the exact test: complete counts, the same grasps.
TEST(PlanCommandTest, ClassifyAllCountsEverySetAndKeepsTheGrasps) {
  const std::string base =
      "plan --local --object cylinder:radius=0.3,height=1.0 --mu 0.5 --candidates 600 --top 2 --seed 3 "
      "--threads 1 --samples 3000 --json";
  const CommandRun lazy_run = RunGraspctl(base);
  const CommandRun all_run = RunGraspctl(base + " --classify-all");
  ASSERT_EQ(lazy_run.status, 0) << lazy_run.err;
  ASSERT_EQ(all_run.status, 0) << all_run.err;
  const json lazy = json::parse(lazy_run.out);
  const json all = json::parse(all_run.out);
  EXPECT_EQ(lazy.at("request").at("classify_all"), false);
  EXPECT_EQ(all.at("request").at("classify_all"), true);
  EXPECT_GT(lazy.at("stats").at("unverified").get<int>(), 0);
  EXPECT_EQ(all.at("stats").at("unverified").get<int>(), 0);
  EXPECT_GT(all.at("stats").at("exact").get<int>(), lazy.at("stats").at("exact").get<int>());
  ASSERT_EQ(lazy.at("grasps").size(), 2u);
  ASSERT_EQ(all.at("grasps").size(), 2u);
  for (std::size_t g = 0; g < 2; ++g) {
    EXPECT_EQ(lazy.at("grasps")[g].at("set"), all.at("grasps")[g].at("set"));
    EXPECT_EQ(lazy.at("grasps")[g].at("epsilon"), all.at("grasps")[g].at("epsilon"));
  }
}

TEST(PlanCommandTest, WorkspaceMovesTheObjectAndConstrainsFingers) {
  const std::filesystem::path ws = WriteTemp("workspace.json", kExample);
  const CommandRun run = RunGraspctl("plan --local --object cylinder:radius=0.3,height=1.0 --mu 0.6 --candidates 2000 "
                              "--top 5 --samples 4000 --json --workspace '" + ws.string() + "'");
  ASSERT_EQ(run.status, 0) << run.err;
  const json out = json::parse(run.out);
  const Workspace w = ParseWorkspaceText(kExample);
  ASSERT_FALSE(out.at("grasps").empty());
  for (const json& g : out.at("grasps")) {
    const json& contacts = g.at("contacts");
    ASSERT_EQ(contacts.size(), 4u);
    for (std::size_t f = 0; f < 4; ++f) {
      const Vector3d p_O = ToVector(contacts[f].at("point")), p_P = ToVector(contacts[f].at("point_planning"));
      const Vector3d n_O = ToVector(contacts[f].at("normal")), n_P = ToVector(contacts[f].at("normal_planning"));
      EXPECT_LT((w.X_PO * p_O - p_P).norm(), kFrameTol);
      EXPECT_LT((w.X_PO.linear() * n_O - n_P).norm(), kFrameTol);
      EXPECT_EQ(contacts[f].at("finger"), w.fingers[f].finger);
    }
    const Vector3d thumb_P = ToVector(contacts[0].at("point_planning"));
    EXPECT_GE(thumb_P.z(), 0.4 - kFrameTol);
    EXPECT_GE(ToVector(contacts[0].at("normal_planning")).dot(Vector3d(0, 0, -1)), 0.5 - kFrameTol);
    EXPECT_LE((ToVector(contacts[1].at("point_planning")) - Vector3d(0.1, 0.2, -0.2)).norm(), 0.35 + kFrameTol);
  }
}

TEST(PlanCommandTest, MeshFileWithScaleAndTextOutput) {
  // A closed octahedron, 400 mm from the centre to each vertex.
  const std::filesystem::path mesh = WriteTemp(
      "octahedron.obj",
      "v 400 0 0\nv -400 0 0\nv 0 400 0\nv 0 -400 0\nv 0 0 400\nv 0 0 -400\n"
      "f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n");
  const CommandRun run = RunGraspctl("plan --local --object '" + mesh.string() +
                              ":scale=mm' --mu 0.8 --candidates 500 --top 2 --samples 3000 --json");
  ASSERT_EQ(run.status, 0) << run.err;
  const json out = json::parse(run.out);
  EXPECT_EQ(out.at("object").at("kind"), "mesh");
  EXPECT_EQ(out.at("object").at("triangles"), 8);
  EXPECT_NEAR(out.at("object").at("characteristic_length").get<double>(), 0.4, 1e-9);
  for (const json& g : out.at("grasps")) {
    for (const json& c : g.at("contacts")) EXPECT_GE(c.at("triangle").get<int>(), 0);
  }
  // --scale is the same as :scale=, and the table names the stages.
  const CommandRun text = RunGraspctl("plan --local --object '" + mesh.string() +
                               "' --scale mm --mu 0.8 --candidates 500 --top 2 --samples 3000");
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_NE(text.out.find("rank"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("sets 500: coplanar"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("cheap-rejected"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("L 0.4 m"), std::string::npos) << text.out;
}

TEST(PlanCommandTest, BadInputExitsTwoNamingTheProblem) {
  const std::filesystem::path bad_quaternion =
      WriteTemp("bad_quaternion.json", R"({"pose": {"orientation": [1, 0.1, 0, 0]}})");
  const std::filesystem::path far_region = WriteTemp(
      "far_region.json",
      R"({"fingers": [{"name": "thumb"}, {"name": "index", "sphere": {"center": [9, 9, 9], "radius": 0.1}}]})");
  const std::filesystem::path cut_ply =
      WriteTemp("cut.ply", std::string("ply\nformat binary_little_endian 1.0\ncomment "));
  const struct {
    std::string arguments, needle;
  } cases[] = {
      {"plan --local --object sphere:radius=0.5", "--mu"},
      {"plan --local --mu 0.5", "--object"},
      {"plan --local --object sphere:radius=0.5 --mu -1", "mu -1"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --method fast",
       "option --method: method 'fast' is not one of geometric, exact"},
      {"plan --local --object mesh.stl --mu 0.5 --scale inch", "option --scale: length unit 'inch' is not one of"},
      // No range of its own: the int's 2147483647 is not named as one.
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --top 0", "option --top must be >= 1, got 0"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --cone-edges 2",
       "option --cone-edges must be 0 or in 3..64, got 2"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --top 3000000000",
       "option --top 3000000000 does not fit 32 bits"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --candidates 0", "--candidates"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --scale mm", "--scale"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --bogus", "unknown option --bogus"},
      {"plan --local --object sphere:radius=-2 --mu 0.5", "radius"},
      {"plan --local --object /nonexistent/mesh.stl --mu 0.5", "/nonexistent/mesh.stl"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --workspace '" + bad_quaternion.string() + "'",
       "pose.orientation"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --workspace '" + far_region.string() + "'",
       "finger 'index' region contains no surface sample"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --workspace /nonexistent.json", "/nonexistent.json"},
      {"plan --local --object /usr/share/assimp/models/invalid/empty.obj --mu 0.5", "empty.obj"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --fingers 1", "option --fingers must be in 2..5, got 1"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --fingers 6", "option --fingers must be in 2..5, got 6"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --time-ms -5", "option --time-ms must be > 0, got -5"},
      {"plan --local --object sphere:radius=0.5 --mu 0.5 --candidates 100000001",
       "option --candidates must be in 1..100000000, got 100000001"},
      // Cut inside its header (on which assimp spins for good): refused before parsing.
      {"plan --local --object '" + cut_ply.string() + "' --mu 0.5", "PLY header is incomplete (no end_header line)"},
      {"plan --local --object torus:r=1 --mu 0.5", "unknown primitive 'torus' (sphere, cylinder, box)"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.arguments);
    const CommandRun run = RunGraspctl(c.arguments);
    EXPECT_EQ(run.status, 2);
    EXPECT_NE(run.err.find(c.needle), std::string::npos) << run.err;
  }
  const CommandRun help = RunGraspctl("plan --local --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--workspace"), std::string::npos);
  EXPECT_NE(help.out.find("budget of the search and ranking together"), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("point and normal are in the object frame O"), std::string::npos) << help.out;
}

// Each verb's help lists the options it takes, and only those.
TEST(PlanCommandTest, OnlineHelpListsWhatEachVerbTakes) {
  for (const char* verb : {"objects", "status"}) {
    const CommandRun help = RunGraspctl(std::string(verb) + " --help");
    EXPECT_EQ(help.status, 0) << verb;
    EXPECT_NE(help.out.find("--timeout-ms"), std::string::npos) << help.out;
    EXPECT_EQ(help.out.find("--wait-through-restart"), std::string::npos) << verb << ":\n" << help.out;
  }
  for (const char* verb : {"plan", "load", "unload"}) {
    const CommandRun help = RunGraspctl(std::string(verb) + " --help");
    EXPECT_EQ(help.status, 0) << verb;
    EXPECT_NE(help.out.find("--wait-through-restart"), std::string::npos) << verb << ":\n" << help.out;
  }
  // A load waits past graspd's 30 s parse limit, so that its error is seen.
  const CommandRun load = RunGraspctl("load --help");
  EXPECT_NE(load.out.find("default 45000"), std::string::npos) << load.out;
  const CommandRun plan = RunGraspctl("plan --help");
  EXPECT_NE(plan.out.find("budget of the search and ranking together"), std::string::npos) << plan.out;
  // The top-level usage lists every plan option but those of --local alone.
  const CommandRun usage = RunGraspctl("--help");
  EXPECT_EQ(usage.status, 0);
  for (const char* option : {"--fingers", "--cone-edges", "--classify-all", "--deadline-ms", "--timeout-ms",
                             "--workspace", "--threads", "--seed", "--top", "--time-ms"}) {
    EXPECT_NE(usage.out.find(option), std::string::npos) << option << " missing in:\n" << usage.out;
  }
}

}  // namespace
}  // namespace grasp
