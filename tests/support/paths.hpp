#pragma once
#include <string>

namespace gait::test {
/// Absolute path of a file in the source tree, e.g. source_path("data/robots/mabel.toml").
std::string source_path(const std::string& relative);
/// A fresh empty directory under the build tree for a test's outputs, one per process
/// (BINARY_DIR/test-scratch/NAME-PID).
std::string scratch_dir(const std::string& name);
/// A copy of problems/PROBLEM with its robot path made absolute, plus `extra` appended, in a fresh
/// scratch directory named `scratch_name`: a test can then change the settings it depends on.
std::string shipped_problem_copy(const std::string& problem, const std::string& scratch_name,
                                 const std::string& extra = "");
}  // namespace gait::test
