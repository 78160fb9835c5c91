#pragma once
// How values are printed in the core's messages and names: the shortest text
// that reads back to the same double, so a user sees exactly the value that was
// rejected, without float noise (0.3, not 0.29999999999999999).

#include <charconv>
#include <string>

#include <Eigen/Core>

namespace grasp::internal {

inline std::string FormatNumber(double value) {
  char buffer[32];
  const std::to_chars_result result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

inline std::string FormatVector(const Eigen::Vector3d& v) {
  std::string out = "[";
  out += FormatNumber(v.x());
  out += ", ";
  out += FormatNumber(v.y());
  out += ", ";
  out += FormatNumber(v.z());
  out += "]";
  return out;
}

}  // namespace grasp::internal
