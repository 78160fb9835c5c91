// graspd-mesh-parser: parses one mesh with assimp for graspd, in a process of its
// own, so that an input assimp does not survive (an abort from one of its
// asserts, a crash, a loop, a huge allocation) costs this process and not graspd.
//
// Reads one request from stdin and writes one reply to stdout (see
// mesh_parser_protocol.h). Before reading it limits itself:
//   --address-space-bytes N   RLIMIT_AS (0: unlimited)
//   --cpu-seconds S           RLIMIT_CPU: SIGXCPU after S s, SIGKILL a second later
// and it writes no files, starts no processes and dumps no core.
// Exit status: 0 when a reply (mesh or error) was written, 2 for bad arguments or
// a bad request, 1 when the reply could not be written.
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <new>
#include <stdexcept>
#include <string>
#include <string_view>

#include "grasp/object_model.h"
#include "mesh_parser_protocol.h"

namespace {

namespace proto = grasp::service::internal;

// Requests larger than this cannot come from graspd (its mesh limit is 16 MiB).
constexpr std::uint64_t kMaxPayloadBytes = std::uint64_t{1} << 30;

void SetLimit(int resource, rlim_t soft, rlim_t hard, const char* name) {
  const rlimit limit{soft, hard};
  if (setrlimit(resource, &limit) != 0) {
    throw std::runtime_error(std::string("setrlimit(") + name + "): " + std::strerror(errno));
  }
}

std::uint64_t ParseCount(std::string_view flag, const char* text) {
  const std::string_view digits(text);
  std::uint64_t value = 0;
  const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  if (digits.empty() || ec != std::errc() || ptr != digits.data() + digits.size()) {
    throw std::invalid_argument(std::string(flag) + " '" + std::string(digits) +
                                "' is not a non-negative integer");
  }
  return value;
}

// Reads exactly `count` bytes from stdin into `out`; false at an early end.
bool ReadExactly(std::size_t count, std::string* out) {
  out->resize(count);
  std::size_t done = 0;
  while (done < count) {
    const ssize_t n = read(STDIN_FILENO, out->data() + done, count - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

bool WriteAll(std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = write(STDOUT_FILENO, bytes.data(), bytes.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

std::string Parse(const proto::ParseRequest& request) {
  try {
    const grasp::MeshSoup soup =
        request.kind == proto::ParseKind::kFile
            ? grasp::ReadMeshSoup(request.payload, request.unit)
            : grasp::ReadMeshSoupFromMemory(request.payload, request.format_hint, request.unit);
    return proto::EncodeSoupReply(soup);
  } catch (const std::invalid_argument& e) {
    return proto::EncodeErrorReply(proto::ReplyStatus::kInvalidArgument, e.what());
  } catch (const std::bad_alloc& e) {
    return proto::EncodeErrorReply(proto::ReplyStatus::kOutOfMemory, e.what());
  } catch (const std::exception& e) {
    return proto::EncodeErrorReply(proto::ReplyStatus::kRuntimeError, e.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::uint64_t address_space_bytes = 0;
  std::uint64_t cpu_seconds = 0;
  proto::ParseRequest request;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string_view flag(argv[i]);
      if (i + 1 >= argc) throw std::invalid_argument(std::string(flag) + " needs a value");
      if (flag == "--address-space-bytes") {
        address_space_bytes = ParseCount(flag, argv[++i]);
      } else if (flag == "--cpu-seconds") {
        cpu_seconds = ParseCount(flag, argv[++i]);
      } else {
        throw std::invalid_argument("unknown option '" + std::string(flag) + "'");
      }
    }
    // Die with graspd rather than parse on for nobody.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    SetLimit(RLIMIT_CORE, 0, 0, "RLIMIT_CORE");  // an abort must not write a core file
    SetLimit(RLIMIT_FSIZE, 0, 0, "RLIMIT_FSIZE");
    SetLimit(RLIMIT_NPROC, 0, 0, "RLIMIT_NPROC");
    if (address_space_bytes > 0) {
      SetLimit(RLIMIT_AS, address_space_bytes, address_space_bytes, "RLIMIT_AS");
    }
    if (cpu_seconds > 0) SetLimit(RLIMIT_CPU, cpu_seconds, cpu_seconds + 1, "RLIMIT_CPU");

    std::string header;
    if (!ReadExactly(proto::kRequestHeaderBytes, &header)) {
      throw std::invalid_argument("request: stdin ended inside the header");
    }
    const proto::RequestHeader h = proto::DecodeRequestHeader(header, kMaxPayloadBytes);
    request.kind = h.kind;
    request.unit = h.unit;
    if (!ReadExactly(h.hint_bytes, &request.format_hint) ||
        !ReadExactly(static_cast<std::size_t>(h.payload_bytes), &request.payload)) {
      throw std::invalid_argument("request: stdin ended before " +
                                  std::to_string(h.payload_bytes) + " payload bytes");
    }
  } catch (const std::bad_alloc& e) {
    // The address-space limit can be below the request's own size.
    return WriteAll(proto::EncodeErrorReply(proto::ReplyStatus::kOutOfMemory, e.what())) ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "graspd-mesh-parser: " << e.what() << "\n";
    return 2;
  }
  return WriteAll(Parse(request)) ? 0 : 1;
}
