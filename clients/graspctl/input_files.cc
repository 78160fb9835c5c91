#include "input_files.h"

#include <cctype>
#include <fstream>
#include <iostream>
#include <iterator>
#include <stdexcept>
#include <string_view>

namespace graspctl {

std::string ReadFile(const std::string& path, const char* what, bool stdin_dash) {
  if (stdin_dash && path == "-") return std::string(std::istreambuf_iterator<char>(std::cin), {});
  std::ifstream file(path, std::ios::binary);
  if (!file) throw std::invalid_argument(std::string("cannot open ") + what + " '" + path + "'");
  return std::string(std::istreambuf_iterator<char>(file), {});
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
