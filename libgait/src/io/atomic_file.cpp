#include "gait/io/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <random>
#include <system_error>

#include "gait/errors.hpp"

namespace gait::io {

namespace fs = std::filesystem;

namespace {

std::string quoted(const fs::path& path) {
  std::string text(1, '\'');
  text += path.string();
  text += '\'';
  return text;
}

/// Creates a new, empty, uniquely named file beside `target` and returns its path.
fs::path create_temporary_beside(const fs::path& target) {
  const fs::path directory = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::random_device entropy;
  for (int attempt = 0; attempt < 16; ++attempt) {
    std::string name(1, '.');
    name += target.filename().string();
    name += ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(entropy());
    const fs::path candidate = directory / name;
    const int fd = ::open(candidate.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd >= 0) {
      ::close(fd);
      return candidate;
    }
    if (errno != EEXIST)
      throw OutputError(ExitCode::cant_create,
                        "cannot create " + quoted(target) + ": " + std::strerror(errno) +
                            " (while creating a temporary file in " + quoted(directory) + ")");
  }
  throw OutputError(ExitCode::cant_create, "cannot create " + quoted(target) + ": no unique temporary name");
}

void flush_to_disk(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int error = errno;
    if (fd >= 0) ::close(fd);
    throw OutputError(ExitCode::io_error, "writing " + quoted(path) + ": " + std::strerror(error));
  }
  ::close(fd);
}

}  // namespace

void write_file_atomically(const fs::path& target, const std::function<void(const fs::path&)>& write) {
  if (target.empty()) throw OutputError(ExitCode::cant_create, "cannot create an output with an empty name");
  std::error_code error;
  if (fs::is_directory(target, error))
    throw OutputError(ExitCode::cant_create, "cannot create " + quoted(target) + ": is a directory");
  const fs::path temporary = create_temporary_beside(target);
  try {
    write(temporary);
    flush_to_disk(temporary);
    fs::rename(temporary, target, error);
    if (error)
      throw OutputError(ExitCode::cant_create, "cannot create " + quoted(target) + ": " + error.message());
  } catch (...) {
    fs::remove(temporary, error);
    throw;
  }
}

void write_text_atomically(const fs::path& target, const std::string& content) {
  write_file_atomically(target, [&](const fs::path& temporary) {
    const int fd = ::open(temporary.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
    if (fd < 0)
      throw OutputError(ExitCode::cant_create, "cannot create " + quoted(target) + ": " + std::strerror(errno));
    std::size_t written = 0;
    while (written < content.size()) {
      const ssize_t n = ::write(fd, content.data() + written, content.size() - written);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int failure = errno;
        ::close(fd);
        throw OutputError(ExitCode::io_error, "writing " + quoted(target) + ": " + std::strerror(failure));
      }
      written += static_cast<std::size_t>(n);
    }
    if (::close(fd) != 0)
      throw OutputError(ExitCode::io_error, "writing " + quoted(target) + ": " + std::strerror(errno));
  });
}

}  // namespace gait::io
