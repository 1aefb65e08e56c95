#pragma once
#include <string>

namespace gait::test {
/// Absolute path of a file in the source tree, e.g. source_path("data/robots/mabel.toml").
std::string source_path(const std::string& relative);
/// A fresh empty directory under the build tree for a test's outputs, one per process
/// (BINARY_DIR/test-scratch/NAME-PID).
std::string scratch_dir(const std::string& name);
}  // namespace gait::test
