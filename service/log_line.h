#pragma once
// graspd's log: lines on stderr, each "graspd: " + text, written with one call so
// that lines from threads logging at once (workers, the signal thread, start-up
// loads) do not interleave, as `std::cerr << a << b` pieces did.

#include <cstdio>
#include <string>

namespace grasp::service {

inline void WriteLogLine(const std::string& text) {
  const std::string line = "graspd: " + text + "\n";
  std::fwrite(line.data(), 1, line.size(), stderr);
}

}  // namespace grasp::service
