#pragma once
/// Gait tables in HDF5: the file format that leaves the toolkit (schema in docs/gait-table.md).
///
/// Files are plain HDF5 1.10 (float64 datasets, fixed-length UTF-8 strings, `unit` attributes),
/// readable with h5dump, h5py or MATLAB without gait. Every non-empty dataset carries a Fletcher32
/// checksum and all metadata is checksummed, so corruption is reported rather than read.
#include <filesystem>

#include "gait/io/gait_table.hpp"

namespace gait::io {

/// Value of the root attribute `schema` of a gait-table file.
inline constexpr const char* kGaitTableSchema = "gait-table";
/// Version of the schema written; the reader accepts versions 1..kGaitTableSchemaVersion.
inline constexpr int kGaitTableSchemaVersion = 1;

/// Writes `table` to `path` atomically: the file is built in memory, written to a temporary file
/// in the same directory, then renamed. On any failure an existing file at `path` is left
/// byte-identical and no temporary file remains.
/// Throws gait::DataError if the table is inconsistent (validate()) or a name cannot be stored,
/// gait::OutputError(cant_create) if the file cannot be created, OutputError(io_error) if HDF5
/// fails while writing.
void write_gait_table(const GaitTable& table, const std::filesystem::path& path);

/// Reads a gait table written by write_gait_table() (or by any tool following the schema).
/// Throws gait::NoInputError if the file does not exist or cannot be opened; gait::DataError
/// naming the file and the reason if it is not HDF5 ("not an HDF5 file"), is truncated or
/// corrupt, has the wrong `schema` or an unsupported `schema_version`, or lacks a required
/// group, dataset or attribute (the message names the path inside the file).
GaitTable read_gait_table(const std::filesystem::path& path);

}  // namespace gait::io
