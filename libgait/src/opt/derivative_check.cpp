#include "gait/opt/derivative_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace gait::opt {

DerivativeCheckReport check_derivatives(const Problem& problem, const Eigen::VectorXd& x,
                                        const DerivativeCheckOptions& options) {
  if (options.reference == DerivativeMode::exact)
    throw std::invalid_argument("check_derivatives: the reference must be a finite-difference mode");
  if (x.size() != problem.num_variables())
    throw std::invalid_argument("check_derivatives: x has " + std::to_string(x.size()) + " entries, the problem has " +
                                std::to_string(problem.num_variables()) + " variables");
  const Eigen::Index n = problem.num_variables();
  const Eigen::Index m = problem.num_constraints();

  Evaluator exact(problem);
  Eigen::MatrixXd analytic = Eigen::MatrixXd::Zero(1 + m, n);
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> declared =
      Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>::Constant(1 + m, n, false);
  analytic.row(0) = exact.gradient(x).transpose();
  declared.row(0).setConstant(true);
  const Eigen::VectorXd& values = exact.jacobian_values(x);
  const auto& structure = problem.jacobian_structure();
  for (std::size_t k = 0; k < structure.size(); ++k) {
    analytic(1 + structure[k].row, structure[k].col) = values[static_cast<Eigen::Index>(k)];
    declared(1 + structure[k].row, structure[k].col) = true;
  }

  EvaluatorOptions reference_options;
  reference_options.derivatives = options.reference;
  reference_options.relative_step = options.relative_step;
  Evaluator reference(problem, reference_options);
  const Eigen::MatrixXd approximate = reference.difference_table(x);

  DerivativeCheckReport report;
  report.tolerance = options.tolerance;
  std::vector<DerivativeMismatch> entries;
  const Layout& layout = problem.layout();
  for (Eigen::Index i = 0; i <= m; ++i)
    for (Eigen::Index j = 0; j < n; ++j) {
      const double a = analytic(i, j), r = approximate(i, j);
      const double scale = std::max({std::abs(a), std::abs(r), options.absolute_floor});
      // NaN in either value must count as a failure, hence the negated comparison.
      const double error = std::abs(a - r) / scale;
      const double judged = std::isnan(error) ? infinity : error;
      ++report.entries_checked;
      report.max_error = std::max(report.max_error, judged);
      if (!(judged <= options.tolerance)) ++report.failures;
      if (judged == 0.0) continue;
      DerivativeMismatch entry;
      if (i == 0) {
        entry.function_set = "objective";
        entry.function_row = 0;
      } else {
        entry.function_set = layout.constraint_set_at(i - 1, entry.function_row).name;
      }
      entry.variable_set = layout.variable_set_at(j, entry.variable_index).name;
      entry.analytic = a;
      entry.finite_difference = r;
      entry.error = judged;
      entry.declared = declared(i, j);
      entries.push_back(std::move(entry));
    }
  const std::size_t keep = std::min(entries.size(), static_cast<std::size_t>(std::max(options.worst_count, 0)));
  std::partial_sort(entries.begin(), entries.begin() + static_cast<std::ptrdiff_t>(keep), entries.end(),
                    [](const DerivativeMismatch& a, const DerivativeMismatch& b) { return a.error > b.error; });
  entries.resize(keep);
  report.worst = std::move(entries);
  return report;
}

std::string DerivativeCheckReport::to_string() const {
  char line[512];
  std::snprintf(line, sizeof line, "derivative check: %s, max error %.3e, %ld of %ld entries failing\n",
                passed() ? "passed" : "FAILED", max_error, static_cast<long>(failures),
                static_cast<long>(entries_checked));
  std::string text = line;
  for (const auto& e : worst) {
    std::snprintf(line, sizeof line,
                  "  d %s[%ld] / d %s[%ld]: analytic % .9e  finite difference % .9e  error %.3e%s%s\n",
                  e.function_set.c_str(), static_cast<long>(e.function_row), e.variable_set.c_str(),
                  static_cast<long>(e.variable_index), e.analytic, e.finite_difference, e.error,
                  e.declared ? "" : "  (not in declared sparsity)", e.error > tolerance ? "  FAIL" : "");
    text += line;
  }
  return text;
}

}  // namespace gait::opt
