// graspctl's own parts: the plan table's number formats and notes, naming an
// uploaded file in graspd's messages (in-process, built from graspctl's sources),
// and plan's refusal of the other form's options (the built binary).
#include <cmath>
#include <iterator>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "graspctl_runner.h"

// graspctl has no library; its sources are compiled into this test.
#include "../clients/graspctl/input_files.cc"
#include "../clients/graspctl/plan_table.cc"

namespace graspctl {
namespace {

using grasp::testing::CommandRun;
using grasp::testing::RunGraspctl;

// A command line refused with exit 2 and a piece of its message on stderr.
struct RefusedCommand {
  std::string arguments, expected;
};

// Runs each of `cases` (with `suffix` appended) and expects its refusal.
void ExpectRefused(const RefusedCommand* begin, const RefusedCommand* end, const std::string& suffix = "") {
  for (const RefusedCommand* c = begin; c != end; ++c) {
    const CommandRun run = RunGraspctl(c->arguments + suffix);
    EXPECT_EQ(run.status, 2) << c->arguments << "\n" << run.err;
    EXPECT_NE(run.err.find(c->expected), std::string::npos) << c->arguments << ": expected '" << c->expected
                                                            << "' in: " << run.err;
  }
}

// A plan with one grasp of `epsilon` after `sets` of `max_sets` drawn.
struct FakePlan {
  grasp::ObjectReport report;
  grasp::PlanRequest request;
  grasp::PlanResult result;
};

FakePlan MakeFakePlan(double epsilon, std::int64_t sets, std::int64_t max_sets) {
  FakePlan plan;
  plan.report.name = "ball";
  plan.report.kind = "sphere";
  plan.request.fingers = grasp::MakeUnconstrainedFingers(2);
  plan.request.max_sets = max_sets;
  grasp::PlannedGrasp g;
  g.rank = 1;
  g.epsilon = epsilon;
  g.min_mu = 0.2131;
  for (const grasp::FingerRegion& finger : plan.request.fingers) {
    grasp::PlannedContact c;
    c.finger = finger.finger;
    c.p_PC = c.p_OC = Eigen::Vector3d::UnitX();
    c.n_P = c.n_O = -Eigen::Vector3d::UnitX();
    g.contacts.push_back(c);
  }
  plan.result.grasps.push_back(g);
  plan.result.stats.sets = sets;
  plan.result.stats.search_cut = sets < max_sets;
  return plan;
}

std::string PrintedTable(const FakePlan& plan) {
  ::testing::internal::CaptureStdout();
  PrintPlanTable(plan.report, plan.request, plan.result, {"threads 1", ""});
  std::fflush(stdout);
  return ::testing::internal::GetCapturedStdout();
}

TEST(PlanTableTest, TinyEpsilonsStayReadable) {
  constexpr double kTiny = 6.533e-07;  // below kSmallEpsilon, as very low friction gives
  constexpr double kOrdinary = 0.1234567;
  EXPECT_EQ(FormatEpsilon(kTiny), "6.533e-07");
  EXPECT_EQ(FormatEpsilon(kOrdinary), "0.123457");
  EXPECT_EQ(FormatEpsilon(kSmallEpsilon), "0.000100");  // the switch is strictly below it
  EXPECT_EQ(FormatEpsilon(0.0), "0.000000");
  const std::string table = PrintedTable(MakeFakePlan(kTiny, 10, 10));
  EXPECT_NE(table.find("   1  6.533e-07  0.2131 "), std::string::npos) << table;
  EXPECT_EQ(table.find("0.000000"), std::string::npos) << table;
}

// A min_mu at the search's floor (kMinFrictionFloor of mu, at least kMinFriction)
// is a bound, not a measurement: the table marks it; a NaN stays nan.
TEST(PlanTableTest, MinMuAtTheFloorIsMarkedAsABound) {
  FakePlan plan = MakeFakePlan(0.1, 10, 10);
  plan.request.mu = 0.5;
  plan.result.grasps[0].min_mu = grasp::MinFrictionFloor(plan.request.mu);
  EXPECT_NE(PrintedTable(plan).find("   1  0.100000   <=0.0001   "), std::string::npos) << PrintedTable(plan);
  plan.result.grasps[0].min_mu = 2 * grasp::MinFrictionFloor(plan.request.mu);
  EXPECT_NE(PrintedTable(plan).find("   1  0.100000   0.0002     "), std::string::npos) << PrintedTable(plan);
  plan.result.grasps[0].min_mu = std::nan("");
  EXPECT_NE(PrintedTable(plan).find("   1  0.100000   nan        "), std::string::npos) << PrintedTable(plan);
}

TEST(PlanTableTest, SearchStoppedEarlyIsNoted) {
  constexpr std::int64_t kAsked = 100000;
  constexpr std::int64_t kDrawn = 1024;
  const std::string expected =
      "note: the time budget or deadline stopped the search after 1024 of 100000 sets; grasps depend on "
      "the machine's speed";
  const FakePlan stopped = MakeFakePlan(0.1, kDrawn, kAsked);
  EXPECT_EQ(SearchStoppedNote(stopped.request, stopped.result.stats), expected);
  const std::string table = PrintedTable(stopped);
  EXPECT_NE(table.find(expected + "\n"), std::string::npos) << table;
  // All sets drawn: no note.
  const FakePlan complete = MakeFakePlan(0.1, kAsked, kAsked);
  EXPECT_EQ(SearchStoppedNote(complete.request, complete.result.stats), "");
  EXPECT_EQ(PrintedTable(complete).find("note:"), std::string::npos);
  // A deadline that cut the ranking of a complete search is noted too.
  FakePlan ranking_cut = MakeFakePlan(0.1, kAsked, kAsked);
  ranking_cut.result.stats.limit_cut = true;
  EXPECT_EQ(SearchStoppedNote(ranking_cut.request, ranking_cut.result.stats),
            "note: the deadline cut the ranking: grasps may be missing, and min_mu is nan where no time was left");
  ranking_cut.result.stats.sets = kDrawn;
  ranking_cut.result.stats.search_cut = true;
  EXPECT_EQ(SearchStoppedNote(ranking_cut.request, ranking_cut.result.stats),
            "note: the deadline stopped the search after 1024 of 100000 sets and cut the ranking: grasps may be "
            "missing, and min_mu is nan where no time was left");
  FakePlan cancelled = MakeFakePlan(0.1, kDrawn, kAsked);
  cancelled.result.stats.cancelled = true;
  EXPECT_EQ(SearchStoppedNote(cancelled.request, cancelled.result.stats),
            "note: the search was cancelled after 1024 of 100000 sets; counts and grasps may be partial");
}

// Online, the report and the finger names come from graspd (or any participant
// on the domain): the table prints them escaped.
TEST(PlanTableTest, ForeignTextIsPrintedEscaped) {
  FakePlan plan = MakeFakePlan(0.1, 10, 10);
  plan.report.name = "ball\x1b]0;owned\x07";
  plan.report.warnings = {"line\nforged: ok"};
  plan.result.grasps[0].contacts[0].finger = "th\rumb";
  const std::string table = PrintedTable(plan);
  EXPECT_NE(table.find("object ball\\x1b]0;owned\\x07 (sphere"), std::string::npos) << table;
  EXPECT_NE(table.find("warning: line\\x0aforged: ok\n"), std::string::npos) << table;
  EXPECT_NE(table.find("th\\x0dumb"), std::string::npos) << table;
  EXPECT_EQ(table.find_first_of("\x1b\r\x07"), std::string::npos) << table;
}

// Regions that allow at most max_sets distinct sets are searched exhaustively:
// fewer sets than asked is then no cut, and a cut is told against their number.
TEST(PlanTableTest, ExhaustiveSearchIsToldApart) {
  constexpr std::int64_t kAsked = 100000;
  constexpr std::int64_t kDistinct = 24;
  FakePlan exhaustive = MakeFakePlan(0.1, kDistinct, kAsked);
  exhaustive.result.stats.exhaustive = true;
  exhaustive.result.stats.distinct_sets = kDistinct;
  exhaustive.result.stats.search_cut = false;
  EXPECT_EQ(SearchStoppedNote(exhaustive.request, exhaustive.result.stats), "");
  const std::string line =
      "the regions allow 24 distinct sets (at most the 100000 asked for): each is drawn once, not at random\n";
  const std::string table = PrintedTable(exhaustive);
  EXPECT_NE(table.find(line), std::string::npos) << table;
  EXPECT_EQ(table.find("note:"), std::string::npos) << table;
  exhaustive.result.stats.sets = 10;
  exhaustive.result.stats.search_cut = true;
  const std::string note =
      "note: the time budget or deadline stopped the search after 10 of 24 distinct sets; grasps depend on the "
      "machine's speed";
  EXPECT_EQ(SearchStoppedNote(exhaustive.request, exhaustive.result.stats), note);
  const std::string cut_table = PrintedTable(exhaustive);
  EXPECT_NE(cut_table.find(line), std::string::npos) << cut_table;
  EXPECT_NE(cut_table.find(note + "\n"), std::string::npos) << cut_table;
}

TEST(UploadMessageTest, NamesTheFileSent) {
  const std::string path = "/home/me/mug.ply";
  EXPECT_EQ(NameUploadedFile("cannot load mesh '<memory>.ply': PLY header is incomplete", path),
            "cannot load mesh '/home/me/mug.ply': PLY header is incomplete");
  // Every occurrence, whatever the extension's case.
  EXPECT_EQ(NameUploadedFile("<memory>.PLY: bad; <memory>.PLY again", path),
            "/home/me/mug.ply: bad; /home/me/mug.ply again");
  EXPECT_EQ(NameUploadedFile("mesh of 20000000 bytes is over the limit", path),
            "mesh of 20000000 bytes is over the limit (mesh file '/home/me/mug.ply')");
}

// Each form of plan names the other's options as such, not as unknown.
TEST(PlanOptionsTest, OtherFormsOptionsSayWhereTheyApply) {
  const RefusedCommand cases[] = {
      {"plan --local --object sphere:radius=0.1 --mu 0.5 --domain 5",
       "option --domain does not apply with --local: --local plans in this process, without graspd"},
      {"plan --local --object sphere:radius=0.1 --mu 0.5 --deadline-ms=100", "option --deadline-ms does not apply"},
      {"plan --local --object sphere:radius=0.1 --mu 0.5 --timeout-ms 100", "option --timeout-ms does not apply"},
      {"plan --local --object sphere:radius=0.1 --mu 0.5 --wait-through-restart",
       "option --wait-through-restart does not apply with --local"},
      // Refused before any DDS entity is made.
      {"plan --object ball --mu 0.5 --scale mm",
       "option --scale applies only with --local: graspd's objects are loaded already"},
      {"plan --object ball --mu 0.5 --samples 100", "option --samples applies only with --local"},
      {"plan --object ball --mu 0.5 --sample-seed 3", "option --sample-seed applies only with --local"},
      {"plan --local --object sphere:radius=0.1 --mu 0.5 --bogus 1", "unknown option --bogus"},
      // A second value is an error, not an override (nor silently ignored).
      {"plan --local --object sphere:radius=0.1 --mu 0.5 --mu 0.3", "option --mu is given twice"},
      {"plan --object ball --mu 0.5 --domain 11 --domain 233", "option --domain is given twice"},
      {"plan --local --object sphere:radius=0.1 --mu 0.5 --json --json", "option --json is given twice"},
      {"plan --object ball --mu 0.5 --deadline-ms 0", "option --deadline-ms must be > 0 (leave it out for graspd's default), got 0"},
      {"load --name '' --primitive sphere:radius=0.1", "option --name: an object name must not be empty"},
      {"plan --object ball --mu 0.5 --method all", "option --method: method 'all' is not one of geometric, exact"},
      // Ignored online, but held to --local's range.
      {"plan --object ball --mu 0.5 --threads 0", "option --threads must be in 1..1024, got 0"},
      {"plan --object ball --mu 0.5 --threads 100000", "option --threads must be in 1..1024, got 100000"},
  };
  ExpectRefused(std::begin(cases), std::end(cases));
}

// load refuses what graspd would ignore for its source (a primitive stays in
// metres whatever --unit says) and what the wire cannot carry, before any DDS
// entity is made (--timeout-ms 1 bounds a regression that sends the request).
TEST(LoadOptionsTest, OptionsThatDoNotApplyAreRefused) {
  const RefusedCommand cases[] = {
      {"load --name ball --primitive sphere:radius=0.1 --unit mm",
       "option --unit applies to mesh files (--file, --mesh); primitive dimensions are metres"},
      {"load --name ball --primitive sphere:radius=0.1 --format stl",
       "option --format applies to --mesh only: a primitive is not a file"},
      {"load --name mug --file mug.stl --format obj",
       "option --format applies to --mesh only: graspd tells a --file's format from its name and content"},
      {"load --name ball --primitive sphere:radius=0.1 --sample-seed -1", "option --sample-seed must be >= 0, got -1"},
      {"load --name mug --file mug.stl --unit inch", "option --unit: length unit 'inch' is not one of m, cm, mm"},
  };
  ExpectRefused(std::begin(cases), std::end(cases), " --timeout-ms 1");
  const CommandRun help = RunGraspctl("load --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--sample-seed S   seed of the samples, >= 0"), std::string::npos) << help.out;
}

// The table prints a tiny epsilon readably while --json keeps full precision,
// and a search that drew every set has no note.
TEST(PlanOptionsTest, LocalTableOfLowFriction) {
  constexpr double kLowMu = 1e-4;  // the least accepted
  const std::string common = "plan --local --object sphere:radius=0.1 --mu 1e-4 --candidates 2000 --top 1 "
                             "--seed 3 --samples 2000 --threads 1";
  const CommandRun table = RunGraspctl(common);
  ASSERT_EQ(table.status, 0) << table.err;
  const CommandRun as_json = RunGraspctl(common + " --json");
  ASSERT_EQ(as_json.status, 0) << as_json.err;
  const nlohmann::json out = nlohmann::json::parse(as_json.out);
  ASSERT_EQ(out.at("grasps").size(), 1u);
  const double epsilon = out.at("grasps")[0].at("epsilon").get<double>();
  ASSERT_GT(epsilon, 0.0);
  ASSERT_LT(epsilon, kSmallEpsilon) << "mu " << kLowMu << " should give a tiny epsilon";
  EXPECT_NE(table.out.find("   1  " + FormatEpsilon(epsilon) + " "), std::string::npos) << table.out;
  EXPECT_EQ(table.out.find("0.000000"), std::string::npos) << table.out;
  EXPECT_EQ(table.out.find("note:"), std::string::npos) << table.out;
}

}  // namespace
}  // namespace graspctl
