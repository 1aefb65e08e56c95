#include "paths.hpp"

#include <unistd.h>

#include <filesystem>

namespace gait::test {

std::string source_path(const std::string& relative) {
  return (std::filesystem::path(GAIT_SOURCE_DIR) / relative).string();
}

std::string scratch_dir(const std::string& name) {
  // CTest runs every test case in its own process, several at once: a directory per process
  // keeps one case from clearing the files another case of the same executable is reading.
  const auto dir =
      std::filesystem::path(GAIT_BINARY_DIR) / "test-scratch" / (name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

}  // namespace gait::test
