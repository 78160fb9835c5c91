#pragma once
// A folder of the test process's own for the files a test writes.
#include <unistd.h>

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace grasp::testing {

/// A folder of this test process's own under TempDir, removed with everything in
/// it when the process exits (CTest runs test cases as parallel processes).
inline const std::filesystem::path& ScratchDir() {
  struct Dir {
    std::filesystem::path path;
    Dir() : path(std::filesystem::path(::testing::TempDir()) / ("graspd-test." + std::to_string(::getpid()))) {
      std::filesystem::create_directories(path);
    }
    ~Dir() {
      std::error_code ignored;
      std::filesystem::remove_all(path, ignored);
    }
  };
  static const Dir dir;
  return dir.path;
}

}  // namespace grasp::testing
