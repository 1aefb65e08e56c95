#include "gait/opt/feasible_path_sqp.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "gait/errors.hpp"
#include "gait/opt/solve_session.hpp"
#include "restoration.hpp"

namespace gait::opt {

namespace {

struct Settings {
  double initial_trust_radius = 0.05;
  double min_trust_radius = 1e-8;
  double max_trust_radius = 1.0;
  double activity = 1e-6;
  double acceptable_tolerance = 1e-3;
  int max_restoration_iterations = 8;
  int max_correction_steps = 6;
  int hessian_refresh = 0;  // iterations between difference refreshes of the reduced Hessian; 0: never
  double hessian_step = 1e-3;
  bool secant_corrections = true;  // Broyden updates of the corrections' matrix
  detail::LmSettings lm;
};

const std::vector<std::string> kOwnKeys = {"initial_trust_radius",       "min_trust_radius",    "max_trust_radius",
                                           "activity",                   "acceptable_tolerance",
                                           "max_restoration_iterations", "max_correction_steps",
                                           "hessian_refresh",            "hessian_step",
                                           "secant_corrections"};

Settings read_settings(const SolverOptions& options) {
  Settings s;
  s.lm = detail::read_lm_settings(options, "fpsqp", kOwnKeys);
  for (const auto& [key, value] : options.solver_specific) {
    if (std::find(kOwnKeys.begin(), kOwnKeys.end(), key) == kOwnKeys.end()) continue;
    if (key == "secant_corrections") {
      const std::string* word = std::get_if<std::string>(&value);
      if (word == nullptr || (*word != "yes" && *word != "no"))
        throw ConfigError("fpsqp: 'secant_corrections' takes \"yes\" or \"no\"");
      s.secant_corrections = *word == "yes";
      continue;
    }
    if (key == "max_correction_steps" || key == "hessian_refresh") {
      const int* count = std::get_if<int>(&value);
      if (count == nullptr || *count < 0) throw ConfigError("fpsqp: '" + key + "' takes an integer >= 0");
      (key == "hessian_refresh" ? s.hessian_refresh : s.max_correction_steps) = *count;
      continue;
    }
    const double number = detail::positive_option("fpsqp", key, value);
    if (key == "initial_trust_radius") s.initial_trust_radius = number;
    if (key == "min_trust_radius") s.min_trust_radius = number;
    if (key == "max_trust_radius") s.max_trust_radius = number;
    if (key == "activity") s.activity = number;
    if (key == "acceptable_tolerance") s.acceptable_tolerance = number;
    if (key == "hessian_step") s.hessian_step = number;
    if (key == "max_restoration_iterations") {
      if (std::get_if<int>(&value) == nullptr) throw ConfigError("fpsqp: 'max_restoration_iterations' takes an integer");
      s.max_restoration_iterations = static_cast<int>(number);
    }
  }
  if (s.min_trust_radius > s.initial_trust_radius || s.initial_trust_radius > s.max_trust_radius)
    throw ConfigError("fpsqp: needs min_trust_radius <= initial_trust_radius <= max_trust_radius");
  return s;
}

// A row of the working set: constraint row `index` (or variable `index` when `bound`), and which
// side holds it (+1 upper, −1 lower, 0 equality). The multiplier ν of ∇f + Aᵀν = 0 must be ≥ 0
// on an upper bound and ≤ 0 on a lower one.
struct WorkingRow {
  Eigen::Index index;
  bool bound;
  int side;
};

struct Step {
  Eigen::VectorXd d;           // the QP step (before the trust region)
  Eigen::VectorXd multipliers;  // per working row, least squares
  double stationarity = 0.0;    // ‖∇f + Aᵀν‖∞
};

// The step of the quadratic model for one trust radius, with the working set it ended on.
struct ModelStep {
  Step qp;
  std::vector<WorkingRow> working;
  bool at_working_set = true;  // every working row holds at z (none added as blocking)
};

// The symmetric part of M with its eigenvalues replaced by their absolute values, at least
// relative_floor times the largest (and 1e-12): a positive definite matrix of the same curvature
// magnitudes.
Eigen::MatrixXd absolute_eigenvalues(const Eigen::MatrixXd& M, double relative_floor) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(0.5 * (M + M.transpose()));
  Eigen::VectorXd curvature = eigen.eigenvalues().cwiseAbs();
  curvature = curvature.cwiseMax(std::max(relative_floor * curvature.maxCoeff(), 1e-12));
  return eigen.eigenvectors() * curvature.asDiagonal() * eigen.eigenvectors().transpose();
}

// The SVD of the working rows A (at least one): U and V of its numerical rank, 1/σ, and the
// null space Z; multipliers(∇f) are the least-squares ν of ∇f + Aᵀν = 0.
struct WorkingSvd {
  Eigen::MatrixXd U, V, Z;
  Eigen::VectorXd inverse_sigma;
  explicit WorkingSvd(const Eigen::MatrixXd& A) {
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeFullV);
    const Eigen::VectorXd& sigma = svd.singularValues();
    Eigen::Index rank = 0;
    while (rank < sigma.size() && sigma[rank] > 1e-10 * sigma[0]) ++rank;
    U = svd.matrixU().leftCols(rank);
    V = svd.matrixV().leftCols(rank);
    Z = svd.matrixV().rightCols(A.cols() - rank);
    inverse_sigma = sigma.head(rank).cwiseInverse();
  }
  Eigen::VectorXd multipliers(const Eigen::VectorXd& gradient) const {
    return -(U * (inverse_sigma.asDiagonal() * (V.transpose() * gradient)));
  }
};

// The null-space solution of min ∇f·d + ½dᵀBd s.t. A d = −r, and the least-squares multipliers.
Step solve_qp(const Eigen::MatrixXd& A, const Eigen::VectorXd& r, const Eigen::VectorXd& gradient,
              const Eigen::MatrixXd& B) {
  Step step;
  if (A.rows() == 0) {
    step.d = B.ldlt().solve(-gradient);
    step.stationarity = gradient.cwiseAbs().maxCoeff();
    return step;
  }
  const WorkingSvd svd(A);
  step.multipliers = svd.multipliers(gradient);
  step.stationarity = (gradient + A.transpose() * step.multipliers).cwiseAbs().maxCoeff();
  const Eigen::VectorXd range_step = -(svd.V * (svd.inverse_sigma.asDiagonal() * (svd.U.transpose() * r)));
  step.d = range_step;
  if (svd.Z.cols() > 0) {
    // B is positive definite on the null space it was refreshed on, but a working set changed by
    // the active-set passes has another null space, on which B's cross terms can make the reduced
    // matrix indefinite and the step uphill.
    const Eigen::MatrixXd reduced = absolute_eigenvalues(svd.Z.transpose() * B * svd.Z, 1e-10);
    step.d += svd.Z * reduced.ldlt().solve(-(svd.Z.transpose() * (gradient + B * range_step)));
  }
  return step;
}

// The working set's rows as a matrix A (constraint rows of J, unit rows for bounds).
Eigen::MatrixXd working_matrix(const std::vector<WorkingRow>& working, const Eigen::MatrixXd& J) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(working.size()), J.cols());
  for (size_t k = 0; k < working.size(); ++k) {
    const auto row = static_cast<Eigen::Index>(k);
    if (working[k].bound)
      A(row, working[k].index) = 1.0;
    else
      A.row(row) = J.row(working[k].index);
  }
  return A;
}

// The working rows' multipliers scattered onto the m constraint rows (bounds dropped: they
// multiply constant rows, which the Lagrangian's gradient does not see change).
Eigen::VectorXd constraint_row_multipliers(const std::vector<WorkingRow>& working, const Eigen::VectorXd& multipliers,
                                           Eigen::Index m) {
  Eigen::VectorXd rows = Eigen::VectorXd::Zero(m);
  for (size_t k = 0; k < working.size(); ++k)
    if (!working[k].bound) rows[working[k].index] += multipliers[static_cast<Eigen::Index>(k)];
  return rows;
}

void dense_jacobian(const std::vector<JacobianEntry>& structure, const Eigen::VectorXd& values, Eigen::MatrixXd& J) {
  J.setZero();
  for (size_t k = 0; k < structure.size(); ++k) J(structure[k].row, structure[k].col) = values[static_cast<Eigen::Index>(k)];
}

enum class Refresh { done, skipped, failed };

// Replaces the block of B on the null space Z of the working set by forward differences of the
// Lagrangian's gradient along Z's columns (one gradient and Jacobian per column, multipliers held),
// eigenvalues made positive by their absolute values. BFGS builds this curvature one step at a
// time; on a simulation-based NLP with a 30-dimensional null space that takes far more iterations
// than the 30 Jacobians of one refresh. `skipped` when a perturbed point does not evaluate or the
// time runs out, `failed` on an evaluation error that ends the solve.
Refresh refresh_reduced_hessian(SolveSession& session, const Eigen::VectorXd& z, const Eigen::VectorXd& gradient,
                                const Eigen::MatrixXd& J, const std::vector<WorkingRow>& working, double h,
                                Eigen::MatrixXd& B) {
  const Eigen::Index n = z.size(), m = J.rows();
  const Eigen::MatrixXd A = working_matrix(working, J);
  Eigen::MatrixXd Z = Eigen::MatrixXd::Identity(n, n);
  Eigen::VectorXd row_multipliers = Eigen::VectorXd::Zero(m);
  if (A.rows() > 0) {
    const WorkingSvd svd(A);
    Z = svd.Z;
    row_multipliers = constraint_row_multipliers(working, svd.multipliers(gradient), m);
  }
  if (Z.cols() == 0) return Refresh::skipped;
  const Eigen::VectorXd &lower = session.z_lower(), &upper = session.z_upper();
  const auto& structure = session.jacobian_structure();
  const Eigen::VectorXd lagrangian_gradient = gradient + J.transpose() * row_multipliers;
  Eigen::MatrixXd HZ(n, Z.cols()), Jk(m, n);
  Eigen::VectorXd gk(n), values(static_cast<Eigen::Index>(structure.size()));
  for (Eigen::Index k = 0; k < Z.cols(); ++k) {
    if (session.should_stop()) return session.stop_reason() == SolveSession::StopReason::evaluation_error ? Refresh::failed : Refresh::skipped;
    // Backwards where the forward point would leave the box.
    Eigen::VectorXd zk = z + h * Z.col(k);
    double signed_h = h;
    if ((zk.array() > upper.array()).any() || (zk.array() < lower.array()).any()) {
      zk = z - h * Z.col(k);
      signed_h = -h;
    }
    if (!session.gradient(zk.data(), gk.data()) || !session.jacobian_values(zk.data(), values.data()))
      return session.stop_reason() == SolveSession::StopReason::evaluation_error ? Refresh::failed : Refresh::skipped;
    dense_jacobian(structure, values, Jk);
    HZ.col(k) = (gk + Jk.transpose() * row_multipliers - lagrangian_gradient) / signed_h;
  }
  B += Z * (absolute_eigenvalues(Z.transpose() * HZ, 1e-8) - Z.transpose() * B * Z) * Z.transpose();
  // The new block and the old cross terms need not make a positive definite whole, which BFGS
  // and the other working sets' null spaces rely on.
  B = absolute_eigenvalues(B, 1e-8);
  return Refresh::done;
}

}  // namespace

SolveResult FeasiblePathSqpSolver::solve(const Problem& problem, const SolverOptions& options) {
  if (options.derivative_test) throw ConfigError("fpsqp has no derivative checker (derivative_test is an Ipopt option)");
  const Settings settings = read_settings(options);
  SolveSession session(problem, options);
  const Eigen::Index n = session.num_variables(), m = session.num_constraints();
  const auto& structure = session.jacobian_structure();
  const Eigen::VectorXd &lower = session.z_lower(), &upper = session.z_upper();
  const Eigen::VectorXd &g_lower = session.g_lower(), &g_upper = session.g_upper();
  const double tol = options.constraint_tolerance;

  Eigen::VectorXd z = session.initial_z();
  auto finish = [&](SolveStatus status, const std::string& why, int iterations) {
    SolveResult result = session.finish(status, name(), why, iterations, z.data());
    if (result.message.empty()) result.message = why;
    return result;
  };
  auto stopped_status = [&] {
    return session.stop_reason() == SolveSession::StopReason::time_limit ? SolveStatus::max_time
                                                                          : SolveStatus::user_stop;
  };

  // A feasible start, within the iteration limit (at most 100 Jacobians).
  constexpr int kStartRestorationIterations = 100;
  const detail::Restoration start = detail::restore_feasibility(
      session, z, settings.lm, tol, std::min(kStartRestorationIterations, options.max_iterations), false);
  if (start.outcome == detail::RestorationOutcome::evaluation_error)
    return finish(SolveStatus::evaluation_error, "restoring the starting point: " + start.message, 0);
  if (start.outcome == detail::RestorationOutcome::stopped) return finish(stopped_status(), start.message, 0);
  if (start.outcome == detail::RestorationOutcome::iteration_limit && options.max_iterations < kStartRestorationIterations)
    return finish(SolveStatus::max_iterations, "iteration limit while restoring the starting point", 0);
  if (start.outcome != detail::RestorationOutcome::feasible)
    return finish(SolveStatus::infeasible, "the starting point cannot be made feasible: " + start.message, 0);

  Eigen::VectorXd g(m), values(static_cast<Eigen::Index>(structure.size())), gradient(n);
  Eigen::MatrixXd J(m, n), B;
  // The previous iterate, for the BFGS update: z, ∇f, J and the constraint rows' multipliers (the
  // bounds' multipliers multiply constant rows, so they drop out of the Lagrangian's gradient change).
  Eigen::VectorXd z_previous, gradient_previous, row_multipliers_previous;
  Eigen::MatrixXd J_previous;
  bool has_previous = false;
  double radius = settings.initial_trust_radius;
  std::vector<double> accepted_costs;
  constexpr int kMaxRoundOffSteps = 3;
  constexpr double kLmRestorationReach = 1e3;  // lm restores what the corrections left within 1e3·tol
  int round_off_steps = 0;

  for (int iteration = 0;; ++iteration) {
    double f = 0.0;
    if (!session.objective(z.data(), f) || !session.gradient(z.data(), gradient.data()) ||
        !session.constraints(z.data(), g.data()) || !session.jacobian_values(z.data(), values.data()))
      return finish(SolveStatus::evaluation_error,
                    "the cost, constraints or derivatives evaluated to NaN or infinity at an iterate", iteration);
    dense_jacobian(structure, values, J);
    Eigen::VectorXd v;
    detail::scaled_violation(g, g_lower, g_upper, v);
    session.report_iteration(iteration, f, m > 0 ? v.cwiseAbs().maxCoeff() : 0.0);
    if (session.should_stop()) return finish(stopped_status(), "stopped at a feasible iterate", iteration);
    if (iteration >= options.max_iterations) return finish(SolveStatus::max_iterations, "iteration limit", iteration);

    if (!has_previous) {
      // The first quadratic model's scale makes its unconstrained step as long as the trust radius.
      B = Eigen::MatrixXd::Identity(n, n) * std::max(gradient.cwiseAbs().maxCoeff() / radius, 1e-8);
    } else {
      // Damped BFGS (Powell) on the Lagrangian's gradient, the old multipliers at both points.
      const Eigen::VectorXd s = z - z_previous;
      const Eigen::VectorXd y = gradient - gradient_previous + (J - J_previous).transpose() * row_multipliers_previous;
      const Eigen::VectorXd Bs = B * s;
      const double sBs = s.dot(Bs), sy = s.dot(y);
      if (sBs > 0.0) {
        const double theta = sy >= 0.2 * sBs ? 1.0 : 0.8 * sBs / (sBs - sy);
        const Eigen::VectorXd r = theta * y + (1.0 - theta) * Bs;
        const double sr = s.dot(r);
        if (sr > 0.0) B += r * r.transpose() / sr - Bs * Bs.transpose() / sBs;
      }
    }

    // The working set, and the rows whose multipliers say the cost wants to leave them.
    std::vector<WorkingRow> working;
    for (Eigen::Index i = 0; i < m; ++i) {
      if (J.row(i).cwiseAbs().maxCoeff() <= 1e-12) continue;  // no first-order information
      if (g_lower[i] == g_upper[i])
        working.push_back({i, false, 0});
      else if (g[i] >= g_upper[i] - settings.activity)
        working.push_back({i, false, +1});
      else if (g[i] <= g_lower[i] + settings.activity)
        working.push_back({i, false, -1});
    }
    for (Eigen::Index j = 0; j < n; ++j) {
      const double room = 1e-12 * std::max(1.0, std::abs(z[j]));
      if (z[j] >= upper[j] - room)
        working.push_back({j, true, +1});
      else if (z[j] <= lower[j] + room)
        working.push_back({j, true, -1});
    }
    if (settings.hessian_refresh > 0 && iteration % settings.hessian_refresh == 0 &&
        refresh_reduced_hessian(session, z, gradient, J, working, settings.hessian_step, B) == Refresh::failed)
      return finish(SolveStatus::evaluation_error, "evaluation failed while differencing the Hessian", iteration);
    // Active-set passes on the quadratic model: a row whose multiplier says the cost wants to
    // leave it is dropped (the most wrong one per pass); rows and bounds that the step, cut to the
    // trust radius, would cross are added, with the step ending on them. (Rows that only the uncut
    // step crosses would pull the cut step towards them for nothing, often uphill.)
    const auto model_step = [&](double trust_radius) {
      ModelStep step;
      step.working = working;
      std::vector<WorkingRow>& rows = step.working;
      for (int pass = 0;; ++pass) {
        const auto a = static_cast<Eigen::Index>(rows.size());
        const Eigen::MatrixXd A = working_matrix(rows, J);
        Eigen::VectorXd r(a);
        for (Eigen::Index k = 0; k < a; ++k) {
          const WorkingRow& w = rows[static_cast<size_t>(k)];
          r[k] = w.bound ? z[w.index] - (w.side > 0 ? upper[w.index] : lower[w.index])
                         : g[w.index] - (w.side >= 0 ? g_upper[w.index] : g_lower[w.index]);
        }
        step.at_working_set = r.size() == 0 || r.cwiseAbs().maxCoeff() <= settings.activity;
        // Rows that already hold get a tangent step: pulling them the last tolerance-sized bit onto
        // their surfaces would change the cost by more than the model's decrease near the optimum.
        for (Eigen::Index k = 0; k < a; ++k)
          if (std::abs(r[k]) <= settings.activity) r[k] = 0.0;
        step.qp = solve_qp(A, r, gradient, B);
        if (pass >= 20) break;
        Eigen::Index most_wrong = -1;
        double wrongness = 0.0;
        for (Eigen::Index k = 0; k < a; ++k) {
          const WorkingRow& w = rows[static_cast<size_t>(k)];
          const double wrong = -w.side * step.qp.multipliers[k] / std::max(A.row(k).norm(), 1e-300);
          if (w.side != 0 && wrong > wrongness) {
            wrongness = wrong;
            most_wrong = k;
          }
        }
        if (most_wrong >= 0) {
          rows.erase(rows.begin() + most_wrong);
          continue;
        }
        const auto in_working = [&](Eigen::Index index, bool bound) {
          return std::any_of(rows.begin(), rows.end(),
                             [&](const WorkingRow& w) { return w.index == index && w.bound == bound; });
        };
        const double length = step.qp.d.cwiseAbs().maxCoeff();
        const Eigen::VectorXd cut = length > trust_radius ? Eigen::VectorXd(step.qp.d * (trust_radius / length)) : step.qp.d;
        bool added = false;
        const Eigen::VectorXd g_step = g + J * cut;
        for (Eigen::Index i = 0; i < m; ++i) {
          if (g_lower[i] == g_upper[i] || in_working(i, false) || J.row(i).cwiseAbs().maxCoeff() <= 1e-12) continue;
          const int side = g_step[i] > g_upper[i] + tol ? +1 : g_step[i] < g_lower[i] - tol ? -1 : 0;
          if (side != 0) {
            rows.push_back({i, false, side});
            added = true;
          }
        }
        for (Eigen::Index j = 0; j < n; ++j) {
          if (in_working(j, true)) continue;
          const int side = z[j] + cut[j] > upper[j] ? +1 : z[j] + cut[j] < lower[j] ? -1 : 0;
          if (side != 0) {
            rows.push_back({j, true, side});
            added = true;
          }
        }
        if (!added) break;
      }
      return step;
    };
    ModelStep model = model_step(radius);
    const Step& qp = model.qp;
    // Multipliers of every constraint row, for the Lagrangian's gradient.
    row_multipliers_previous = constraint_row_multipliers(model.working, qp.multipliers, m);
    const double gradient_scale = std::max(1.0, gradient.cwiseAbs().maxCoeff());
    // Where no further progress can be made: acceptable if the projected gradient is small enough.
    const auto stalled = [&](const std::string& why) {
      const bool acceptable = qp.stationarity <= settings.acceptable_tolerance * gradient_scale;
      return finish(acceptable ? SolveStatus::acceptable : SolveStatus::other,
                    why + "; projected gradient " + detail::scientific(qp.stationarity), iteration);
    };
    if (options.print_level > 0)
      std::fprintf(stderr, "fpsqp %4d  f %.10e  projected gradient %.3e  |grad f| %.3e  radius %.3e  step %.3e  working rows %zu\n",
                   iteration, f, qp.stationarity, gradient_scale, radius, qp.d.cwiseAbs().maxCoeff(), model.working.size());
    if (model.at_working_set && qp.stationarity <= options.tolerance * gradient_scale)
      return finish(SolveStatus::converged,
                    "projected gradient " + detail::scientific(qp.stationarity) + " at a feasible point", iteration);
    // The cost no longer falls: 5 accepted steps lowered it by less than tolerance · |f|.
    accepted_costs.push_back(f);
    constexpr size_t window = 5;
    if (accepted_costs.size() > window &&
        accepted_costs[accepted_costs.size() - 1 - window] - f <= options.tolerance * std::abs(f))
      return stalled("the cost stopped falling");

    // Trust region on the step, restoration of the trial point, sufficient decrease.
    bool accepted = false;
    for (bool first = true; !accepted; first = false) {
      if (!first) model = model_step(radius);
      Eigen::VectorXd d = model.qp.d;
      const double length = d.cwiseAbs().maxCoeff();
      if (length > radius) d *= radius / length;
      const double predicted = -(gradient.dot(d) + 0.5 * d.dot(B * d));
      // Below the cost's round-off a decrease cannot be measured: such a step is taken when it
      // stays feasible and does not raise the cost beyond round-off, a few times in a row at most.
      const double round_off = 1e-14 * std::max(1.0, std::abs(f));
      const bool unmeasurable = predicted <= round_off;
      if (unmeasurable && ++round_off_steps > kMaxRoundOffSteps)
        return stalled("the model's decrease is at the cost's round-off");
      Eigen::VectorXd trial = z + d;
      // A step inside the trust region leaves a violation of order ‖d‖², which simplified Newton
      // through this iterate's Jacobian removes at the price of a few constraint evaluations;
      // Levenberg–Marquardt, a Jacobian per iteration, is the fallback.
      detail::Restoration restored;
      bool use_lm = true;
      std::string corrections = "none";
      if (settings.max_correction_steps > 0) {
        restored = detail::restore_with_fixed_jacobian(session, trial, J, tol, settings.max_correction_steps,
                                                       settings.secant_corrections);
        corrections = restored.message;
        // Where the corrections stalled far from the constraints the step was too long for their
        // curvature; a shorter one is cheaper than lm's Jacobians (which failed on such steps).
        use_lm = (restored.outcome == detail::RestorationOutcome::stalled ||
                  restored.outcome == detail::RestorationOutcome::iteration_limit) &&
                 restored.violation <= kLmRestorationReach * tol;
      }
      if (use_lm)
        restored = detail::restore_feasibility(session, trial, settings.lm, tol, settings.max_restoration_iterations, false);
      if (restored.outcome == detail::RestorationOutcome::stopped)
        return finish(stopped_status(), "stopped at a feasible iterate", iteration);
      if (session.stop_reason() == SolveSession::StopReason::evaluation_error)
        return finish(SolveStatus::evaluation_error, "evaluation failed in the restoration", iteration);
      double f_trial = std::nan("");
      const bool evaluated = restored.outcome == detail::RestorationOutcome::feasible && session.objective(trial.data(), f_trial);
      if (options.print_level > 1)
        std::fprintf(stderr, "fpsqp        trial: step %.3e  predicted %.3e  actual %.3e  corrections: %s; restoration %s (%s)\n",
                     d.cwiseAbs().maxCoeff(), predicted, f - f_trial, corrections.c_str(),
                     restored.outcome == detail::RestorationOutcome::feasible ? "feasible" : "failed",
                     restored.message.c_str());
      if (evaluated &&
          (unmeasurable ? f_trial <= f + 100 * round_off : f_trial <= f - 1e-4 * predicted && f_trial < f)) {
        if (!unmeasurable) round_off_steps = 0;
        const double ratio = predicted > 0.0 ? (f - f_trial) / predicted : 1.0;
        if (ratio > 0.75 && length >= radius) radius = std::min(2.0 * radius, settings.max_trust_radius);
        if (ratio < 0.25) radius = std::max(radius / 2.0, settings.min_trust_radius);
        z_previous = z;
        gradient_previous = gradient;
        J_previous = J;
        has_previous = true;
        z = trial;
        accepted = true;
        break;
      }
      radius = std::min(radius, length) / 4.0;
      if (radius < settings.min_trust_radius) return stalled("the trust region collapsed");
    }
  }
}

std::unique_ptr<Solver> make_feasible_path_sqp_solver() { return std::make_unique<FeasiblePathSqpSolver>(); }

}  // namespace gait::opt
