#include "gait/opt/problem.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <utility>

namespace gait::opt {

Eigen::VectorXd constraint_violation(const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                                     const Eigen::VectorXd& upper, const Eigen::VectorXd& scaling) {
  Eigen::VectorXd violation(g.size());
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    // A non-finite value cannot be judged feasible, whatever its bounds.
    if (!std::isfinite(g[i])) {
      violation[i] = infinity;
      continue;
    }
    violation[i] = std::max({lower[i] - g[i], g[i] - upper[i], 0.0}) / scaling[i];
  }
  return violation;
}

Solution::Solution(Layout layout, Eigen::VectorXd x, double objective, Eigen::VectorXd g,
                   Eigen::VectorXd row_violation)
    : empty_(false),
      layout_(std::move(layout)),
      x_(std::move(x)),
      g_(std::move(g)),
      row_violation_(std::move(row_violation)),
      objective_(objective),
      max_violation_(0.0) {
  if (x_.size() != layout_.num_variables() || g_.size() != layout_.num_constraints() ||
      row_violation_.size() != g_.size())
    throw std::invalid_argument("Solution: sizes of x, g or violations do not match the layout");
  for (Eigen::Index i = 0; i < row_violation_.size(); ++i)
    if (row_violation_[i] > max_violation_) {
      max_violation_ = row_violation_[i];
      most_violated_set_ = layout_.constraint_set_at(i, most_violated_row_).name;
    }
}

Eigen::VectorXd Solution::variables(std::string_view set_name) const {
  const SetSpan& span = layout_.variable_set(set_name);
  return x_.segment(span.offset, span.size);
}

Eigen::VectorXd Solution::constraint_values(std::string_view set_name) const {
  const SetSpan& span = layout_.constraint_set(set_name);
  return g_.segment(span.offset, span.size);
}

double Solution::max_violation(std::string_view set_name) const {
  const SetSpan& span = layout_.constraint_set(set_name);
  return span.size == 0 ? 0.0 : row_violation_.segment(span.offset, span.size).maxCoeff();
}

Eigen::Index Problem::variable_set_index(const std::string& name, const std::string& user) const {
  for (std::size_t k = 0; k < variable_sets_.size(); ++k)
    if (variable_sets_[k].name() == name) return static_cast<Eigen::Index>(k);
  std::string known;
  for (const auto& set : variable_sets_) known += (known.empty() ? "" : ", ") + set.name();
  throw std::invalid_argument(user + " depends on unknown variable set '" + name +
                              "' (add variable sets first; known: " + (known.empty() ? "(none)" : known) + ")");
}

void Problem::add_variable_set(VariableSet set) {
  if (set.size() == 0) throw std::invalid_argument("variable set '" + set.name() + "' is empty");
  for (const auto& existing : variable_sets_)
    if (existing.name() == set.name())
      throw std::invalid_argument("variable set '" + set.name() + "' added twice");
  layout_.append_variable_set(set.name(), set.size());
  variable_sets_.push_back(std::move(set));
}

void Problem::add_constraint_set(std::shared_ptr<const ConstraintSet> set) {
  if (!set) throw std::invalid_argument("add_constraint_set: null constraint set");
  const std::string user = "constraint set '" + set->name() + "'";
  if (set->size() == 0) throw std::invalid_argument(user + " is empty");
  for (const auto& existing : constraint_sets_)
    if (existing.set->name() == set->name()) throw std::invalid_argument(user + " added twice");

  ConstraintEntry entry{set, {}};
  std::set<std::string> seen;
  Eigen::Index value_offset = jacobian_nonzeros();
  for (const std::string& name : set->dependencies()) {
    if (!seen.insert(name).second) throw std::invalid_argument(user + " lists variable set '" + name + "' twice");
    const Eigen::Index index = variable_set_index(name, user);
    const Eigen::Index cols = variable_sets_[static_cast<std::size_t>(index)].size();
    SparsityPattern pattern = set->jacobian_sparsity(name, cols);
    if (pattern.rows() != set->size() || pattern.cols() != cols)
      throw std::invalid_argument(user + ": sparsity w.r.t. '" + name + "' is " + std::to_string(pattern.rows()) +
                                  " x " + std::to_string(pattern.cols()) + ", expected " +
                                  std::to_string(set->size()) + " x " + std::to_string(cols));
    const Eigen::Index nnz = pattern.nonzeros();
    entry.dependencies.push_back({name, index, std::move(pattern), value_offset});
    value_offset += nnz;
  }

  // Everything validated: commit the set, its rows and its structural non-zeros.
  const Eigen::Index row_offset = num_constraints();
  for (const auto& dependency : entry.dependencies) {
    const Eigen::Index col_offset = layout_.variable_sets()[static_cast<std::size_t>(dependency.variable_set_index)].offset;
    for (const auto& e : dependency.pattern.entries())
      jacobian_structure_.push_back({row_offset + e.row, col_offset + e.col});
  }
  layout_.append_constraint_set(set->name(), set->size());
  constraint_sets_.push_back(std::move(entry));
}

void Problem::add_cost_term(std::shared_ptr<const CostTerm> term) {
  if (!term) throw std::invalid_argument("add_cost_term: null cost term");
  const std::string user = "cost term '" + term->name() + "'";
  for (const auto& existing : cost_terms_)
    if (existing.term->name() == term->name()) throw std::invalid_argument(user + " added twice");
  CostEntry entry{term, {}};
  std::set<std::string> seen;
  for (const std::string& name : term->dependencies()) {
    if (!seen.insert(name).second) throw std::invalid_argument(user + " lists variable set '" + name + "' twice");
    entry.dependencies.emplace_back(name, variable_set_index(name, user));
  }
  cost_terms_.push_back(std::move(entry));
}

const VariableSet& Problem::variable_set(std::string_view name) const {
  for (const auto& set : variable_sets_)
    if (set.name() == name) return set;
  layout_.variable_set(name);  // throws with the list of names
  throw std::out_of_range("no variable set named '" + std::string(name) + "'");
}

const ConstraintSet& Problem::constraint_set(std::string_view name) const {
  for (const auto& entry : constraint_sets_)
    if (entry.set->name() == name) return *entry.set;
  layout_.constraint_set(name);  // throws with the list of names
  throw std::out_of_range("no constraint set named '" + std::string(name) + "'");
}

std::vector<std::string> Problem::cost_term_names() const {
  std::vector<std::string> names;
  for (const auto& entry : cost_terms_) names.push_back(entry.term->name());
  return names;
}

namespace {
template <class Sets, class Get>
Eigen::VectorXd stack(const Sets& sets, Eigen::Index total, Get get) {
  Eigen::VectorXd stacked(total);
  Eigen::Index offset = 0;
  for (const auto& set : sets) {
    const Eigen::VectorXd& block = get(set);
    stacked.segment(offset, block.size()) = block;
    offset += block.size();
  }
  return stacked;
}
}  // namespace

Eigen::VectorXd Problem::initial_point() const {
  return stack(variable_sets_, num_variables(), [](const VariableSet& s) -> const Eigen::VectorXd& { return s.initial(); });
}
Eigen::VectorXd Problem::variable_lower() const {
  return stack(variable_sets_, num_variables(), [](const VariableSet& s) -> const Eigen::VectorXd& { return s.lower(); });
}
Eigen::VectorXd Problem::variable_upper() const {
  return stack(variable_sets_, num_variables(), [](const VariableSet& s) -> const Eigen::VectorXd& { return s.upper(); });
}
Eigen::VectorXd Problem::variable_scaling() const {
  return stack(variable_sets_, num_variables(), [](const VariableSet& s) -> const Eigen::VectorXd& { return s.scaling(); });
}
Eigen::VectorXd Problem::constraint_lower() const {
  return stack(constraint_sets_, num_constraints(),
               [](const ConstraintEntry& e) -> const Eigen::VectorXd& { return e.set->lower(); });
}
Eigen::VectorXd Problem::constraint_upper() const {
  return stack(constraint_sets_, num_constraints(),
               [](const ConstraintEntry& e) -> const Eigen::VectorXd& { return e.set->upper(); });
}
Eigen::VectorXd Problem::constraint_scaling() const {
  return stack(constraint_sets_, num_constraints(),
               [](const ConstraintEntry& e) -> const Eigen::VectorXd& { return e.set->scaling(); });
}

Solution Problem::make_solution(const Eigen::VectorXd& x, double objective, const Eigen::VectorXd& g) const {
  return Solution(layout_, x, objective, g,
                  constraint_violation(g, constraint_lower(), constraint_upper(), constraint_scaling()));
}

void Problem::prepare(const VariableValues& x) const {
  if (prepare_) prepare_(x);
}

double Problem::evaluate_objective(const VariableValues& x) const {
  double f = 0.0;
  for (const auto& entry : cost_terms_) f += entry.term->weight() * entry.term->evaluate(x);
  return f;
}

void Problem::evaluate_gradient(const VariableValues& x, Eigen::VectorXd& gradient, Eigen::VectorXd& scratch) const {
  gradient.setZero(num_variables());
  for (const auto& entry : cost_terms_)
    for (const auto& [name, index] : entry.dependencies) {
      const SetSpan& span = layout_.variable_sets()[static_cast<std::size_t>(index)];
      auto block = scratch.head(span.size);
      block.setZero();
      entry.term->gradient_block(x, name, block);
      gradient.segment(span.offset, span.size) += entry.term->weight() * block;
    }
}

void Problem::evaluate_constraints(const VariableValues& x, Eigen::VectorXd& g) const {
  g.resize(num_constraints());
  for (std::size_t k = 0; k < constraint_sets_.size(); ++k) {
    const SetSpan& span = layout_.constraint_sets()[k];
    constraint_sets_[k].set->evaluate(x, g.segment(span.offset, span.size));
  }
}

void Problem::evaluate_jacobian(const VariableValues& x, Eigen::VectorXd& values) const {
  values.resize(jacobian_nonzeros());
  for (const auto& entry : constraint_sets_)
    for (const auto& dependency : entry.dependencies)
      entry.set->jacobian_block(x, dependency.name,
                                values.segment(dependency.value_offset, dependency.pattern.nonzeros()));
}

Eigen::Index Problem::largest_variable_set() const {
  Eigen::Index largest = 0;
  for (const auto& set : variable_sets_) largest = std::max(largest, set.size());
  return largest;
}

}  // namespace gait::opt
