#pragma once
/// Atomic creation of output files: an output either appears complete or not at all.
///
/// The content is written to a temporary file in the target's directory (so that the final
/// rename stays within one file system), flushed to disk, then renamed over the target. If
/// writing fails, the temporary file is removed and an existing target is left untouched.
#include <filesystem>
#include <functional>
#include <string>

namespace gait::io {

/// Calls `write(temporary_path)` to fill a fresh temporary file next to `target`, then renames
/// it to `target`. `write` may open, truncate and close the temporary path as it likes.
/// Throws gait::OutputError(cant_create) if the temporary file cannot be created (missing or
/// unwritable directory) or the rename fails, OutputError(io_error) if flushing fails; any
/// exception from `write` is rethrown after the temporary file has been removed.
void write_file_atomically(const std::filesystem::path& target,
                           const std::function<void(const std::filesystem::path& temporary)>& write);

/// write_file_atomically() for a text or binary payload held in memory.
void write_text_atomically(const std::filesystem::path& target, const std::string& content);

}  // namespace gait::io
