#include "input_files.h"

#include <fstream>
#include <iostream>
#include <iterator>
#include <stdexcept>

namespace graspctl {

std::string ReadFile(const std::string& path, const char* what, bool stdin_dash) {
  if (stdin_dash && path == "-") return std::string(std::istreambuf_iterator<char>(std::cin), {});
  std::ifstream file(path, std::ios::binary);
  if (!file) throw std::invalid_argument(std::string("cannot open ") + what + " '" + path + "'");
  return std::string(std::istreambuf_iterator<char>(file), {});
}

}  // namespace graspctl
