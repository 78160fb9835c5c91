#include "input_files.h"

#include <cctype>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <stdexcept>
#include <string_view>

namespace graspctl {

namespace {
// At most kMaxInputFileBytes of `in`: /dev/zero or an endless pipe must end in
// an error, not in all of memory.
std::string ReadBounded(std::istream& in, const char* what, const std::string& path) {
  std::string out;
  char buffer[1 << 16];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
    out.append(buffer, static_cast<std::size_t>(in.gcount()));
    if (out.size() > kMaxInputFileBytes) {
      throw std::invalid_argument(std::string(what) + " '" + path + "' is larger than " +
                                  std::to_string(kMaxInputFileBytes) + " bytes");
    }
  }
  return out;
}
}  // namespace

std::string ReadFile(const std::string& path, const char* what, bool stdin_dash) {
  if (stdin_dash && path == "-") return ReadBounded(std::cin, what, path);
  // Only regular files: a FIFO would block and a device never end.
  std::error_code error;
  if (std::filesystem::exists(path, error) && !std::filesystem::is_regular_file(path, error)) {
    throw std::invalid_argument(std::string(what) + " '" + path + "' is not a regular file");
  }
  std::ifstream file(path, std::ios::binary);
  if (!file) throw std::invalid_argument(std::string("cannot open ") + what + " '" + path + "'");
  return ReadBounded(file, what, path);
}

std::string NameUploadedFile(const std::string& message, const std::string& path) {
  static constexpr std::string_view kMemory = "<memory>.";  // as grasp::MemoryMeshSource
  std::string out;
  std::size_t from = 0;
  for (std::size_t at = message.find(kMemory); at != std::string::npos; at = message.find(kMemory, from)) {
    std::size_t end = at + kMemory.size();
    while (end < message.size() && std::isalnum(static_cast<unsigned char>(message[end])) != 0) ++end;
    out.append(message, from, at - from).append(path);
    from = end;
  }
  if (from == 0) return message + " (mesh file '" + path + "')";
  return out.append(message, from, std::string::npos);
}

}  // namespace graspctl
