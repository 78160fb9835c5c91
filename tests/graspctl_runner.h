#pragma once
// Runs build/bin/graspctl (or $GRASPCTL) as a separate process for CLI tests,
// capturing its exit status, stdout and stderr.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "scratch_dir.h"

namespace grasp::testing {

inline std::filesystem::path GraspctlPath() {
  if (const char* env = std::getenv("GRASPCTL")) return env;
  std::error_code error;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", error);
  return self.parent_path().parent_path() / "bin" / "graspctl";
}

struct CommandRun {
  int status{-1};  ///< exit status, -1 if graspctl did not exit normally
  std::string out, err;
};

inline std::string SlurpFile(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(file), {});
}

/// Runs graspctl with `arguments` (shell words, quote paths yourself); `stdin_path`
/// (optional) is fed to its standard input.
inline CommandRun RunGraspctl(const std::string& arguments, const std::string& stdin_path = "") {
  const std::filesystem::path binary = GraspctlPath();
  CommandRun run;
  if (!std::filesystem::exists(binary)) {
    ADD_FAILURE() << "graspctl not found at " << binary << " (build it or set GRASPCTL)";
    return run;
  }
  const std::filesystem::path out = ScratchDir() / "graspctl.out", err = ScratchDir() / "graspctl.err";
  // Appended piece by piece: GCC 12 warns (falsely, -Wrestrict) on "'" + string.
  std::string command = "'";
  command += binary.string();
  command += "' ";
  command += arguments;
  if (!stdin_path.empty()) command += " <'" + stdin_path + "'";
  command += " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int raw = std::system(command.c_str());
  run.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  run.out = SlurpFile(out);
  run.err = SlurpFile(err);
  return run;
}

inline std::filesystem::path WriteTempFile(const std::string& name, const std::string& text) {
  const std::filesystem::path path = ScratchDir() / name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

}  // namespace grasp::testing
