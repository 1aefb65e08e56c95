#include "paths.hpp"

#include <filesystem>

namespace gait::test {

std::string source_path(const std::string& relative) {
  return (std::filesystem::path(GAIT_SOURCE_DIR) / relative).string();
}

std::string scratch_dir(const std::string& name) {
  const auto dir = std::filesystem::path(GAIT_BINARY_DIR) / "test-scratch" / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

}  // namespace gait::test
