#include "harness.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <iostream>
#include <iterator>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <gtest/gtest.h>

#include "graspd.h"
#include "grasp/dds_entities.h"
#include "grasp/graspd_topics.h"
#include "grasp/wire_codec.h"

extern char** environ;

namespace grasp::testing {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string ReadWhole(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

int NextSerial() {
  static std::atomic<int> serial{0};
  return serial++;
}

}  // namespace

std::string ProjectDdsUri() {
  return "file://" + (fs::path(GRASPD_SOURCE_DIR) / "deploy" / "cyclonedds-loopback.xml").string();
}

void UseProjectDdsConfig() {
  const std::string uri = ProjectDdsUri();
  if (setenv("CYCLONEDDS_URI", uri.c_str(), 1) != 0) throw std::runtime_error("setenv CYCLONEDDS_URI failed");
}

TempDir::TempDir() {
  std::string pattern = (fs::temp_directory_path() / "graspd-it-XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

fs::path TempDir::Write(const std::string& name, const std::string& content) const {
  const fs::path file = path_ / name;
  std::ofstream out(file, std::ios::binary);
  out << content;
  if (!out) throw std::runtime_error("cannot write " + file.string());
  return file;
}

ChildProcess::ChildProcess(std::vector<std::string> argv, const std::string& log_name) {
  log_path_ = fs::temp_directory_path() /
              ("graspd-it-" + std::to_string(getpid()) + "-" + std::to_string(NextSerial()) + "-" + log_name + ".log");
  // Everything the child needs is built before fork: after it, only
  // async-signal-safe calls are allowed in a multithreaded parent.
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e) {
    if (std::strncmp(*e, "CYCLONEDDS_URI=", 15) != 0) env.emplace_back(*e);
  }
  env.push_back("CYCLONEDDS_URI=" + ProjectDdsUri());
  std::vector<char*> c_argv, c_env;
  for (std::string& a : argv) c_argv.push_back(a.data());
  c_argv.push_back(nullptr);
  for (std::string& e : env) c_env.push_back(e.data());
  c_env.push_back(nullptr);
  const int log_fd = open(log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log_fd < 0) throw std::runtime_error("cannot create " + log_path_.string());
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    close(log_fd);
    throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  }
  if (pid == 0) {
    // Dies with the test process, even if that one crashes or is killed.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);
    const int null_fd = open("/dev/null", O_RDONLY);
    if (null_fd >= 0) dup2(null_fd, STDIN_FILENO);
    dup2(log_fd, STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    execve(c_argv[0], c_argv.data(), c_env.data());
    _exit(127);
  }
  close(log_fd);
  pid_ = pid;
}

ChildProcess::~ChildProcess() {
  if (running()) {
    kill(pid_, SIGKILL);
    int status = 0;
    while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    status_ = status;
  }
  if (::testing::Test::HasFailure() || std::uncaught_exceptions() > 0) {
    std::cerr << "---- log of pid " << pid_ << " (" << log_path_.string() << ") ----\n" << Log() << "----\n";
  }
  std::error_code ec;
  fs::remove(log_path_, ec);
}

void ChildProcess::Signal(int signal) const {
  if (!status_) kill(pid_, signal);
}

std::optional<int> ChildProcess::WaitExit(std::chrono::milliseconds timeout) {
  if (status_) return status_;
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    int status = 0;
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      status_ = status;
      return status_;
    }
    if (Clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

std::string ChildProcess::Log() const { return ReadWhole(log_path_); }

std::string GraspdPath() { return GRASPD_BIN; }
std::string GraspctlPath() { return GRASPCTL_BIN; }

std::unique_ptr<ChildProcess> StartGraspd(int domain, const std::vector<std::string>& extra) {
  std::vector<std::string> argv{GraspdPath(), "--domain", std::to_string(domain)};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return std::make_unique<ChildProcess>(argv, "graspd");
}

CommandResult RunGraspctl(const std::vector<std::string>& args, std::chrono::milliseconds limit) {
  std::vector<std::string> argv{GraspctlPath()};
  argv.insert(argv.end(), args.begin(), args.end());
  // The shell's redirections keep stdout and stderr apart (ChildProcess's log
  // takes both); the arguments are single-quoted.
  TempDir dir;
  const fs::path out = dir.path() / "out", err = dir.path() / "err";
  std::string command = "exec";
  for (const std::string& a : argv) {
    std::string quoted = "'";
    for (const char c : a) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    command += " " + quoted + "'";
  }
  command += " >'" + out.string() + "' 2>'" + err.string() + "'";
  ChildProcess child({"/bin/sh", "-c", command}, "graspctl");
  CommandResult result;
  const std::optional<int> status = child.WaitExit(limit);
  if (status && WIFEXITED(*status)) result.exit_code = WEXITSTATUS(*status);
  result.out = ReadWhole(out);
  result.err = ReadWhole(err);
  return result;
}

std::string CubeStl(double size) {
  // Corners of the cube, and its 12 triangles wound counter-clockwise seen from outside.
  const double s = size;
  const double v[8][3] = {{0, 0, 0}, {s, 0, 0}, {s, s, 0}, {0, s, 0}, {0, 0, s}, {s, 0, s}, {s, s, s}, {0, s, s}};
  const int t[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                        {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  std::ostringstream stl;
  stl << "solid cube\n";
  for (const auto& tri : t) {
    stl << " facet normal 0 0 0\n  outer loop\n";
    for (const int k : tri) stl << "   vertex " << v[k][0] << " " << v[k][1] << " " << v[k][2] << "\n";
    stl << "  endloop\n endfacet\n";
  }
  stl << "endsolid cube\n";
  return stl.str();
}

struct ReplySpy::Impl {
  explicit Impl(int domain)
      : participant(static_cast<dds_domainid_t>(domain)),
        plan_topic(participant, &graspd_PlanReply_desc, graspd_TOPIC_PLAN_REPLY, dds::RequestReplyQos()),
        object_topic(participant, &graspd_ObjectReply_desc, graspd_TOPIC_OBJECT_REPLY, dds::RequestReplyQos()),
        request_topic(participant, &graspd_PlanRequest_desc, graspd_TOPIC_PLAN_REQUEST, dds::RequestReplyQos()),
        plan_reader(participant, plan_topic, dds::RequestReplyQos()),
        object_reader(participant, object_topic, dds::RequestReplyQos()),
        request_writer(participant, request_topic, dds::RequestReplyQos()) {}

  template <typename Sample>
  void DrainReader(const dds::Reader<Sample>& reader) {
    for (;;) {
      const dds::LoanedSamples<Sample> samples = reader.Take(64);
      if (samples.empty()) return;
      for (int i = 0; i < samples.size(); ++i) {
        if (!samples.info(i).valid_data) continue;
        const Sample& s = samples[i];
        replies[{wire::ToId16(s.client_id), s.request_id}].push_back(wire::DecodeStatus(s.status));
      }
    }
  }

  dds::Participant participant;
  dds::Topic plan_topic, object_topic, request_topic;
  dds::Reader<graspd_PlanReply> plan_reader;
  dds::Reader<graspd_ObjectReply> object_reader;
  dds::Writer<graspd_PlanRequest> request_writer;
  std::map<Key, std::vector<ReplyStatus>> replies;
};

ReplySpy::ReplySpy(int domain) : impl_(std::make_unique<Impl>(domain)) {}
ReplySpy::~ReplySpy() = default;

bool ReplySpy::WaitForService(std::chrono::milliseconds timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  while (impl_->plan_reader.MatchedWriters() == 0 || impl_->object_reader.MatchedWriters() == 0 ||
         impl_->request_writer.MatchedReaders() == 0) {
    if (Clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

Id16 ReplySpy::id() const { return impl_->participant.guid(); }

void ReplySpy::SendRawPlanRequest(std::uint64_t request_id, const PlanCall& call,
                                  const std::function<void(graspd_PlanRequest&)>& tamper) {
  const wire::PlanRequestEncoder encoder(id(), request_id, call);
  graspd_PlanRequest sample = encoder.sample();  // shallow: sequences point into the encoder
  tamper(sample);
  impl_->request_writer.Write(sample);
}

void ReplySpy::Drain() {
  impl_->DrainReader(impl_->plan_reader);
  impl_->DrainReader(impl_->object_reader);
}

void ReplySpy::WaitForReplies(const Id16& client, std::size_t expected, std::chrono::milliseconds timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    Drain();
    if (CountTo(client) >= expected || Clock::now() >= deadline) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

std::map<std::uint64_t, std::vector<ReplyStatus>> ReplySpy::RepliesTo(const Id16& client) const {
  std::map<std::uint64_t, std::vector<ReplyStatus>> out;
  for (const auto& [key, statuses] : impl_->replies) {
    if (key.first == client) out[key.second] = statuses;
  }
  return out;
}

std::size_t ReplySpy::CountTo(const Id16& client) const {
  std::size_t n = 0;
  for (const auto& [key, statuses] : impl_->replies) {
    if (key.first == client) n += statuses.size();
  }
  return n;
}

}  // namespace grasp::testing
