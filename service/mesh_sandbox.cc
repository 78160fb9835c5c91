#include "mesh_sandbox.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <utility>
#include <vector>

#include "mesh_parser_protocol.h"

extern char** environ;

namespace grasp::service {
namespace {

namespace proto = internal;
using Clock = std::chrono::steady_clock;

constexpr const char* kParserName = "graspd-mesh-parser";
constexpr const char* kParserEnv = "GRASPD_MESH_PARSER";
// stderr of the child kept for messages (its last line is usually the assert).
constexpr std::size_t kStderrKeep = 4096;
constexpr std::size_t kReadChunk = 64 * 1024;
// Without a pidfd to poll for the child's exit, how often to look.
constexpr int kExitPollMs = 10;
// How often a parse with a cancel flag looks at it.
constexpr int kCancelPollMs = 20;

std::string ErrnoText(int error) {
  char buffer[256];
  return strerror_r(error, buffer, sizeof buffer);  // GNU strerror_r: thread-safe
}

// An owned file descriptor.
class UniqueFd {
 public:
  UniqueFd() = default;
  explicit UniqueFd(int fd) : fd_(fd) {}
  ~UniqueFd() { Reset(); }
  UniqueFd(UniqueFd&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}
  UniqueFd& operator=(UniqueFd&& other) noexcept {
    if (this != &other) {
      Reset();
      fd_ = std::exchange(other.fd_, -1);
    }
    return *this;
  }
  int get() const { return fd_; }
  bool open() const { return fd_ >= 0; }
  void Reset() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
  }

 private:
  int fd_{-1};
};

[[noreturn]] void Unavailable(const std::string& what, int error) {
  throw MeshSandboxUnavailable("mesh parser unavailable: " + what + ": " + ErrnoText(error));
}

// The child's ends are dup2'ed onto 0, 1 and 2; one already there would lose its
// place, so keep every descriptor above them (close-on-exec, as all of ours).
UniqueFd AboveStdio(int fd) {
  if (fd >= 3) return UniqueFd(fd);
  const int moved = fcntl(fd, F_DUPFD_CLOEXEC, 3);
  const int error = errno;
  close(fd);
  if (moved < 0) Unavailable("fcntl(F_DUPFD_CLOEXEC)", error);
  return UniqueFd(moved);
}

void SetNonBlocking(int fd) {
  const int flags = fcntl(fd, F_GETFL);
  if (flags < 0 || fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0) Unavailable("fcntl(O_NONBLOCK)", errno);
}

// A spawned child that is always reaped: killed first if it still runs.
class ChildProcess {
 public:
  explicit ChildProcess(pid_t pid) : pid_(pid) {
    pidfd_ = UniqueFd(static_cast<int>(syscall(SYS_pidfd_open, pid, 0)));
  }
  ~ChildProcess() {
    if (!reaped_) {
      Kill();
      Wait(0);
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  int pidfd() const { return pidfd_.get(); }
  bool reaped() const { return reaped_; }
  /// waitpid with `options`; true once reaped.
  bool Wait(int options) {
    if (reaped_) return true;
    for (;;) {
      int status = 0;
      rusage usage{};
      const pid_t got = wait4(pid_, &status, options, &usage);
      if (got == pid_) {
        reaped_ = true;
        status_known_ = true;
        status_ = status;
        cpu_seconds_ = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                       1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
        return true;
      }
      if (got == 0) return false;
      if (errno == EINTR) continue;
      // ECHILD: someone set SIGCHLD to SIG_IGN, so the kernel reaped it.
      reaped_ = true;
      return true;
    }
  }
  // The child leads its own process group: this takes its descendants too.
  void Kill() {
    kill(-pid_, SIGKILL);
    kill(pid_, SIGKILL);
  }
  bool status_known() const { return status_known_; }
  int status() const { return status_; }
  double cpu_seconds() const { return cpu_seconds_; }

 private:
  pid_t pid_;
  UniqueFd pidfd_;
  bool reaped_{false};
  bool status_known_{false};
  int status_{0};
  double cpu_seconds_{0.0};
};

struct RunResult {
  enum class End { kExited, kWallTime, kOutputTooLarge, kCancelled } end{End::kExited};
  bool status_known{false};
  int status{0};
  double cpu_seconds{0.0};
  std::string out;
  std::string err;
};

// Keeps the tail of the child's stderr.
void AppendTail(std::string* tail, const char* data, std::size_t size) {
  tail->append(data, size);
  if (tail->size() > 2 * kStderrKeep) tail->erase(0, tail->size() - kStderrKeep);
}

// Reads what `fd` has; closes it at its end. Returns the bytes read.
std::size_t ReadSome(UniqueFd* fd, std::string* sink, bool tail_only) {
  char buffer[kReadChunk];
  std::size_t total = 0;
  for (;;) {
    const ssize_t n = read(fd->get(), buffer, sizeof buffer);
    if (n > 0) {
      if (tail_only) {
        AppendTail(sink, buffer, static_cast<std::size_t>(n));
      } else {
        sink->append(buffer, static_cast<std::size_t>(n));
      }
      total += static_cast<std::size_t>(n);
      if (!tail_only) return total;  // let the caller check the output cap
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return total;
    fd->Reset();  // end of file, or an error: nothing more will come
    return total;
  }
}

RunResult RunParser(const std::string& parser, const MeshSandboxLimits& limits,
                    const std::array<std::string_view, 3>& request, const std::atomic<bool>* cancel) {
  int pair[2];
  if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, pair) != 0) Unavailable("socketpair", errno);
  // The request goes over a socket, not a pipe: send(MSG_NOSIGNAL) to a child
  // that died early gives EPIPE instead of a SIGPIPE that would kill graspd.
  UniqueFd in_parent(pair[0]);
  UniqueFd in_child = AboveStdio(pair[1]);
  int out_pipe[2];
  if (pipe2(out_pipe, O_CLOEXEC) != 0) Unavailable("pipe2", errno);
  UniqueFd out_parent(out_pipe[0]);
  UniqueFd out_child = AboveStdio(out_pipe[1]);
  int err_pipe[2];
  if (pipe2(err_pipe, O_CLOEXEC) != 0) Unavailable("pipe2", errno);
  UniqueFd err_parent(err_pipe[0]);
  UniqueFd err_child = AboveStdio(err_pipe[1]);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, in_child.get(), STDIN_FILENO);
  posix_spawn_file_actions_adddup2(&actions, out_child.get(), STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, err_child.get(), STDERR_FILENO);
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 34))
  // Descriptors other code opened without close-on-exec (DDS sockets, say).
  posix_spawn_file_actions_addclosefrom_np(&actions, 3);
#endif
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none;
  sigemptyset(&none);
  sigset_t all;
  sigfillset(&all);
  // graspd blocks SIGINT/SIGTERM in every thread and the mask is inherited; the
  // child needs SIGXCPU (its CPU limit) delivered and nothing ignored. Its own
  // process group keeps a terminal's Ctrl-C for graspd, which kills the child.
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setsigdefault(&attr, &all);
  posix_spawnattr_setpgroup(&attr, 0);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF |
                                      POSIX_SPAWN_SETPGROUP);
  const std::string as_text = std::to_string(limits.address_space_bytes);
  const std::string cpu_text = std::to_string(limits.cpu_seconds);
  std::vector<char*> argv = {const_cast<char*>(parser.c_str()),
                             const_cast<char*>("--address-space-bytes"),
                             const_cast<char*>(as_text.c_str()),
                             const_cast<char*>("--cpu-seconds"),
                             const_cast<char*>(cpu_text.c_str()), nullptr};
  const Clock::time_point start = Clock::now();
  pid_t pid = -1;
  const int spawn_error = posix_spawn(&pid, parser.c_str(), &actions, &attr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (spawn_error != 0) Unavailable("cannot start '" + parser + "'", spawn_error);
  ChildProcess child(pid);
  in_child.Reset();
  out_child.Reset();
  err_child.Reset();
  SetNonBlocking(in_parent.get());
  SetNonBlocking(out_parent.get());
  SetNonBlocking(err_parent.get());

  const Clock::time_point deadline =
      start + std::chrono::duration_cast<Clock::duration>(
                  std::chrono::duration<double>(limits.wall_seconds));
  RunResult result;
  std::size_t segment = 0;
  std::size_t offset = 0;
  const auto output_too_large = [&] {
    return result.out.size() > static_cast<std::size_t>(limits.max_output_bytes);
  };
  for (;;) {
    if (child.Wait(WNOHANG)) {
      // Gone: take what its pipes still hold (never wait for their end, which a
      // descendant holding them could delay forever).
      if (out_parent.open()) {
        while (out_parent.open() && ReadSome(&out_parent, &result.out, false) > 0 &&
               !output_too_large()) {
        }
      }
      if (err_parent.open()) ReadSome(&err_parent, &result.err, true);
      if (output_too_large()) result.end = RunResult::End::kOutputTooLarge;
      break;
    }
    if (cancel != nullptr && cancel->load()) {
      result.end = RunResult::End::kCancelled;
      break;
    }
    const Clock::time_point now = Clock::now();
    if (now >= deadline) {
      result.end = RunResult::End::kWallTime;
      break;
    }
    std::array<pollfd, 4> fds{};
    nfds_t count = 0;
    int in_at = -1;
    int out_at = -1;
    int err_at = -1;
    if (in_parent.open()) {
      in_at = static_cast<int>(count);
      fds[count++] = {in_parent.get(), POLLOUT, 0};
    }
    if (out_parent.open()) {
      out_at = static_cast<int>(count);
      fds[count++] = {out_parent.get(), POLLIN, 0};
    }
    if (err_parent.open()) {
      err_at = static_cast<int>(count);
      fds[count++] = {err_parent.get(), POLLIN, 0};
    }
    if (child.pidfd() >= 0) fds[count++] = {child.pidfd(), POLLIN, 0};
    const auto left_ms =
        std::chrono::ceil<std::chrono::milliseconds>(deadline - now).count();
    int timeout_ms = static_cast<int>(std::min<std::int64_t>(left_ms, 60'000));
    if (child.pidfd() < 0) timeout_ms = std::min(timeout_ms, kExitPollMs);
    if (cancel != nullptr) timeout_ms = std::min(timeout_ms, kCancelPollMs);
    const int ready = poll(fds.data(), count, timeout_ms);
    if (ready < 0) {
      if (errno == EINTR) continue;
      Unavailable("poll", errno);
    }
    if (in_at >= 0 && fds[in_at].revents != 0) {
      if ((fds[in_at].revents & (POLLERR | POLLHUP)) != 0) {
        in_parent.Reset();  // the child stopped reading; its reply says why
      } else {
        const std::string_view part = request[segment].substr(offset);
        const ssize_t n = part.empty() ? 0
                                       : send(in_parent.get(), part.data(), part.size(),
                                              MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n >= 0) {
          offset += static_cast<std::size_t>(n);
          while (segment < request.size() && offset >= request[segment].size()) {
            ++segment;
            offset = 0;
          }
          if (segment == request.size()) in_parent.Reset();  // all sent: the child sees EOF
        } else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
          in_parent.Reset();  // EPIPE, ECONNRESET: the child is gone or closed stdin
        }
      }
    }
    if (out_at >= 0 && fds[out_at].revents != 0) {
      ReadSome(&out_parent, &result.out, false);
      if (output_too_large()) {
        result.end = RunResult::End::kOutputTooLarge;
        break;
      }
    }
    if (err_at >= 0 && fds[err_at].revents != 0) ReadSome(&err_parent, &result.err, true);
  }
  if (!child.reaped()) {
    child.Kill();
    child.Wait(0);
  }
  result.status_known = child.status_known();
  result.status = child.status();
  result.cpu_seconds = child.cpu_seconds();
  return result;
}

std::string FormatSeconds(double seconds) {
  std::string text = std::to_string(seconds);
  while (text.size() > 1 && text.back() == '0') text.pop_back();
  if (!text.empty() && text.back() == '.') text.pop_back();
  return text;
}

// The child's last stderr line, printable, for the message.
std::string StderrNote(const std::string& err) {
  std::string text = err;
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r' || text.back() == ' ')) {
    text.pop_back();
  }
  const std::size_t newline = text.find_last_of('\n');
  if (newline != std::string::npos) text.erase(0, newline + 1);
  if (text.empty()) return "";
  constexpr std::size_t kMaxNote = 400;
  if (text.size() > kMaxNote) text = "..." + text.substr(text.size() - kMaxNote);
  for (char& c : text) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) == 0x7f) c = '?';
  }
  return " (stderr: " + text + ")";
}

}  // namespace

void ValidateMeshSandboxLimits(const MeshSandboxLimits& l) {
  const auto fail = [](const std::string& field, const std::string& value, const char* rule) {
    throw std::invalid_argument("mesh sandbox limit " + field + " " + value + " " + rule);
  };
  if (l.address_space_bytes < 0) {
    fail("address_space_bytes", std::to_string(l.address_space_bytes), "must be >= 0 (0: none)");
  }
  if (l.cpu_seconds < 1 || l.cpu_seconds > 86400) {
    fail("cpu_seconds", std::to_string(l.cpu_seconds), "must be in 1..86400");
  }
  if (!std::isfinite(l.wall_seconds) || !(l.wall_seconds > 0.0) || l.wall_seconds > 86400.0) {
    fail("wall_seconds", FormatSeconds(l.wall_seconds), "must be in (0, 86400]");
  }
  if (l.max_output_bytes < 64) {
    fail("max_output_bytes", std::to_string(l.max_output_bytes), "must be >= 64");
  }
}

MeshSource MeshSource::FromBytes(std::string_view bytes, std::string format_hint) {
  MeshSource source;
  source.bytes = bytes;
  source.format_hint = std::move(format_hint);
  return source;
}

MeshSource MeshSource::FromFile(std::string path) {
  MeshSource source;
  source.is_file = true;
  source.path = std::move(path);
  return source;
}

std::string MeshSource::Describe() const { return is_file ? path : MemoryMeshSource(format_hint); }

std::string FindMeshParser(const MeshSandboxLimits& limits) {
  if (!limits.parser_path.empty()) return limits.parser_path;
  if (const char* env = std::getenv(kParserEnv); env != nullptr && *env != '\0') return env;
  std::error_code error;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", error);
  if (error) {
    throw MeshSandboxUnavailable(std::string("mesh parser unavailable: cannot read /proc/self/exe (") +
                                 error.message() + "); set " + kParserEnv);
  }
  return (self.parent_path() / kParserName).string();
}

MeshSoup ParseMeshInSandbox(const MeshSource& source, LengthUnit unit,
                            const MeshSandboxLimits& limits, const std::string& name,
                            const std::atomic<bool>* cancel) {
  ValidateMeshSandboxLimits(limits);
  const std::string described = source.Describe();
  const std::string what = "cannot load mesh '" + described + "'" +
                           (name.empty() ? std::string() : " for object '" + name + "'") +
                           ": mesh parser ";
  if (!source.is_file && source.format_hint.size() > proto::kMaxHintBytes) {
    throw std::invalid_argument("mesh '" + described + "': format hint longer than " +
                                std::to_string(proto::kMaxHintBytes) + " characters");
  }
  const std::string parser = FindMeshParser(limits);
  if (access(parser.c_str(), X_OK) != 0) {
    Unavailable("'" + parser + "' is not an executable (set " + std::string(kParserEnv) + ")",
                errno);
  }
  const std::string_view payload = source.is_file ? std::string_view(source.path) : source.bytes;
  const std::string header = proto::EncodeRequestHeader(
      source.is_file ? proto::ParseKind::kFile : proto::ParseKind::kBytes, unit,
      source.is_file ? std::string_view() : std::string_view(source.format_hint), payload.size());
  const std::string_view hint =
      source.is_file ? std::string_view() : std::string_view(source.format_hint);
  const RunResult run = RunParser(parser, limits, {header, hint, payload}, cancel);

  switch (run.end) {
    case RunResult::End::kCancelled:
      throw MeshParseCancelled(what + "stopped: the parse was cancelled");
    case RunResult::End::kWallTime:
      throw std::runtime_error(what + "exceeded " + FormatSeconds(limits.wall_seconds) +
                               " s of wall time and was killed");
    case RunResult::End::kOutputTooLarge:
      throw std::runtime_error(what + "reply exceeds the limit of " +
                               std::to_string(limits.max_output_bytes) + " bytes; killed");
    case RunResult::End::kExited:
      break;
  }
  if (run.status_known && WIFSIGNALED(run.status)) {
    const int sig = WTERMSIG(run.status);
    // SIGXCPU at the soft limit; SIGKILL at the hard one (a second later) if the
    // child caught SIGXCPU. CPU accounting is by ticks, hence the margin.
    if (sig == SIGXCPU || (sig == SIGKILL && run.cpu_seconds >= limits.cpu_seconds - 0.1)) {
      throw std::runtime_error(what + "exceeded its CPU limit of " +
                               std::to_string(limits.cpu_seconds) + " s");
    }
    const char* description = sigdescr_np(sig);
    throw std::runtime_error(what + "crashed (signal " + std::to_string(sig) + ": " +
                             (description != nullptr ? description : "unknown") + ")" +
                             StderrNote(run.err));
  }
  if (run.status_known && WIFEXITED(run.status) && WEXITSTATUS(run.status) != 0) {
    throw std::runtime_error(what + "exited with status " +
                             std::to_string(WEXITSTATUS(run.status)) + StderrNote(run.err));
  }
  if (run.out.empty()) throw std::runtime_error(what + "ended without a reply" + StderrNote(run.err));
  proto::DecodedReply reply;
  try {
    reply = proto::DecodeReply(run.out);
  } catch (const std::exception& e) {
    throw std::runtime_error(what + "sent a malformed reply: " + e.what());
  }
  switch (reply.status) {
    case proto::ReplyStatus::kOk:
      return std::move(reply.soup);
    case proto::ReplyStatus::kInvalidArgument:
      throw std::invalid_argument(reply.message);
    case proto::ReplyStatus::kOutOfMemory:
      throw std::runtime_error(what + "ran out of memory (address-space limit " +
                               std::to_string(limits.address_space_bytes) + " bytes)");
    case proto::ReplyStatus::kRuntimeError:
      break;
  }
  throw std::runtime_error(reply.message);
}

std::shared_ptr<const ObjectModel> LoadMeshSandboxed(const MeshSource& source, LengthUnit unit,
                                                     const SamplingOptions& sampling,
                                                     const std::string& name,
                                                     const MeshSandboxLimits& limits,
                                                     const std::atomic<bool>* cancel) {
  const std::string described = source.Describe();
  CheckSamplingOptions(sampling, described);  // before a child is started for nothing
  return ObjectModel::FromMeshSoup(ParseMeshInSandbox(source, unit, limits, name, cancel), described,
                                   sampling, name);
}

}  // namespace grasp::service
