#pragma once
// Internal: a checked view on a TOML table shared by the robot and hybrid-model loaders. Every
// read records the key, so that finish() can reject keys nobody asked for; every failure throws
// gait::DataError reading "<file>:<line>: <key path>: <reason>".
#include <toml++/toml.h>

#include <Eigen/Dense>

#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "gait/robot/description.hpp"

namespace gait::robot::detail {

/// Shared by all readers of one file.
struct ParseContext {
  std::string file;
  std::vector<ProvenanceRecord>* provenance = nullptr;  ///< where quantities record their label
  const std::map<std::string, double>* parameters = nullptr;  ///< names usable in expressions
};

/// "<file>:<line>: <path>: <reason>", or without ":<line>" when line is 0.
std::string format_error(const std::string& file, unsigned line, const std::string& path, const std::string& reason);

/// Human name of a TOML node's type ("a string", "an integer", ...), for messages.
std::string describe_type(const toml::node& node);

/// Parses the whole file; NoInputError if it cannot be opened, DataError on a syntax error.
toml::table parse_toml_file(const std::string& path);

/// Resolves a name used in a linear combination to its affine function of q, or nullopt.
using CombinationResolver = std::function<std::optional<LinearCombination>(const std::string&)>;

class TableReader {
 public:
  TableReader(const toml::table& table, std::string path, ParseContext& context);

  const std::string& path() const { return path_; }
  std::string child_path(std::string_view key) const;
  unsigned line() const { return table_->source().begin.line; }
  unsigned line(std::string_view key) const;
  const toml::table& raw() const { return *table_; }
  ParseContext& context() const { return *context_; }

  bool has(std::string_view key) const { return table_->contains(key); }
  /// Marks the key as read and returns its node, or nullptr when absent.
  const toml::node* get(std::string_view key);
  /// As get(), but a missing key is an error.
  const toml::node& require(std::string_view key);

  std::string string(std::string_view key);
  std::optional<std::string> optional_string(std::string_view key);
  bool boolean(std::string_view key);
  std::optional<bool> optional_boolean(std::string_view key);
  /// A plain number (integers accepted). Plain numbers are for structural or numerical settings;
  /// physical numbers are quantities.
  double number(std::string_view key);
  std::optional<double> optional_number(std::string_view key);
  /// A plain array of 3 numbers (a direction, not a physical quantity).
  Eigen::Vector3d vector3(std::string_view key);
  std::optional<Eigen::Vector3d> optional_vector3(std::string_view key);
  std::vector<std::string> string_list(std::string_view key);

  TableReader table(std::string_view key);
  std::optional<TableReader> optional_table(std::string_view key);
  /// An array of tables (`[[key]]` or an array of inline tables); empty when absent and optional.
  std::vector<TableReader> tables(std::string_view key, bool required);

  /// A physical scalar `{ value = number | "expression", source = "S"|"D"|"E", note = "..." }`;
  /// records its provenance. Expressions are products and quotients of numbers, parameters and pi.
  double quantity(std::string_view key);
  std::optional<double> optional_quantity(std::string_view key);
  /// A physical vector `{ value = [x, y, ...], source = ..., note = ... }` of the given size.
  Eigen::VectorXd quantity_vector(std::string_view key, int size);

  /// An inline table `{ name = coefficient, ..., offset = constant }` with coefficients that are
  /// numbers or expressions and names that the resolver knows.
  LinearCombination combination(std::string_view key, int n, const CombinationResolver& resolver);

  [[noreturn]] void fail(std::string_view key, const std::string& reason) const;
  [[noreturn]] void fail_here(const std::string& reason) const;
  /// Throws naming the first key that was never read.
  void finish() const;
  void mark_used(std::string_view key) { used_.insert(std::string(key)); }

 private:
  [[noreturn]] void wrong_type(std::string_view key, const toml::node& node, const std::string& expected) const;

  const toml::table* table_;
  std::string path_;
  ParseContext* context_;
  std::set<std::string> used_;
};

/// Evaluates "[-]factor (*|/ factor)*" where a factor is a number, "pi" or a parameter name.
/// On failure returns nullopt and sets `error`.
std::optional<double> evaluate_expression(std::string_view text, const std::map<std::string, double>* parameters,
                                          std::string& error);

/// Parses "S", "D" or "E".
std::optional<Provenance> parse_provenance(std::string_view label);

}  // namespace gait::robot::detail
