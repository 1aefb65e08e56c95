#pragma once
/// Error types of gait. Each maps to one sysexits.h-style process exit code so that the CLI
/// (and scripts driving it) can tell bad input from internal failure.
#include <stdexcept>
#include <string>

namespace gait {

/// Process exit codes, documented in README.md ("Exit codes").
enum class ExitCode : int {
  ok = 0,
  failure = 1,         ///< the job ran but its result failed a check (e.g. solver did not converge)
  usage = 64,          ///< bad command line
  data_error = 65,     ///< an input file is malformed or non-physical
  no_input = 66,       ///< an input file does not exist or cannot be opened
  software = 70,       ///< internal error (a bug)
  cant_create = 73,    ///< an output file cannot be created
  io_error = 74,       ///< reading or writing failed part-way
  config_error = 78,   ///< options are inconsistent (e.g. an unknown solver)
};

/// Base of all gait errors; carries the exit code the CLI returns for it.
class Error : public std::runtime_error {
 public:
  Error(ExitCode code, const std::string& what) : std::runtime_error(what), code_(code) {}
  ExitCode code() const noexcept { return code_; }

 private:
  ExitCode code_;
};

/// An input file (robot, problem, gait) is malformed: names the file, the key and the reason.
class DataError : public Error {
 public:
  explicit DataError(const std::string& what) : Error(ExitCode::data_error, what) {}
};

/// An input file is missing or unreadable.
class NoInputError : public Error {
 public:
  explicit NoInputError(const std::string& what) : Error(ExitCode::no_input, what) {}
};

/// Inconsistent options or configuration.
class ConfigError : public Error {
 public:
  explicit ConfigError(const std::string& what) : Error(ExitCode::config_error, what) {}
};

/// An output could not be created or written.
class OutputError : public Error {
 public:
  OutputError(ExitCode code, const std::string& what) : Error(code, what) {}
};

}  // namespace gait
