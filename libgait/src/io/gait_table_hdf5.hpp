#pragma once
// The gait-table layout below one HDF5 group: the root of a gait-table file, or one
// /library/gaits/<index> group of a gait library. Shared by hdf5.cpp and gait_library.cpp.
#include <filesystem>
#include <string>

#include "gait/io/gait_table.hpp"
#include "hdf5_support.hpp"

namespace gait::io::detail {

/// Writes the schema attributes and every present part of `table` below `root`.
void write_table_at(const h5::Writer& writer, const h5::Place& root, const GaitTable& table);

/// Reads a gait table from below `root` (schema attributes checked first) and validates it.
GaitTable read_table_at(const h5::Reader& reader, const h5::Place& root);

/// Checks the `schema` and `schema_version` attributes at `root`.
void check_schema(const h5::Reader& reader, const h5::Place& root, const std::string& schema,
                  long long newest_version);

/// The path in single quotes, as files are named in messages.
std::string quoted(const std::filesystem::path& path);



}  // namespace gait::io::detail
