#include "gait/opt/sets.hpp"

#include "gait/errors.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <utility>

namespace gait::opt {

namespace {

std::string list_names(const std::vector<SetSpan>& spans) {
  std::string names;
  for (const auto& span : spans) names += (names.empty() ? "" : ", ") + span.name;
  return names.empty() ? "(none)" : names;
}

const SetSpan& find_span(const std::vector<SetSpan>& spans, std::string_view name, const char* kind) {
  for (const auto& span : spans)
    if (span.name == name) return span;
  throw std::out_of_range("no " + std::string(kind) + " set named '" + std::string(name) +
                          "'; the sets are: " + list_names(spans));
}

const SetSpan& span_at(const std::vector<SetSpan>& spans, Eigen::Index global, Eigen::Index& local,
                       const char* kind) {
  for (const auto& span : spans)
    if (global >= span.offset && global < span.offset + span.size) {
      local = global - span.offset;
      return span;
    }
  throw std::out_of_range(std::string(kind) + " index " + std::to_string(global) + " is outside the problem");
}

Eigen::Index end_of(const std::vector<SetSpan>& spans) {
  return spans.empty() ? 0 : spans.back().offset + spans.back().size;
}

// Bounds and scalings come from problem files, so inconsistencies are data errors naming the set.
void check_bounds(const std::string& what, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                  Eigen::VectorXd& scaling) {
  if (upper.size() != lower.size())
    throw DataError(what + ": " + std::to_string(lower.size()) + " lower bounds but " +
                    std::to_string(upper.size()) + " upper bounds");
  if (scaling.size() == 0) scaling = Eigen::VectorXd::Ones(lower.size());
  if (scaling.size() != lower.size())
    throw DataError(what + ": " + std::to_string(scaling.size()) + " scalings for " +
                    std::to_string(lower.size()) + " entries");
  for (Eigen::Index i = 0; i < lower.size(); ++i) {
    if (std::isnan(lower[i]) || std::isnan(upper[i]))
      throw DataError(what + ": bound of entry " + std::to_string(i) + " is NaN");
    if (lower[i] > upper[i])
      throw DataError(what + ": entry " + std::to_string(i) + " has lower bound " + std::to_string(lower[i]) +
                      " above upper bound " + std::to_string(upper[i]));
    if (!std::isfinite(scaling[i]) || scaling[i] <= 0.0)
      throw DataError(what + ": scaling of entry " + std::to_string(i) + " must be finite and positive, got " +
                      std::to_string(scaling[i]));
  }
}

}  // namespace

Eigen::Index Layout::num_variables() const { return end_of(variables_); }
Eigen::Index Layout::num_constraints() const { return end_of(constraints_); }

const SetSpan& Layout::variable_set(std::string_view name) const { return find_span(variables_, name, "variable"); }
const SetSpan& Layout::constraint_set(std::string_view name) const {
  return find_span(constraints_, name, "constraint");
}

const SetSpan& Layout::variable_set_at(Eigen::Index global, Eigen::Index& local) const {
  return span_at(variables_, global, local, "variable");
}
const SetSpan& Layout::constraint_set_at(Eigen::Index global, Eigen::Index& local) const {
  return span_at(constraints_, global, local, "constraint");
}

void Layout::append_variable_set(const std::string& name, Eigen::Index size) {
  variables_.push_back({name, num_variables(), size});
}
void Layout::append_constraint_set(const std::string& name, Eigen::Index size) {
  constraints_.push_back({name, num_constraints(), size});
}

Eigen::VectorBlock<const Eigen::VectorXd> VariableValues::operator()(std::string_view set_name) const {
  const SetSpan& span = layout_.variable_set(set_name);
  return x_.segment(span.offset, span.size);
}

SparsityPattern::SparsityPattern(Eigen::Index rows, Eigen::Index cols, std::vector<JacobianEntry> entries)
    : rows_(rows), cols_(cols), entries_(std::move(entries)) {
  if (rows < 0 || cols < 0) throw std::invalid_argument("sparsity pattern with negative dimensions");
  std::set<std::pair<Eigen::Index, Eigen::Index>> seen;
  for (const auto& e : entries_) {
    if (e.row < 0 || e.row >= rows || e.col < 0 || e.col >= cols)
      throw std::invalid_argument("sparsity entry (" + std::to_string(e.row) + ", " + std::to_string(e.col) +
                                  ") outside a " + std::to_string(rows) + " x " + std::to_string(cols) + " block");
    if (!seen.insert({e.row, e.col}).second)
      throw std::invalid_argument("sparsity entry (" + std::to_string(e.row) + ", " + std::to_string(e.col) +
                                  ") declared twice");
  }
}

SparsityPattern SparsityPattern::dense(Eigen::Index rows, Eigen::Index cols) {
  std::vector<JacobianEntry> entries;
  entries.reserve(static_cast<std::size_t>(rows * cols));
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index j = 0; j < cols; ++j) entries.push_back({i, j});
  return {rows, cols, std::move(entries)};
}

SparsityPattern SparsityPattern::diagonal(Eigen::Index n) {
  std::vector<JacobianEntry> entries;
  entries.reserve(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) entries.push_back({i, i});
  return {n, n, std::move(entries)};
}

VariableSet::VariableSet(std::string name, Eigen::VectorXd initial)
    : VariableSet(std::move(name), initial, Eigen::VectorXd::Constant(initial.size(), -infinity),
                  Eigen::VectorXd::Constant(initial.size(), infinity)) {}

VariableSet::VariableSet(std::string name, Eigen::VectorXd initial, Eigen::VectorXd lower, Eigen::VectorXd upper,
                         Eigen::VectorXd scaling)
    : name_(std::move(name)),
      initial_(std::move(initial)),
      lower_(std::move(lower)),
      upper_(std::move(upper)),
      scaling_(std::move(scaling)) {
  check_bounds("variable set '" + name_ + "'", lower_, upper_, scaling_);
  validate();
}

void VariableSet::validate() const {
  if (initial_.size() != lower_.size())
    throw DataError("variable set '" + name_ + "': " + std::to_string(initial_.size()) + " initial values for " +
                    std::to_string(lower_.size()) + " bounds");
  for (Eigen::Index i = 0; i < initial_.size(); ++i)
    if (!std::isfinite(initial_[i]))
      throw DataError("variable set '" + name_ + "': initial value of entry " + std::to_string(i) +
                      " is not finite");
}

void VariableSet::set_initial(const Eigen::VectorXd& initial) {
  Eigen::VectorXd previous = std::exchange(initial_, initial);
  try {
    validate();
  } catch (...) {
    initial_ = std::move(previous);
    throw;
  }
}

ConstraintSet::ConstraintSet(std::string name, Eigen::VectorXd lower, Eigen::VectorXd upper, Eigen::VectorXd scaling)
    : name_(std::move(name)), lower_(std::move(lower)), upper_(std::move(upper)), scaling_(std::move(scaling)) {
  check_bounds("constraint set '" + name_ + "'", lower_, upper_, scaling_);
}

SparsityPattern ConstraintSet::jacobian_sparsity(const std::string& /*variable_set*/, Eigen::Index set_size) const {
  return SparsityPattern::dense(size(), set_size);
}

CostTerm::CostTerm(std::string name, double weight) : name_(std::move(name)), weight_(weight) {
  if (!std::isfinite(weight_)) throw DataError("cost term '" + name_ + "': weight is not finite");
}

}  // namespace gait::opt
