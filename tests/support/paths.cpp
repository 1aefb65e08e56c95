#include "paths.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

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

std::string shipped_problem_copy(const std::string& problem, const std::string& scratch_name,
                                 const std::string& extra) {
  std::ifstream in(source_path("problems/" + problem));
  std::stringstream text;
  std::string line;
  const std::string relative = "file = \"../data/robots/";
  while (std::getline(in, line)) {
    if (line.rfind(relative, 0) == 0) line = "file = \"" + source_path("data/robots/") + line.substr(relative.size());
    text << line << "\n";
  }
  const std::string path = scratch_dir(scratch_name) + "/" + problem;
  std::ofstream(path) << text.str() << extra;
  return path;
}

}  // namespace gait::test
