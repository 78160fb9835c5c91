#include "mesh_sandbox.h"

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "mesh_parser_protocol.h"

#ifndef GRASPD_MESH_PARSER_PATH
#error "the build passes the parser's path"
#endif

namespace grasp::service {
namespace {

namespace fs = std::filesystem;
namespace proto = internal;

const std::string kModels = "/usr/share/assimp/models/";

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

MeshSandboxLimits TestLimits() {
  MeshSandboxLimits limits;
  limits.parser_path = GRASPD_MESH_PARSER_PATH;
  limits.wall_seconds = 60.0;  // generous: the machine may be busy
  return limits;
}

int OpenFdCount() {
  int count = 0;
  for ([[maybe_unused]] const fs::directory_entry& e : fs::directory_iterator("/proc/self/fd")) {
    ++count;
  }
  return count;
}

// After every call: no child left (reaped, so no zombie) and no descriptor leaked.
class MeshSandboxTest : public ::testing::Test {
 protected:
  void SetUp() override {
    fds_before_ = OpenFdCount();
    std::string pattern = (fs::temp_directory_path() / "mesh_sandbox_test_XXXXXX").string();
    ASSERT_NE(mkdtemp(pattern.data()), nullptr) << "mkdtemp";
    dir_ = pattern;
  }
  void TearDown() override {
    errno = 0;
    EXPECT_EQ(waitpid(-1, nullptr, WNOHANG), -1) << "a child is left";
    EXPECT_EQ(errno, ECHILD);
    EXPECT_EQ(OpenFdCount(), fds_before_) << "descriptors leaked";
    std::error_code error;
    fs::remove_all(dir_, error);
  }

  // A stand-in parser: a shell script in this test's temporary folder.
  std::string Script(const std::string& name, const std::string& body) const {
    const fs::path path = dir_ / name;
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    fs::permissions(path, fs::perms::owner_all);
    return path.string();
  }
  fs::path dir() const { return dir_; }

 private:
  int fds_before_{0};
  fs::path dir_;
};

// The same model, bit for bit: report, geometry and samples.
void ExpectSameModel(const ObjectModel& a, const ObjectModel& b) {
  const ObjectReport& ra = a.report();
  const ObjectReport& rb = b.report();
  EXPECT_EQ(ra.name, rb.name);
  EXPECT_EQ(ra.source, rb.source);
  EXPECT_EQ(ra.kind, rb.kind);
  EXPECT_EQ(ra.triangles, rb.triangles);
  EXPECT_EQ(ra.degenerate_triangles_dropped, rb.degenerate_triangles_dropped);
  EXPECT_EQ(ra.area, rb.area);
  EXPECT_EQ(ra.volume, rb.volume);
  EXPECT_EQ(ra.watertight, rb.watertight);
  EXPECT_EQ(ra.manifold, rb.manifold);
  EXPECT_EQ(ra.centroid_kind, rb.centroid_kind);
  EXPECT_EQ(ra.p_OCentroid, rb.p_OCentroid);
  EXPECT_EQ(ra.bbox_min_O, rb.bbox_min_O);
  EXPECT_EQ(ra.bbox_max_O, rb.bbox_max_O);
  EXPECT_EQ(ra.characteristic_length, rb.characteristic_length);
  EXPECT_EQ(ra.warnings, rb.warnings);
  EXPECT_EQ(a.vertices(), b.vertices());
  EXPECT_EQ(a.triangles(), b.triangles());
  ASSERT_EQ(a.samples().size(), b.samples().size());
  for (std::size_t i = 0; i < a.samples().size(); ++i) {
    EXPECT_EQ(a.samples()[i].p_OS, b.samples()[i].p_OS) << i;
    EXPECT_EQ(a.samples()[i].n_O, b.samples()[i].n_O) << i;
    EXPECT_EQ(a.samples()[i].triangle, b.samples()[i].triangle) << i;
  }
}

// What a load did: "ok" or the exception's type and message.
template <typename Fn>
std::string Outcome(Fn&& fn) {
  try {
    fn();
    return "ok";
  } catch (const std::invalid_argument& e) {
    return std::string("invalid_argument: ") + e.what();
  } catch (const std::runtime_error& e) {
    return std::string("runtime_error: ") + e.what();
  } catch (const std::exception& e) {
    return std::string("other: ") + e.what();
  }
}

// Expects a std::runtime_error (not a subclass test: the service maps that type to
// "bad request") whose message contains every part.
template <typename Fn>
void ExpectRuntimeError(Fn&& fn, const std::vector<std::string>& parts) {
  try {
    fn();
    ADD_FAILURE() << "no exception; expected one mentioning '" << parts.front() << "'";
  } catch (const std::invalid_argument& e) {
    ADD_FAILURE() << "invalid_argument: " << e.what();
  } catch (const std::runtime_error& e) {
    for (const std::string& part : parts) {
      EXPECT_TRUE(Contains(e.what(), part)) << "message '" << e.what() << "' lacks '" << part << "'";
    }
  }
}

// ---------------------------------------------------------------------------------

TEST_F(MeshSandboxTest, GoodMeshesGiveTheInProcessModel) {
  const SamplingOptions sampling{500, 7};
  for (const char* file : {"STL/Wuson.stl", "OBJ/WusonOBJ.obj", "OBJ/spider.obj", "PLY/Wuson.ply",
                           "Collada/duck.dae", "glTF2/BoxTextured-glTF/BoxTextured.gltf"}) {
    SCOPED_TRACE(file);
    const std::string path = kModels + file;
    const auto local = ObjectModel::LoadMesh(path, LengthUnit::kMillimetre, sampling, "part");
    const auto boxed = LoadMeshSandboxed(MeshSource::FromFile(path), LengthUnit::kMillimetre,
                                         sampling, "part", TestLimits());
    ExpectSameModel(*local, *boxed);
  }
  const std::string bytes = ReadFile(kModels + "STL/Wuson.stl");
  const auto local = ObjectModel::LoadMeshFromMemory(bytes, "stl", LengthUnit::kCentimetre, sampling);
  const auto boxed = LoadMeshSandboxed(MeshSource::FromBytes(bytes, "stl"), LengthUnit::kCentimetre,
                                       sampling, "", TestLimits());
  ExpectSameModel(*local, *boxed);
  EXPECT_EQ(boxed->report().source, "<memory>.stl");
}

TEST_F(MeshSandboxTest, InvalidFilesGiveTheInProcessErrors) {
  int files = 0;
  for (const fs::directory_entry& entry : fs::directory_iterator(kModels + "invalid")) {
    if (!entry.is_regular_file()) continue;
    ++files;
    const std::string path = entry.path().string();
    SCOPED_TRACE(path);
    const std::string local =
        Outcome([&] { ObjectModel::LoadMesh(path, LengthUnit::kMetre, {100, 1}); });
    const std::string boxed = Outcome([&] {
      LoadMeshSandboxed(MeshSource::FromFile(path), LengthUnit::kMetre, {100, 1}, "", TestLimits());
    });
    EXPECT_EQ(boxed, local);
    if (entry.path().filename() != "malformed2.obj") {  // the one that loads
      EXPECT_TRUE(Contains(boxed, path)) << boxed;
    }
    // The same bytes from memory (the way requests send them).
    const std::string bytes = ReadFile(path);
    const std::string hint = entry.path().extension().string().substr(
        entry.path().extension().empty() ? 0 : 1);
    const std::string local_bytes = Outcome(
        [&] { ObjectModel::LoadMeshFromMemory(bytes, hint, LengthUnit::kMetre, {100, 1}); });
    const std::string boxed_bytes = Outcome([&] {
      LoadMeshSandboxed(MeshSource::FromBytes(bytes, hint), LengthUnit::kMetre, {100, 1}, "",
                        TestLimits());
    });
    EXPECT_EQ(boxed_bytes, local_bytes);
  }
  EXPECT_GE(files, 15);
}

TEST_F(MeshSandboxTest, MemoryErrorsKeepTheirTypeAndMessage) {
  const std::vector<std::pair<std::string, std::string>> inputs = {
      {"OFF\n3000 6 0\n" + std::string(4000, ' '), "off"},  // assimp: Validation failed
      {"v 0 0 0\nv 1 0 0\nv nan 0 0\nf 1 2 3\n", "obj"},    // NaN: invalid_argument
      {"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "obj"},      // only degenerate triangles
      {std::string("PK\x03\x04", 4) + "zip", "3mf"},        // zip refused
      {"", "stl"},                                           // no bytes
      {"solid x\nendsolid x\n", "nosuchformat"},
  };
  for (const auto& [bytes, hint] : inputs) {
    SCOPED_TRACE(hint);
    const std::string local =
        Outcome([&] { ObjectModel::LoadMeshFromMemory(bytes, hint, LengthUnit::kMetre, {10, 1}); });
    const std::string boxed = Outcome([&] {
      LoadMeshSandboxed(MeshSource::FromBytes(bytes, hint), LengthUnit::kMetre, {10, 1}, "obj1",
                        TestLimits());
    });
    EXPECT_NE(local, "ok");
    EXPECT_EQ(boxed, local);
  }
}

TEST_F(MeshSandboxTest, BadSampleCountIsRefusedBeforeAnyChild) {
  MeshSandboxLimits limits = TestLimits();
  limits.parser_path = "/nonexistent/parser";  // would be MeshSandboxUnavailable if started
  try {
    LoadMeshSandboxed(MeshSource::FromBytes("x", "stl"), LengthUnit::kMetre, {-1, 1}, "", limits);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(Contains(e.what(), "<memory>.stl: sample count -1")) << e.what();
  }
}

TEST_F(MeshSandboxTest, AbortingParserGivesTheCrashMessage) {
  MeshSandboxLimits limits = TestLimits();
  limits.parser_path =
      Script("abort.sh", "echo 'parser.cc:12: Parse: Assertion `n > 0` failed.' >&2\nkill -ABRT $$");
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromBytes("solid x", "stl"), LengthUnit::kMetre, {10, 1},
                          "mug", limits);
      },
      {"cannot load mesh '<memory>.stl' for object 'mug': mesh parser crashed (signal 6: Aborted)",
       "Assertion `n > 0` failed."});
  // A real segfault of the same kind of child.
  limits.parser_path = Script("segv.sh", "kill -SEGV $$");
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromFile(kModels + "STL/Wuson.stl"), LengthUnit::kMetre,
                          {10, 1}, "", limits);
      },
      {"cannot load mesh '" + kModels + "STL/Wuson.stl': mesh parser crashed (signal 11: "
       "Segmentation fault)"});
}

TEST_F(MeshSandboxTest, HangingParserIsKilledAtTheWallLimit) {
  MeshSandboxLimits limits = TestLimits();
  limits.wall_seconds = 0.5;
  // It reads nothing, so a large request must not block the parent either; and
  // a descendant holding the pipes open must not keep the parent waiting.
  limits.parser_path = Script("hang.sh", "sleep 120 &\nexec sleep 120");
  const std::string bytes(8 << 20, ' ');
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromBytes(bytes, "obj"), LengthUnit::kMetre, {10, 1},
                          "slow", limits);
      },
      {"for object 'slow': mesh parser exceeded 0.5 s of wall time and was killed"});
}

TEST_F(MeshSandboxTest, CpuLimitIsReported) {
  MeshSandboxLimits limits = TestLimits();
  limits.cpu_seconds = 1;
  // A stand-in that limits itself as the real parser does, then spins.
  limits.parser_path = Script("spin.sh", "ulimit -S -t 1\nwhile :; do :; done");
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromBytes("solid", "stl"), LengthUnit::kMetre, {10, 1}, "",
                          limits);
      },
      {"mesh parser exceeded its CPU limit of 1 s"});
}

// A 353-byte PLY (a fuzzed copy of assimp's own cube.ply) on which assimp 5.2's
// PLY reader spins forever: in process it would hold a worker for good.
const std::string kSpinningPly =
      "ply\n"
      "format ascii 1.0          \n"
      "element vertex 8          \n"
      "property float32 x         \n"
      "property float32 y         \n"
      "property float\x1d\x1d}\x12\xb5/V\\b`\x16\x05" "32 z         \n"
      "element face 6             \n"
      "pr\xe4perty list uint8 int32 vertex_index \n"
      "\x98" "f\xb6" "Bn5\xdcn\x86yC\"end_header\n"
      "0 0 0\n"
      "0 0 1\n"
      "0 1 1\n"
      "0 1 0\n"
      "1 0 0\n"
      "1 0 1\n"
      "1 1 1\n"
      "1 1 0\n"
      "4 0 1 2 3\n"
      "4 7 6 5 4\n"
      "4 0 4 5 1\n"
      "4 1 5 6 2\n"
      "4 2 6 7 3\n"
      "4 3 \x1e 4 0\n";

// Its "end_header" is not a line of its own, as in a PLY cut inside its header
// (the first 44 bytes of assimp's cube_binary.ply): both are refused before
// assimp reads them, so the parser answers at once instead of burning its CPU
// limit (the stand-in above tests that limit).
TEST_F(MeshSandboxTest, SpinningPlyInputsAreRefusedBeforeParsing) {
  ASSERT_EQ(kSpinningPly.size(), 353u);
  const std::string cut = ReadFile(kModels + "PLY/cube_binary.ply").substr(0, 44);
  ASSERT_TRUE(cut.ends_with("comment ")) << cut;
  MeshSandboxLimits limits = TestLimits();
  limits.cpu_seconds = 1;
  for (const std::string* bytes : {&kSpinningPly, &cut}) {
    ExpectRuntimeError(
        [&] {
          LoadMeshSandboxed(MeshSource::FromBytes(*bytes, "ply"), LengthUnit::kMetre, {10, 1}, "fuzzed",
                            limits);
        },
        {"cannot load mesh '<memory>.ply': PLY header is incomplete (no end_header line)"});
  }
  const fs::path file = dir() / "cut.ply";
  std::ofstream(file, std::ios::binary) << cut;
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromFile(file.string()), LengthUnit::kMetre, {10, 1}, "cut", limits);
      },
      {"cannot load mesh '" + file.string() + "': PLY header is incomplete"});
}

// A service shutting down does not wait for a parse: the child is killed.
TEST_F(MeshSandboxTest, CancelledParseKillsTheParser) {
  MeshSandboxLimits limits = TestLimits();  // a 60 s wall limit: never reached here
  limits.parser_path = Script("hang.sh", "sleep 120 &\nexec sleep 120");
  std::atomic<bool> cancel{true};
  const auto expect_cancelled = [&] {
    try {
      LoadMeshSandboxed(MeshSource::FromBytes("solid", "stl"), LengthUnit::kMetre, {10, 1}, "slow", limits,
                        &cancel);
      ADD_FAILURE() << "no exception";
    } catch (const MeshParseCancelled& e) {
      EXPECT_TRUE(Contains(e.what(), "cannot load mesh '<memory>.stl' for object 'slow': mesh parser stopped: "
                                     "the parse was cancelled"))
          << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "not MeshParseCancelled: " << e.what();
    }
  };
  expect_cancelled();  // set before the call
  cancel = false;
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    cancel = true;
  });
  expect_cancelled();  // set while the child runs
  canceller.join();
}

TEST_F(MeshSandboxTest, OversizedOutputIsRefused) {
  MeshSandboxLimits limits = TestLimits();
  limits.max_output_bytes = 1 << 20;
  limits.parser_path = Script("flood.sh", "exec cat /dev/zero");
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromBytes("solid", "stl"), LengthUnit::kMetre, {10, 1}, "",
                          limits);
      },
      {"mesh parser reply exceeds the limit of 1048576 bytes; killed"});
  // The real parser's honest reply for Wuson (~96 kB) under a smaller cap.
  limits = TestLimits();
  limits.max_output_bytes = 50'000;
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromFile(kModels + "STL/Wuson.stl"), LengthUnit::kMetre,
                          {10, 1}, "", limits);
      },
      {"Wuson.stl': mesh parser reply exceeds the limit of 50000 bytes"});
}

TEST_F(MeshSandboxTest, AddressSpaceLimitGivesOutOfMemory) {
  MeshSandboxLimits limits = TestLimits();
  limits.address_space_bytes = 16 << 20;
  const std::string bytes(32 << 20, '#');  // cannot even be read under the limit
  ExpectRuntimeError(
      [&] {
        LoadMeshSandboxed(MeshSource::FromBytes(bytes, "obj"), LengthUnit::kMetre, {10, 1}, "big",
                          limits);
      },
      {"for object 'big': mesh parser ran out of memory (address-space limit 16777216 bytes)"});
}

TEST_F(MeshSandboxTest, BrokenRepliesAreRefused) {
  MeshSandboxLimits limits = TestLimits();
  const MeshSource source = MeshSource::FromBytes("solid", "stl");
  const auto load = [&] { LoadMeshSandboxed(source, LengthUnit::kMetre, {10, 1}, "", limits); };
  limits.parser_path = Script("garbage.sh", "echo garbage-instead-of-a-reply");
  ExpectRuntimeError(load, {"mesh parser sent a malformed reply: reply: bad magic"});
  limits.parser_path = Script("silent.sh", "exit 0");
  ExpectRuntimeError(load, {"mesh parser ended without a reply"});
  limits.parser_path = Script("fails.sh", "echo 'no luck' >&2\nexit 3");
  ExpectRuntimeError(load, {"mesh parser exited with status 3 (stderr: no luck)"});

  // Well-formed replies whose soups are not: FromMeshSoup names the fault.
  const auto reply_script = [&](const std::string& name, const MeshSoup& soup) {
    const fs::path reply = dir() / (name + ".bin");
    std::ofstream(reply, std::ios::binary) << proto::EncodeSoupReply(soup);
    return Script(name + ".sh", "exec cat '" + reply.string() + "'");
  };
  MeshSoup soup;
  soup.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  soup.triangles = {{0, 1, 7}};
  limits.parser_path = reply_script("bad_index", soup);
  try {
    load();
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(Contains(e.what(), "mesh '<memory>.stl': soup triangle 0 indexes vertex 7 of 3"))
        << e.what();
  }
  soup.triangles = {{0, 1, 2}};
  soup.vertices[1].x() = std::numeric_limits<double>::quiet_NaN();
  limits.parser_path = reply_script("nan", soup);
  try {
    load();
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(Contains(e.what(), "soup vertex 1 is [nan, 0, 0], a NaN or infinite coordinate"))
        << e.what();
  }
}

TEST_F(MeshSandboxTest, MissingParserIsUnavailableNotABadMesh) {
  MeshSandboxLimits limits = TestLimits();
  limits.parser_path = "/nonexistent/graspd-mesh-parser";
  try {
    LoadMeshSandboxed(MeshSource::FromBytes("solid", "stl"), LengthUnit::kMetre, {10, 1}, "", limits);
    ADD_FAILURE() << "no exception";
  } catch (const MeshSandboxUnavailable& e) {
    EXPECT_TRUE(Contains(e.what(), "/nonexistent/graspd-mesh-parser")) << e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong type: " << e.what();
  }
}

TEST_F(MeshSandboxTest, ParserIsFoundNextToTheExecutableUnlessOverridden) {
  MeshSandboxLimits limits;
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  if (std::getenv("GRASPD_MESH_PARSER") == nullptr) {
    EXPECT_EQ(FindMeshParser(limits),
              (fs::path(self).parent_path() / "graspd-mesh-parser").string());
  }
  limits.parser_path = "/opt/x/parser";
  EXPECT_EQ(FindMeshParser(limits), "/opt/x/parser");
  // The build puts a copy next to the tests, so the default works here as in graspd.
  if (std::getenv("GRASPD_MESH_PARSER") == nullptr) {
    const auto model = LoadMeshSandboxed(MeshSource::FromFile(kModels + "STL/Wuson.stl"),
                                         LengthUnit::kMetre, {10, 1});
    EXPECT_EQ(model->report().triangles,
              ObjectModel::LoadMesh(kModels + "STL/Wuson.stl", LengthUnit::kMetre, {10, 1})
                  ->report()
                  .triangles);
  }
}

TEST_F(MeshSandboxTest, ConcurrentLoadsGiveIdenticalModels) {
  const std::string bytes = ReadFile(kModels + "OBJ/WusonOBJ.obj");
  const auto reference = ObjectModel::LoadMeshFromMemory(bytes, "obj", LengthUnit::kMetre, {200, 3});
  constexpr int kThreads = 4;
  std::vector<std::shared_ptr<const ObjectModel>> models(kThreads);
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      models[static_cast<std::size_t>(i)] = LoadMeshSandboxed(
          MeshSource::FromBytes(bytes, "obj"), LengthUnit::kMetre, {200, 3}, "", TestLimits());
    });
  }
  for (std::thread& t : threads) t.join();
  for (const auto& model : models) {
    ASSERT_NE(model, nullptr);
    ExpectSameModel(*reference, *model);
  }
}

TEST_F(MeshSandboxTest, LimitsAreValidated) {
  const auto expect_invalid = [](MeshSandboxLimits limits, const std::string& part) {
    try {
      ValidateMeshSandboxLimits(limits);
      ADD_FAILURE() << "accepted; expected '" << part << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_TRUE(Contains(e.what(), part)) << e.what();
    }
  };
  MeshSandboxLimits l;
  ValidateMeshSandboxLimits(l);
  l.address_space_bytes = -1;
  expect_invalid(l, "address_space_bytes -1");
  l = {};
  l.cpu_seconds = 0;
  expect_invalid(l, "cpu_seconds 0");
  l = {};
  l.wall_seconds = std::nan("");
  expect_invalid(l, "wall_seconds nan");
  l = {};
  l.max_output_bytes = 10;
  expect_invalid(l, "max_output_bytes 10");
}

// ---------------------------------------------------------------------------------
// The reply decoder trusts no length.

TEST(MeshParserProtocol, SoupRoundTripsExactly) {
  MeshSoup soup;
  soup.vertices = {{0.1, -0.0, 3e300}, {1, 2, 3}};
  soup.triangles = {{0, 1, 1}, {-5, 7, 2}};  // FromMeshSoup judges the indices, not the codec
  soup.warnings = {"assimp: one", ""};
  const proto::DecodedReply reply = proto::DecodeReply(proto::EncodeSoupReply(soup));
  EXPECT_EQ(reply.status, proto::ReplyStatus::kOk);
  EXPECT_EQ(reply.soup.vertices, soup.vertices);
  EXPECT_TRUE(std::signbit(reply.soup.vertices[0].y()));
  EXPECT_EQ(reply.soup.triangles, soup.triangles);
  EXPECT_EQ(reply.soup.warnings, soup.warnings);
  const proto::DecodedReply error =
      proto::DecodeReply(proto::EncodeErrorReply(proto::ReplyStatus::kInvalidArgument, "bad"));
  EXPECT_EQ(error.status, proto::ReplyStatus::kInvalidArgument);
  EXPECT_EQ(error.message, "bad");
}

TEST(MeshParserProtocol, MalformedRepliesAreRefused) {
  MeshSoup soup;
  soup.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  soup.triangles = {{0, 1, 2}};
  soup.warnings = {"assimp: w"};
  const std::string good = proto::EncodeSoupReply(soup);
  const auto expect_refused = [](const std::string& bytes, const std::string& part) {
    try {
      proto::DecodeReply(bytes);
      ADD_FAILURE() << "accepted; expected '" << part << "'";
    } catch (const std::runtime_error& e) {
      EXPECT_TRUE(Contains(e.what(), part)) << e.what();
    }
  };
  // Every truncation fails (and none reads past the end).
  for (std::size_t n = 0; n < good.size(); ++n) {
    EXPECT_THROW(proto::DecodeReply(good.substr(0, n)), std::runtime_error) << n;
  }
  expect_refused(good + "x", "1 bytes after its end");
  std::string huge = good;
  const std::uint64_t absurd = std::uint64_t{1} << 60;
  std::memcpy(huge.data() + 9, &absurd, sizeof absurd);  // vertex count
  expect_refused(huge, "do not fit");
  std::string many = good;
  const std::uint32_t warnings = 1000;
  std::memcpy(many.data() + 25, &warnings, sizeof warnings);
  expect_refused(many, "1000 warnings");
  std::string status = good;
  status[8] = 9;
  expect_refused(status, "status 9");
}

TEST(MeshParserProtocol, RequestHeaderIsChecked) {
  const std::string header =
      proto::EncodeRequestHeader(proto::ParseKind::kFile, LengthUnit::kMillimetre, "stl", 1234);
  ASSERT_EQ(header.size(), proto::kRequestHeaderBytes);
  const proto::RequestHeader h = proto::DecodeRequestHeader(header, 1 << 20);
  EXPECT_EQ(h.kind, proto::ParseKind::kFile);
  EXPECT_EQ(h.unit, LengthUnit::kMillimetre);
  EXPECT_EQ(h.hint_bytes, 3u);
  EXPECT_EQ(h.payload_bytes, 1234u);
  EXPECT_THROW(proto::DecodeRequestHeader(header, 1000), std::runtime_error);
  std::string bad = header;
  bad[0] = 'X';
  EXPECT_THROW(proto::DecodeRequestHeader(bad, 1 << 20), std::runtime_error);
}

}  // namespace
}  // namespace grasp::service
