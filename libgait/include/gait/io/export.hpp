#pragma once
/// Exports of a gait table for tools and controllers that do not read HDF5: CSV (trajectories),
/// JSON (everything), and a C99 header for embedded controllers. Formats in docs/gait-table.md
/// ("Exports").
#include <filesystem>
#include <string>

#include "gait/io/gait_table.hpp"

namespace gait::io {

enum class ExportFormat { csv, json, c_header };

/// "csv", "json" or "c-header"; throws gait::ConfigError naming the accepted values otherwise.
ExportFormat parse_export_format(const std::string& name);

/// The sampled trajectories as one CSV table (RFC 4180, comma-separated, '\n' line ends).
/// Header: segment, domain, then one column per quantity named "<name> [<unit>]":
/// t, every q, every dq ("d<name>"), every u, every ground-force component, every output y
/// (the union over domains, in order of first appearance, "y_<output>"), and x, z of every stick
/// point ("<point>_x", "<point>_z"). One row per sample, segments in time order; a cell is empty
/// where the segment lacks the quantity (e.g. no ground force in flight, outputs of another
/// domain). Numbers are the shortest decimal form that reads back to the same double.
/// Throws gait::DataError if the table has no trajectories.
std::string trajectories_csv(const GaitTable& table);

struct JsonOptions {
  bool include_sources = false;  ///< also embed the robot and problem file texts
  int indent = 2;                ///< spaces per level; negative for one line
};

/// The whole table as JSON, mirroring the HDF5 schema: matrices as arrays of rows
/// (alpha[output][coefficient]), complex numbers as [re, im], non-finite numbers as null.
/// Root has "schema": "gait-table-json" and "schema_version": 1.
std::string gait_json(const GaitTable& table, const JsonOptions& options = {});

struct CHeaderOptions {
  std::string guard;         ///< include-guard stem, sanitised to GAIT_<GUARD>_H; "" uses "TABLE"
  std::string source_label;  ///< where the table came from, for the header comment
};

/// A self-contained C99 header: `static const double` arrays with #define'd sizes and indices,
/// all names prefixed gait_/GAIT_: per domain the Bézier coefficients
/// gait_<domain>_alpha[outputs][degree+1] (row-major), the phase range
/// gait_<domain>_theta_range = {θ⁺, θ⁻}, the phase-variable coefficients and offset, subphase
/// switch values and parameters; named parameters, event parameters β, limits, the fixed point,
/// the LQR gain (if present) and metrics; a gait_domains[] descriptor table and inline
/// evaluators gait_bezier(), gait_bezier_derivative(), gait_phase(), gait_normalized_phase(),
/// gait_desired_output(). Names are turned into C identifiers (other characters become '_').
/// Throws gait::DataError if two names map to the same identifier or a value is not finite.
std::string gait_c_header(const GaitTable& table, const CHeaderOptions& options = {});

struct ExportOptions {
  bool include_sources = false;  ///< JSON only
};

/// Writes the export to `output` atomically (temporary file, then rename). The C header's guard
/// is derived from the output file name. Throws as the format functions above, and
/// gait::OutputError(cant_create) if the output cannot be created.
void export_gait(const GaitTable& table, ExportFormat format, const std::filesystem::path& output,
                 const std::string& source_label, const ExportOptions& options = {});

}  // namespace gait::io
