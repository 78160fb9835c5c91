// graspctl evaluate, run as a separate process: its JSON, its options, and its
// error messages and exit codes.
#include <cmath>
#include <iterator>
#include <cstdint>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "graspctl_runner.h"

namespace grasp {
namespace {

using nlohmann::json;
using testing::RunGraspctl;
using testing::WriteTempFile;

constexpr double kRadius = 0.5;

// Four contacts at the vertices of a regular tetrahedron on a sphere, normals to
// the centre: force closure with any friction.
std::string TetrahedronGrasp(double scale = 1.0) {
  const double a = kRadius / std::sqrt(3.0) * scale;
  auto contact = [&](double x, double y, double z) {
    return json{{"point", {x * a, y * a, z * a}}, {"normal", {-x, -y, -z}}};
  };
  return json::array({contact(1, 1, 1), contact(1, -1, -1), contact(-1, 1, -1), contact(-1, -1, 1)})
      .dump();
}

// Three contacts on a sphere's equator, 120 degrees apart, their inward normals
// tilted up by kTilt: nothing pushes down unless friction does, so the grasp closes
// exactly when mu >= tan(kTilt).
constexpr double kTilt = 20.0 * M_PI / 180.0;
std::string TiltedEquatorGrasp(const std::string& extra = "") {
  json contacts = json::array();
  for (int k = 0; k < 3; ++k) {
    const double phi = 2.0 * M_PI * k / 3.0;
    json c = {{"point", {kRadius * std::cos(phi), kRadius * std::sin(phi), 0.0}},
              {"normal", {-std::cos(phi) * std::cos(kTilt), -std::sin(phi) * std::cos(kTilt), std::sin(kTilt)}}};
    if (!extra.empty()) c["mu"] = std::stod(extra);
    contacts.push_back(c);
  }
  return contacts.dump();
}

std::string TwoAntipodal() {
  return R"([{"point":[0,0,-0.5],"normal":[0,0,1]},{"point":[0,0,0.5],"normal":[0,0,-1]}])";
}

std::string Coplanar() {
  return R"([{"point":[0.5,0,0],"normal":[-1,0,0]},{"point":[-0.5,0,0],"normal":[1,0,0]},
             {"point":[0,0.5,0],"normal":[0,-1,0]},{"point":[0,-0.5,0],"normal":[0,1,0]}])";
}

json Evaluate(const std::string& document, const std::string& options = "") {
  const auto path = WriteTempFile("evaluate_input.json", document);
  const testing::CommandRun run = RunGraspctl("evaluate --input '" + path.string() + "' " + options);
  EXPECT_EQ(run.status, 0) << run.err;
  return json::parse(run.out);
}

TEST(EvaluateCommandTest, VerdictsQualityAndSummary) {
  const json out = Evaluate(R"({"mu": 0.6, "grasps": [)" + TetrahedronGrasp() + "," + TwoAntipodal() + "," +
                            Coplanar() + "," + TiltedEquatorGrasp() + "]}");
  const json& g = out.at("grasps");
  ASSERT_EQ(g.size(), 4u);
  // Tetrahedron: the paper's test and the exact test agree; quality is reported.
  EXPECT_TRUE(g[0].at("geometric").get<bool>());
  EXPECT_TRUE(g[0].at("force_closure").get<bool>());
  EXPECT_TRUE(g[0].at("antipodal").get<bool>());
  EXPECT_FALSE(g[0].at("coplanar").get<bool>());
  EXPECT_TRUE(g[0].at("rejected_by").is_null());
  EXPECT_GT(g[0].at("epsilon").get<double>(), 0.0);
  EXPECT_LT(g[0].at("min_mu").get<double>(), 0.6);
  // Two antipodal contacts never close in 3-D; the paper's test needs four.
  EXPECT_FALSE(g[1].at("geometric").get<bool>());
  EXPECT_EQ(g[1].at("rejected_by"), "not_four_contacts");
  EXPECT_FALSE(g[1].at("force_closure").get<bool>());
  EXPECT_TRUE(g[1].at("epsilon").is_null());
  EXPECT_TRUE(g[1].at("min_mu").is_null());
  // Coplanar: the paper's construction gives up, which says nothing of closure.
  EXPECT_TRUE(g[2].at("coplanar").get<bool>());
  EXPECT_EQ(g[2].at("rejected_by"), "coplanar");
  EXPECT_FALSE(g[2].at("geometric").get<bool>());

  const json& s = out.at("summary");
  EXPECT_EQ(s.at("grasps"), 4);
  int antipodal = 0, geometric = 0, closed = 0;
  for (const json& r : g) {
    antipodal += r.at("antipodal").get<bool>();
    geometric += r.at("geometric").get<bool>();
    closed += r.at("force_closure").get<bool>();
  }
  EXPECT_EQ(s.at("antipodal"), antipodal);
  EXPECT_EQ(s.at("geometric"), geometric);
  EXPECT_EQ(s.at("force_closure"), closed);
  EXPECT_GT(s.at("classify_ns").get<std::int64_t>(), 0);  // four grasps take microseconds
  EXPECT_GT(s.at("quality_ns").get<std::int64_t>(), 0);   // two of them closed
}

TEST(EvaluateCommandTest, MinMuIsTheClosingThreshold) {
  const std::string doc = R"({"mu": 1.0, "grasps": [)" + TiltedEquatorGrasp() + "]}";
  const json out = Evaluate(doc);
  ASSERT_TRUE(out.at("grasps")[0].at("force_closure").get<bool>());
  const double min_mu = out.at("grasps")[0].at("min_mu").get<double>();
  constexpr double kMinMuTolerance = 1e-3;  // relative; min_mu is bisected to 1e-4
  EXPECT_NEAR(min_mu, std::tan(kTilt), kMinMuTolerance * std::tan(kTilt));
  // The threshold must hold for the circular cone to within 1% of mu.
  constexpr double kAbove = 1.01, kBelow = 0.99;
  EXPECT_TRUE(Evaluate(doc, "--mu " + std::to_string(min_mu * kAbove)).at("grasps")[0].at("force_closure").get<bool>());
  EXPECT_FALSE(Evaluate(doc, "--mu " + std::to_string(min_mu * kBelow)).at("grasps")[0].at("force_closure").get<bool>());
}

TEST(EvaluateCommandTest, FrictionPrecedence) {
  // Per contact mu 0.8 beats the top-level 0.01; --mu 0.01 beats both.
  const std::string doc = R"({"mu": 0.01, "grasps": [)" + TiltedEquatorGrasp("0.8") + "]}";
  EXPECT_TRUE(Evaluate(doc).at("grasps")[0].at("force_closure").get<bool>());
  EXPECT_FALSE(Evaluate(doc, "--mu 0.01").at("grasps")[0].at("force_closure").get<bool>());
}

TEST(EvaluateCommandTest, MethodsThreadsAndNoQuality) {
  std::string doc = R"({"mu": 0.5, "grasps": [)";
  for (int i = 0; i < 40; ++i) {
    if (i > 0) doc += ",";
    doc += i % 2 ? TiltedEquatorGrasp() : TetrahedronGrasp(1.0 + 0.01 * i);
  }
  doc += "]}";
  const json all = Evaluate(doc);
  const json exact = Evaluate(doc, "--method exact");
  const json geometric = Evaluate(doc, "--method geometric --no-quality");
  const json threaded = Evaluate(doc, "--threads 2 --cone-edges 32");
  ASSERT_EQ(all.at("grasps").size(), 40u);
  ASSERT_EQ(exact.at("grasps").size(), 40u);
  ASSERT_EQ(geometric.at("grasps").size(), 40u);
  ASSERT_EQ(threaded.at("grasps").size(), 40u);
  for (std::size_t i = 0; i < all.at("grasps").size(); ++i) {
    EXPECT_TRUE(exact.at("grasps")[i].at("geometric").is_null());
    EXPECT_EQ(exact.at("grasps")[i].at("force_closure"), all.at("grasps")[i].at("force_closure"));
    EXPECT_TRUE(geometric.at("grasps")[i].at("force_closure").is_null());
    EXPECT_TRUE(geometric.at("grasps")[i].at("epsilon").is_null());
    EXPECT_EQ(geometric.at("grasps")[i].at("geometric"), all.at("grasps")[i].at("geometric"));
    EXPECT_EQ(threaded.at("grasps")[i].at("force_closure"), all.at("grasps")[i].at("force_closure"));
  }
  EXPECT_TRUE(exact.at("summary").at("geometric").is_null());
  EXPECT_TRUE(geometric.at("summary").at("quality_ns").is_null());
  EXPECT_EQ(threaded.at("summary").at("cone_edges"), 32);
}

// More threads than grasps do no work: the summary reports the threads used.
TEST(EvaluateCommandTest, ThreadsAreAtMostOnePerGrasp) {
  const std::string doc = R"({"mu": 0.5, "grasps": [)" + TetrahedronGrasp() + "," + TiltedEquatorGrasp() + "," +
                          TetrahedronGrasp(2.0) + "]}";
  EXPECT_EQ(Evaluate(doc, "--threads 1000").at("summary").at("threads"), 3);
  EXPECT_EQ(Evaluate(doc, "--threads 2").at("summary").at("threads"), 2);
  EXPECT_EQ(Evaluate(doc).at("summary").at("threads"), 1);
}

TEST(EvaluateCommandTest, HelpNamesTheDefaults) {
  const testing::CommandRun help = RunGraspctl("evaluate --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("or all (default)"), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("1..1024 (default 1)"), std::string::npos) << help.out;
}

TEST(EvaluateCommandTest, HugeButValidNormalsAreNormalised) {
  // The tetrahedron grasp with its normals scaled by 1e200 and 1e-200: only
  // their directions count, so verdict and quality are those of unit normals.
  json scaled = json::parse(TetrahedronGrasp());
  for (std::size_t i = 0; i < scaled.size(); ++i) {
    const double factor = i % 2 == 0 ? 1e200 : 1e-200;
    for (json& component : scaled[i].at("normal")) component = component.get<double>() * factor;
  }
  const json out = Evaluate(R"({"mu": 0.5, "grasps": [)" + TetrahedronGrasp() + "," + scaled.dump() + "]}");
  const json& g = out.at("grasps");
  ASSERT_EQ(g.size(), 2u);
  ASSERT_TRUE(g[0].at("force_closure").get<bool>());
  EXPECT_TRUE(g[1].at("force_closure").get<bool>());
  EXPECT_EQ(g[1].at("geometric"), g[0].at("geometric"));
  constexpr double kScaledTolerance = 1e-12;  // normalising rounds in the last bits
  EXPECT_NEAR(g[1].at("epsilon").get<double>(), g[0].at("epsilon").get<double>(), kScaledTolerance);
  EXPECT_NEAR(g[1].at("min_mu").get<double>(), g[0].at("min_mu").get<double>(), kScaledTolerance);
}

TEST(EvaluateCommandTest, ReadsStandardInput) {
  const auto path = WriteTempFile("evaluate_stdin.json", R"({"mu": 0.6, "grasps": [)" + TetrahedronGrasp() + "]}");
  const testing::CommandRun run = RunGraspctl("evaluate --input -", path.string());
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_TRUE(json::parse(run.out).at("grasps")[0].at("force_closure").get<bool>());
}

struct BadInput {
  std::string document;
  std::string options;
  std::string expected;  // a piece of the message on stderr
};

// Each case is refused with exit 2, its message on stderr and nothing on stdout.
void ExpectRefused(const BadInput* begin, const BadInput* end, const std::string& file_name) {
  for (const BadInput* c = begin; c != end; ++c) {
    const auto path = WriteTempFile(file_name, c->document);
    const testing::CommandRun run = RunGraspctl("evaluate --input '" + path.string() + "' " + c->options);
    EXPECT_EQ(run.status, 2) << c->expected << "\n" << run.err;
    EXPECT_NE(run.err.find(c->expected), std::string::npos) << "expected '" << c->expected << "' in: " << run.err;
    EXPECT_TRUE(run.out.empty()) << run.out;
  }
}

TEST(EvaluateCommandTest, BadInputNamesTheGraspAndField) {
  const std::string good = TetrahedronGrasp();
  const BadInput cases[] = {
      {R"({"mu": 0.6, "grasps": [)" + good + R"(, [{"point":[0,0,1],"normal":[0,0,0]},{"point":[0,0,-1],"normal":[0,0,1]}]]})",
       "", "grasp 1, contact 0: normal"},
      {R"({"mu": -1, "grasps": [)" + good + "]}", "", "grasp 0, contact 0: mu -1"},
      // Beyond kMaxFriction the cone is numerically a half-space: refused, not misjudged.
      {R"({"mu": 2e12, "grasps": [)" + good + "]}", "", "grasp 0, contact 0: mu 2e+12 is not a friction coefficient in [1e-04, 1000]"},
      {R"({"mu": 0.6, "grasps": [[{"point":[1e308,0,0],"normal":[-1,0,0]},{"point":[-1,0,0],"normal":[1,0,0]}]]})", "",
       "grasp 0, contact 0: point [1e+308, 0, 0] is farther than 1e+06 m"},
      {R"({"mu": 0.6, "grasps": [[{"point":[0,0,1],"normal":[0,0,-1]}]]})", "", "grasp 0: has 1 contacts"},
      {R"({"mu": 0.6, "grasps": [[{"normal":[0,0,-1]},{"point":[0,0,-1],"normal":[0,0,1]}]]})", "",
       "grasp 0, contact 0: missing \"point\""},
      {R"({"mu": 0.6, "grasps": [[{"point":[0,0],"normal":[0,0,-1]},{"point":[0,0,-1],"normal":[0,0,1]}]]})", "",
       "grasp 0, contact 0: \"point\" must be an array of 3 numbers"},
      {R"({"mu": 0.6, "grasps": [[{"point":[0,0,1e999],"normal":[0,0,-1]},{"point":[0,0,-1],"normal":[0,0,1]}]]})",
       "", "1e999"},
      {R"({"grasps": [)" + good + "]}", "", "grasp 0, contact 0: no friction coefficient"},
      {R"({"mu": 0.6, "grasps": [)", "", "not valid JSON"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--cone-edges 2", "option --cone-edges must be 0 or in 3..64, got 2"},
      // Not wrapped to 32 bits (4294967299 became 3 edges, 4294967297 one thread).
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--cone-edges 4294967299",
       "option --cone-edges must be 0 or in 3..64, got 4294967299"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--threads 0", "option --threads must be in 1..1024, got 0"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--threads 4294967297",
       "option --threads must be in 1..1024, got 4294967297"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--method fastest",
       "option --method must be geometric, exact or all, got 'fastest'"},
      // One message for every length out of range; leaving --length out is how L is computed.
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--length 0",
       "option --length must be in 1e-06..1e+06 m (leave it out for the largest contact distance), got 0"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--length 9e-7", "option --length must be in 1e-06..1e+06 m"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--length 2e6", "got 2e+06"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--mu nan", "--mu"},
      {R"({"mu": 0.6, "grasps": [)" + good + "]}", "--bogus 1", "unknown option --bogus"},
  };
  ExpectRefused(std::begin(cases), std::end(cases), "evaluate_bad.json");
  const testing::CommandRun missing = RunGraspctl("evaluate --input /nonexistent/grasps.json");
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("/nonexistent/grasps.json"), std::string::npos) << missing.err;
  // A device would be read without end (a FIFO would block): refused.
  const testing::CommandRun device = RunGraspctl("evaluate --input /dev/zero");
  EXPECT_EQ(device.status, 2);
  EXPECT_NE(device.err.find("input file '/dev/zero' is not a regular file"), std::string::npos) << device.err;
  const testing::CommandRun no_input = RunGraspctl("evaluate");
  EXPECT_EQ(no_input.status, 2);
  EXPECT_NE(no_input.err.find("--input"), std::string::npos) << no_input.err;
}

// Unknown keys are refused, as in workspace and configuration files: a typo such
// as "muu" would otherwise leave the contact on the top-level friction unnoticed.
TEST(EvaluateCommandTest, UnknownKeysAreNamedWithTheirPlace) {
  const std::string two = R"([{"point":[0.3,0,0],"normal":[-1,0,0],"mu":0.1},{"point":[-0.3,0,0],"normal":[1,0,0]}])";
  const BadInput cases[] = {
      {R"({"mu": 0.5, "grasps": [)" + two + R"(], "extra": 1})", "",
       "input: unknown key 'extra' (known: mu, grasps)"},
      {R"({"mu": 0.5, "Grasps": []})", "", "input: unknown key 'Grasps'"},
      {R"({"mu": 0.5, "grasps": [)" + two + "," +
           R"([{"point":[0.3,0,0],"normal":[-1,0,0]},{"point":[-0.3,0,0],"normal":[1,0,0],"muu":3}]]})",
       "", "grasp 1, contact 1: unknown key 'muu' (known: point, normal, mu)"},
      // Also when --mu overrides every friction coefficient.
      {R"({"grasps": [[{"point":[0.3,0,0],"normal":[-1,0,0],"nromal":[1,0,0]},{"point":[-0.3,0,0],"normal":[1,0,0]}]]})",
       "--mu 0.5", "grasp 0, contact 0: unknown key 'nromal'"},
  };
  ExpectRefused(std::begin(cases), std::end(cases), "evaluate_unknown_key.json");
  // The known keys alone still pass.
  const json out = Evaluate(R"({"mu": 0.5, "grasps": [)" + two + "]}");
  EXPECT_EQ(out.at("grasps").size(), 1u);
}

// A key given twice is refused, as in workspace files: the JSON reader would
// keep the last, so the first "mu" below would be silently dropped.
TEST(EvaluateCommandTest, DuplicateKeysAreRefused) {
  const std::string two = R"([{"point":[0.3,0,0],"normal":[-1,0,0]},{"point":[-0.3,0,0],"normal":[1,0,0]}])";
  const BadInput cases[] = {
      {R"({"mu": 0.2, "mu": 0.6, "grasps": [)" + two + "]}", "", "input has the key 'mu' twice in one object"},
      {R"({"mu": 0.5, "grasps": [[{"point":[0.3,0,0],"normal":[-1,0,0],"point":[0,0,0]},)"
       R"({"point":[-0.3,0,0],"normal":[1,0,0]}]]})",
       "", "input has the key 'point' twice in one object"},
  };
  ExpectRefused(std::begin(cases), std::end(cases), "evaluate_duplicate_key.json");
  // The same key in different objects is no duplicate.
  EXPECT_EQ(Evaluate(R"({"mu": 0.5, "grasps": [)" + two + "," + two + "]}").at("grasps").size(), 2u);
}

}  // namespace
}  // namespace grasp
