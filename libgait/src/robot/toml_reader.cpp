#include "toml_reader.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "gait/errors.hpp"

namespace gait::robot::detail {

std::string format_error(const std::string& file, unsigned line, const std::string& path, const std::string& reason) {
  std::ostringstream out;
  out << file;
  if (line > 0) out << ":" << line;
  out << ": ";
  if (!path.empty()) out << path << ": ";
  out << reason;
  return out.str();
}

std::string describe_type(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a floating-point number";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    default: return "nothing";
  }
}

toml::table parse_toml_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw NoInputError(path + ": no such file");
  if (std::filesystem::is_directory(path, ec)) throw NoInputError(path + ": is a directory, not a robot file");
  std::ifstream probe(path);
  if (!probe) throw NoInputError(path + ": cannot be opened for reading");
  try {
    return toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw DataError(format_error(path, e.source().begin.line, "", "TOML syntax error: " + std::string(e.description())));
  }
}

std::optional<Provenance> parse_provenance(std::string_view label) {
  if (label == "S") return Provenance::stated;
  if (label == "D") return Provenance::derived;
  if (label == "E") return Provenance::estimated;
  return std::nullopt;
}

namespace {

std::string trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return std::string(s.substr(b, e - b));
}

bool is_identifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  return true;
}

std::optional<double> number_of(const toml::node& node) {
  if (node.is_integer()) return static_cast<double>(*node.value<int64_t>());
  if (node.is_floating_point()) return *node.value<double>();
  return std::nullopt;
}

}  // namespace

std::optional<double> evaluate_expression(std::string_view text, const std::map<std::string, double>* parameters,
                                          std::string& error) {
  std::string body = trim(text);
  double sign = 1.0;
  if (!body.empty() && (body[0] == '-' || body[0] == '+')) {
    if (body[0] == '-') sign = -1.0;
    body = trim(std::string_view(body).substr(1));
  }
  if (body.empty()) {
    error = "empty expression";
    return std::nullopt;
  }
  double result = 1.0;
  char op = '*';
  size_t start = 0;
  for (size_t i = 0; i <= body.size(); ++i) {
    if (i < body.size() && body[i] != '*' && body[i] != '/') continue;
    const std::string token = trim(std::string_view(body).substr(start, i - start));
    double factor = 0.0;
    if (token.empty()) {
      error = "missing factor in '" + std::string(text) + "'";
      return std::nullopt;
    }
    char* end = nullptr;
    const double parsed = std::strtod(token.c_str(), &end);
    if (end != token.c_str() && *end == '\0') {
      factor = parsed;
    } else if (token == "pi") {
      factor = std::numbers::pi;
    } else if (is_identifier(token)) {
      if (!parameters || parameters->find(token) == parameters->end()) {
        error = "unknown parameter '" + token + "' in '" + std::string(text) + "' (define it in [parameters])";
        return std::nullopt;
      }
      factor = parameters->at(token);
    } else {
      error = "cannot read '" + token + "' in '" + std::string(text) +
              "': expected a number, pi or a parameter name, joined by * or /";
      return std::nullopt;
    }
    if (op == '*') {
      result *= factor;
    } else {
      if (factor == 0.0) {
        error = "division by zero in '" + std::string(text) + "'";
        return std::nullopt;
      }
      result /= factor;
    }
    if (i < body.size()) op = body[i];
    start = i + 1;
  }
  if (!std::isfinite(result)) {
    error = "'" + std::string(text) + "' is not finite";
    return std::nullopt;
  }
  return sign * result;
}

TableReader::TableReader(const toml::table& table, std::string path, ParseContext& context)
    : table_(&table), path_(std::move(path)), context_(&context) {}

std::string TableReader::child_path(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

unsigned TableReader::line(std::string_view key) const {
  const toml::node* node = table_->get(key);
  if (node && node->source().begin.line > 0) return node->source().begin.line;
  return line();
}

const toml::node* TableReader::get(std::string_view key) {
  used_.insert(std::string(key));
  return table_->get(key);
}

namespace {
size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}
}  // namespace

const toml::node& TableReader::require(std::string_view key) {
  const toml::node* node = get(key);
  if (!node) {
    // A misspelt key is the likelier mistake: report it where it is.
    for (auto&& [other, other_node] : *table_) {
      const std::string name(other.str());
      if (used_.count(name) == 0 && edit_distance(name, key) <= 2) {
        const unsigned at = other.source().begin.line > 0 ? other.source().begin.line : other_node.source().begin.line;
        throw DataError(format_error(context_->file, at, child_path(name),
                                     "unknown key (did you mean '" + std::string(key) + "'?)"));
      }
    }
    fail_here("missing required key '" + std::string(key) + "'");
  }
  return *node;
}

void TableReader::fail(std::string_view key, const std::string& reason) const {
  throw DataError(format_error(context_->file, line(key), child_path(key), reason));
}

void TableReader::fail_here(const std::string& reason) const {
  throw DataError(format_error(context_->file, line(), path_.empty() ? std::string("(top level)") : path_, reason));
}

void TableReader::wrong_type(std::string_view key, const toml::node& node, const std::string& expected) const {
  fail(key, "expected " + expected + ", got " + describe_type(node));
}

void TableReader::finish() const {
  for (auto&& [key, node] : *table_) {
    if (used_.count(std::string(key.str())) == 0) {
      const unsigned at = key.source().begin.line > 0 ? key.source().begin.line : node.source().begin.line;
      throw DataError(format_error(context_->file, at, child_path(key.str()),
                                   "unknown key (misspelt? see docs/robot-files.md for the keys allowed here)"));
    }
  }
}

std::string TableReader::string(std::string_view key) {
  const toml::node& node = require(key);
  if (!node.is_string()) wrong_type(key, node, "a string");
  return *node.value<std::string>();
}

std::optional<std::string> TableReader::optional_string(std::string_view key) {
  if (!has(key)) {
    mark_used(key);
    return std::nullopt;
  }
  return string(key);
}

bool TableReader::boolean(std::string_view key) {
  const toml::node& node = require(key);
  if (!node.is_boolean()) wrong_type(key, node, "a boolean (true or false)");
  return *node.value<bool>();
}

std::optional<bool> TableReader::optional_boolean(std::string_view key) {
  if (!has(key)) {
    mark_used(key);
    return std::nullopt;
  }
  return boolean(key);
}

double TableReader::number(std::string_view key) {
  const toml::node& node = require(key);
  const auto value = number_of(node);
  if (!value) wrong_type(key, node, "a number");
  if (!std::isfinite(*value)) fail(key, "must be finite");
  return *value;
}

std::optional<double> TableReader::optional_number(std::string_view key) {
  if (!has(key)) {
    mark_used(key);
    return std::nullopt;
  }
  return number(key);
}

Eigen::Vector3d TableReader::vector3(std::string_view key) {
  const toml::node& node = require(key);
  const toml::array* array = node.as_array();
  if (!array) wrong_type(key, node, "an array of 3 numbers");
  if (array->size() != 3) fail(key, "expected an array of 3 numbers, got " + std::to_string(array->size()) + " entries");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    const auto value = number_of(*array->get(i));
    if (!value) fail(key, "entry " + std::to_string(i) + ": expected a number, got " + describe_type(*array->get(i)));
    v[i] = *value;
  }
  return v;
}

std::optional<Eigen::Vector3d> TableReader::optional_vector3(std::string_view key) {
  if (!has(key)) {
    mark_used(key);
    return std::nullopt;
  }
  return vector3(key);
}

std::vector<std::string> TableReader::string_list(std::string_view key) {
  const toml::node& node = require(key);
  const toml::array* array = node.as_array();
  if (!array) wrong_type(key, node, "an array of strings");
  std::vector<std::string> out;
  for (size_t i = 0; i < array->size(); ++i) {
    const toml::node& entry = *array->get(i);
    if (!entry.is_string())
      fail(key, "entry " + std::to_string(i) + ": expected a string, got " + describe_type(entry));
    out.push_back(*entry.value<std::string>());
  }
  return out;
}

TableReader TableReader::table(std::string_view key) {
  const toml::node& node = require(key);
  const toml::table* t = node.as_table();
  if (!t) wrong_type(key, node, "a table");
  return TableReader(*t, child_path(key), *context_);
}

std::optional<TableReader> TableReader::optional_table(std::string_view key) {
  if (!has(key)) {
    mark_used(key);
    return std::nullopt;
  }
  return table(key);
}

std::vector<TableReader> TableReader::tables(std::string_view key, bool required) {
  std::vector<TableReader> out;
  const toml::node* node = get(key);
  if (!node) {
    if (required) fail_here("missing required key '" + std::string(key) + "' (an array of tables, [[" + child_path(key) + "]])");
    return out;
  }
  const toml::array* array = node->as_array();
  if (!array) wrong_type(key, *node, "an array of tables ([[" + child_path(key) + "]])");
  for (size_t i = 0; i < array->size(); ++i) {
    const toml::table* t = array->get(i)->as_table();
    if (!t) fail(key, "entry " + std::to_string(i) + ": expected a table, got " + describe_type(*array->get(i)));
    out.emplace_back(*t, child_path(key) + "[" + std::to_string(i) + "]", *context_);
  }
  return out;
}

double TableReader::quantity(std::string_view key) {
  const toml::node& node = require(key);
  const toml::table* t = node.as_table();
  if (!t)
    fail(key, "expected a quantity { value = ..., source = \"S\" | \"D\" | \"E\" }, got " + describe_type(node) +
                  " (every physical number carries its provenance)");
  TableReader q(*t, child_path(key), *context_);
  const toml::node& value_node = q.require("value");
  double value = 0.0;
  if (const auto number = number_of(value_node)) {
    value = *number;
  } else if (value_node.is_string()) {
    std::string error;
    const auto evaluated = evaluate_expression(*value_node.value<std::string>(), context_->parameters, error);
    if (!evaluated) q.fail("value", error);
    value = *evaluated;
  } else {
    q.fail("value", "expected a number or an expression string, got " + describe_type(value_node));
  }
  if (!std::isfinite(value)) q.fail("value", "must be finite");
  const std::string label = q.string("source");
  const auto provenance = parse_provenance(label);
  if (!provenance) q.fail("source", "provenance label must be \"S\" (stated), \"D\" (derived) or \"E\" (estimate), got \"" + label + "\"");
  const std::string note = q.optional_string("note").value_or("");
  q.finish();
  if (context_->provenance) context_->provenance->push_back({child_path(key), *provenance, note});
  return value;
}

std::optional<double> TableReader::optional_quantity(std::string_view key) {
  if (!has(key)) {
    mark_used(key);
    return std::nullopt;
  }
  return quantity(key);
}

Eigen::VectorXd TableReader::quantity_vector(std::string_view key, int size) {
  const toml::node& node = require(key);
  const toml::table* t = node.as_table();
  if (!t)
    fail(key, "expected a quantity { value = [" + std::to_string(size) + " numbers], source = \"S\" | \"D\" | \"E\" }, got " +
                  describe_type(node) + " (every physical number carries its provenance)");
  TableReader q(*t, child_path(key), *context_);
  const toml::node& value_node = q.require("value");
  const toml::array* array = value_node.as_array();
  if (!array) q.fail("value", "expected an array of " + std::to_string(size) + " numbers, got " + describe_type(value_node));
  if (static_cast<int>(array->size()) != size)
    q.fail("value", "expected " + std::to_string(size) + " numbers, got " + std::to_string(array->size()));
  Eigen::VectorXd v(size);
  for (int i = 0; i < size; ++i) {
    const toml::node& entry = *array->get(i);
    if (const auto number = number_of(entry)) {
      v[i] = *number;
    } else if (entry.is_string()) {
      std::string error;
      const auto evaluated = evaluate_expression(*entry.value<std::string>(), context_->parameters, error);
      if (!evaluated) q.fail("value", "entry " + std::to_string(i) + ": " + error);
      v[i] = *evaluated;
    } else {
      q.fail("value", "entry " + std::to_string(i) + ": expected a number, got " + describe_type(entry));
    }
    if (!std::isfinite(v[i])) q.fail("value", "entry " + std::to_string(i) + " must be finite");
  }
  const std::string label = q.string("source");
  const auto provenance = parse_provenance(label);
  if (!provenance) q.fail("source", "provenance label must be \"S\" (stated), \"D\" (derived) or \"E\" (estimate), got \"" + label + "\"");
  const std::string note = q.optional_string("note").value_or("");
  q.finish();
  if (context_->provenance) context_->provenance->push_back({child_path(key), *provenance, note});
  return v;
}

LinearCombination TableReader::combination(std::string_view key, int n, const CombinationResolver& resolver) {
  const toml::node& node = require(key);
  LinearCombination out{Eigen::VectorXd::Zero(n), 0.0};
  if (node.is_string()) {
    // A bare name is shorthand for { name = 1 }.
    const std::string name = *node.value<std::string>();
    const auto term = resolver(name);
    if (!term) fail(key, "unknown coordinate '" + name + "'");
    return *term;
  }
  const toml::table* t = node.as_table();
  if (!t) wrong_type(key, node, "a coordinate name or a linear combination { coordinate = coefficient, ... }");
  if (t->empty()) fail(key, "empty linear combination");
  TableReader c(*t, child_path(key), *context_);
  for (auto&& [name_key, coefficient_node] : *t) {
    const std::string name(name_key.str());
    c.mark_used(name);
    double coefficient = 0.0;
    if (const auto number = number_of(coefficient_node)) {
      coefficient = *number;
    } else if (coefficient_node.is_string()) {
      std::string error;
      const auto evaluated = evaluate_expression(*coefficient_node.value<std::string>(), context_->parameters, error);
      if (!evaluated) c.fail(name, error);
      coefficient = *evaluated;
    } else {
      c.fail(name, "expected a coefficient (number or expression string), got " + describe_type(coefficient_node));
    }
    if (!std::isfinite(coefficient)) c.fail(name, "coefficient must be finite");
    if (name == "offset") {
      out.offset += coefficient;
      continue;
    }
    const auto term = resolver(name);
    if (!term) c.fail(name, "unknown coordinate '" + name + "'");
    out.coefficients += coefficient * term->coefficients;
    out.offset += coefficient * term->offset;
  }
  return out;
}

}  // namespace gait::robot::detail
