#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "gait/numerics/bracketed_root.hpp"
#include "gait/sim/simulate.hpp"

namespace gait::sim {

namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::RowVectorXd;
using Eigen::VectorXd;

// A crossing this close to tangential has no well-defined event-time derivative.
constexpr double grazing_relative_threshold = 1e-10;

std::string cvodes_flag_name(int flag) {
  char* raw = CVodeGetReturnFlagName(flag);  // malloc'ed by SUNDIALS
  std::string name = raw != nullptr ? raw : "CV_UNKNOWN";
  std::free(raw);
  return name;
}

// Setup calls failing means a bug here or an impossible state, not bad user input.
void require_cvodes(int flag, const char* call) {
  if (flag < 0)
    throw gait::Error(ExitCode::software,
                      std::string("CVODES call ") + call + " failed with " + cvodes_flag_name(flag));
}

void require_size(Index actual, Index expected, const char* what) {
  if (actual != expected)
    throw ConfigError(std::string("HybridSystem::") + what + " produced size " + std::to_string(actual) +
                      ", expected " + std::to_string(expected) + " (outputs must keep their pre-sized shape)");
}

void require_shape(const MatrixXd& m, Index rows, Index cols, const char* what) {
  if (m.rows() != rows || m.cols() != cols)
    throw ConfigError(std::string("HybridSystem::") + what + " produced a " + std::to_string(m.rows()) + " x " +
                      std::to_string(m.cols()) + " matrix, expected " + std::to_string(rows) + " x " +
                      std::to_string(cols));
}

Eigen::Map<VectorXd> as_eigen(N_Vector v, Index n) { return {N_VGetArrayPointer(v), n}; }

/// Dense direct solver for CVODES's Newton matrices A = I − γ ∂f/∂x that uses the structure of
/// hybrid closed loops: states with zero flow (correction memory: zero rows of ∂f/∂x, so rows of
/// A that are unit rows) and states nothing depends on (integrals: zero columns). With R the
/// former, Z the latter and C the rest, A x = b splits into
///   x_R = b_R / A_RR,  A_CC x_C = b_C − A_CR x_R,  x_Z = (b_Z − A_ZC x_C − A_ZR x_R) / A_ZZ
/// (A_RR, A_ZZ diagonal): one LU of the core block instead of the whole matrix. The structure is
/// read from the exact zeros of A at every setup, so any HybridSystem works (with no structure,
/// C is everything). With sensitivities this solve runs once per column and Newton iteration.
class StructuredDenseSolver {
 public:
  explicit StructuredDenseSolver(Index n) : n_(n), lu_(n, n), work_(n), rhs_(n), pivots_(static_cast<size_t>(n)) {
    core_.reserve(static_cast<size_t>(n));
    row_free_.reserve(static_cast<size_t>(n));
    col_free_.reserve(static_cast<size_t>(n));
  }

  /// Classifies the states and factors A_CC by partial pivoting. Returns SUNLS_LUFACT_FAIL
  /// (recoverable: CVODES retries with a smaller step) for a singular matrix.
  int setup(const double* a) {
    auto A = [&](Index i, Index j) { return a[i + j * n_]; };
    core_.clear();
    row_free_.clear();
    col_free_.clear();
    for (Index k = 0; k < n_; ++k) {
      bool zero_row = true, zero_col = true;
      for (Index j = 0; j < n_ && (zero_row || zero_col); ++j) {
        if (j == k) continue;
        if (A(k, j) != 0.0) zero_row = false;
        if (A(j, k) != 0.0) zero_col = false;
      }
      if ((zero_row || zero_col) && A(k, k) == 0.0) return SUNLS_LUFACT_FAIL;
      (zero_row ? row_free_ : zero_col ? col_free_ : core_).push_back(static_cast<int>(k));
    }
    const Index c = static_cast<Index>(core_.size());
    for (Index j = 0; j < c; ++j)
      for (Index i = 0; i < c; ++i) lu_(i, j) = A(core_[static_cast<size_t>(i)], core_[static_cast<size_t>(j)]);
    for (Index k = 0; k < c; ++k) {
      Index pivot = k;
      for (Index i = k + 1; i < c; ++i)
        if (std::abs(lu_(i, k)) > std::abs(lu_(pivot, k))) pivot = i;
      pivots_[static_cast<size_t>(k)] = static_cast<int>(pivot);
      if (lu_(pivot, k) == 0.0) return SUNLS_LUFACT_FAIL;
      if (pivot != k)
        for (Index j = 0; j < c; ++j) std::swap(lu_(k, j), lu_(pivot, j));
      const double inverse = 1.0 / lu_(k, k);
      for (Index i = k + 1; i < c; ++i) lu_(i, k) *= inverse;
      for (Index j = k + 1; j < c; ++j) {
        const double u = lu_(k, j);
        if (u == 0.0) continue;
        for (Index i = k + 1; i < c; ++i) lu_(i, j) -= lu_(i, k) * u;
      }
    }
    return SUNLS_SUCCESS;
  }

  /// x = A⁻¹ b for the A of the last setup (x and b may alias).
  void solve(const double* a, double* x, const double* b) {
    auto A = [&](Index i, Index j) { return a[i + j * n_]; };
    for (int k : row_free_) work_[k] = b[k] / A(k, k);
    const Index c = static_cast<Index>(core_.size());
    for (Index i = 0; i < c; ++i) {
      const int row = core_[static_cast<size_t>(i)];
      double r = b[row];
      for (int k : row_free_) r -= A(row, k) * work_[k];
      rhs_(i) = r;
    }
    for (Index k = 0; k < c; ++k) {
      const Index pivot = pivots_[static_cast<size_t>(k)];
      if (pivot != k) std::swap(rhs_(k), rhs_(pivot));
    }
    for (Index j = 0; j < c; ++j) {
      const double v = rhs_(j);
      if (v != 0.0)
        for (Index i = j + 1; i < c; ++i) rhs_(i) -= lu_(i, j) * v;
    }
    for (Index j = c - 1; j >= 0; --j) {
      rhs_(j) /= lu_(j, j);
      const double v = rhs_(j);
      if (v != 0.0)
        for (Index i = 0; i < j; ++i) rhs_(i) -= lu_(i, j) * v;
    }
    for (Index i = 0; i < c; ++i) work_[core_[static_cast<size_t>(i)]] = rhs_(i);
    for (int z : col_free_) {
      double r = b[z];
      for (int j : core_) r -= A(z, j) * work_[j];
      for (int k : row_free_) r -= A(z, k) * work_[k];
      work_[z] = r / A(z, z);
    }
    for (Index k = 0; k < n_; ++k) x[k] = work_[k];
  }

  /// The SUNDIALS linear-solver object delegating to this one (freed by SUNLinSolFree).
  SUNLinearSolver make(SUNContext context) {
    SUNLinearSolver s = SUNLinSolNewEmpty(context);
    if (s == nullptr) return nullptr;
    s->content = this;
    s->ops->gettype = [](SUNLinearSolver) { return SUNLINEARSOLVER_DIRECT; };
    s->ops->getid = [](SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; };
    s->ops->initialize = [](SUNLinearSolver) { return static_cast<int>(SUNLS_SUCCESS); };
    s->ops->setup = [](SUNLinearSolver self, SUNMatrix m) {
      auto& solver = *static_cast<StructuredDenseSolver*>(self->content);
      solver.last_flag_ = solver.setup(SUNDenseMatrix_Data(m));
      return static_cast<int>(solver.last_flag_);
    };
    s->ops->solve = [](SUNLinearSolver self, SUNMatrix m, N_Vector x, N_Vector b, sunrealtype) {
      auto& solver = *static_cast<StructuredDenseSolver*>(self->content);
      solver.solve(SUNDenseMatrix_Data(m), N_VGetArrayPointer(x), N_VGetArrayPointer(b));
      return static_cast<int>(SUNLS_SUCCESS);
    };
    s->ops->lastflag = [](SUNLinearSolver self) {
      return static_cast<sunindextype>(static_cast<StructuredDenseSolver*>(self->content)->last_flag_);
    };
    s->ops->free = [](SUNLinearSolver self) {
      if (self == nullptr) return static_cast<int>(SUNLS_SUCCESS);
      self->content = nullptr;
      SUNLinSolFreeEmpty(self);
      return static_cast<int>(SUNLS_SUCCESS);
    };
    return s;
  }

 private:
  Index n_;
  MatrixXd lu_;
  VectorXd work_;
  VectorXd rhs_;  ///< right-hand side and solution of the core system
  std::vector<int> pivots_;
  std::vector<int> core_, row_free_, col_free_;
  int last_flag_ = SUNLS_SUCCESS;
};

}  // namespace

std::string to_string(StopReason reason) {
  switch (reason) {
    case StopReason::reached_stop_event: return "reached_stop_event";
    case StopReason::reached_stop_time: return "reached_stop_time";
    case StopReason::reached_event_count: return "reached_event_count";
    case StopReason::max_events: return "max_events";
    case StopReason::t_max: return "t_max";
    case StopReason::terminal_guard: return "terminal_guard";
    case StopReason::grazing_event: return "grazing_event";
    case StopReason::integrator_failure: return "integrator_failure";
  }
  return "unknown";
}

void SimulationOptions::validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    throw ConfigError("simulation option " + field + ": " + why);
  };
  if (!(rel_tol > 0.0) || !std::isfinite(rel_tol)) bad("rel_tol", "must be a positive number");
  if (!(abs_tol > 0.0) || !std::isfinite(abs_tol)) bad("abs_tol", "must be a positive number");
  if (!(max_step >= 0.0) || !std::isfinite(max_step)) bad("max_step", "must be >= 0 (0 = no limit)");
  if (max_num_steps < 1) bad("max_num_steps", "must be >= 1");
  if (max_order < 0) bad("max_order", "must be >= 0 (0 = method default)");
  if (method == Method::cvodes_bdf && max_order > 5) bad("max_order", "BDF order is at most 5");
  if (method == Method::cvodes_adams && max_order > 12) bad("max_order", "Adams order is at most 12");
  if (max_events < 1) bad("max_events", "must be >= 1");
  if (!(t_max > 0.0) || !std::isfinite(t_max)) bad("t_max", "must be a positive finite time");
  if (!(sample_dt >= 0.0) || !std::isfinite(sample_dt)) bad("sample_dt", "must be >= 0 (0 = every internal step)");
  if (extremum_rows.size() > 0 && !extremum_rows.allFinite()) bad("extremum_rows", "must be finite");
  if (sensitivity_directions < 0) bad("sensitivity_directions", "must be >= 0 (0 = all of (x0, p))");
  if (sensitivity_directions > 0 && !sensitivities) bad("sensitivity_directions", "needs sensitivities = true");
  // The extrema need a return after every internal step, which a sampled trajectory does not give.
  if (extremum_rows.size() > 0 && record_trajectory && sample_dt > 0.0)
    bad("extremum_rows", "cannot be combined with a sampled trajectory (record every step, sample_dt = 0, or none)");
}

StopCondition StopCondition::at_event(int domain, int guard, Side side, int occurrence) {
  StopCondition stop;
  stop.kind = Kind::at_event;
  stop.domain = domain;
  stop.guard = guard;
  stop.side = side;
  stop.occurrence = occurrence;
  return stop;
}

StopCondition StopCondition::at_time(double time) {
  StopCondition stop;
  stop.kind = Kind::at_time;
  stop.time = time;
  return stop;
}

StopCondition StopCondition::after_events(int num_events, Side side) {
  StopCondition stop;
  stop.kind = Kind::after_events;
  stop.num_events = num_events;
  stop.side = side;
  return stop;
}

struct Simulator::Impl {
  const HybridSystem* system;
  SimulationOptions options;
  int n = 0;
  int np = 0;
  int ns = 0;  // sensitivity columns: n (x0) + np (p), or the seed directions
  bool seeded = false;
  MatrixXd seed_x, seed_p;  ///< the seed matrix Z split into its x0 (n) and p (np) rows

  SUNContext context = nullptr;
  void* cvode = nullptr;
  N_Vector y = nullptr;
  N_Vector* yS = nullptr;
  SUNMatrix jacobian_matrix = nullptr;
  std::unique_ptr<StructuredDenseSolver> structured_solver;
  SUNLinearSolver linear_solver = nullptr;
  bool initialized = false;
  bool sens_initialized = false;

  // State shared with the C callbacks of the current run.
  int domain = 0;
  int num_guards = 0;
  VectorXd params;
  VectorXd x_cb, xdot_cb, g_cb;
  MatrixXd dfdx_cb, dfdp_cb;
  MatrixXd sens_cb, sens_dot_cb;  ///< all sensitivity columns and their derivatives, n × (n + np)
  VectorXd jacobian_cache_x;
  double jacobian_cache_t = 0.0;
  int jacobian_cache_domain = -1;
  bool jacobian_cache_valid = false;
  std::exception_ptr pending_exception;
  std::string cvodes_message;

  // Event and sensitivity workspaces.
  std::vector<int> root_direction, roots_found;
  VectorXd x_start, x_minus, x_plus, f_minus, f_plus, sample_outputs;
  MatrixXd S, M_minus, M_plus, reset_dx, reset_dp;
  RowVectorXd dgdx, dgdp, dtau;

  // Extrema of SimulationOptions::extremum_rows.
  int num_extrema = 0;
  N_Vector interpolated = nullptr;         ///< the interpolant or its derivative at one time
  N_Vector* interpolated_sens = nullptr;   ///< the sensitivities at an interior extremum
  VectorXd slope_begin, slope_end;         ///< r·ẋ at both ends of the step being scanned
  MatrixXd S_interior;
  RowVectorXd extremum_derivative;
  double scan_from = 0.0;                  ///< where the next internal step to scan begins

  Impl(const HybridSystem& sys, const SimulationOptions& opts) : system(&sys), options(opts) {
    options.validate();
    n = system->state_dim();
    np = system->param_dim();
    if (n < 1) throw ConfigError("HybridSystem::state_dim() must be >= 1, got " + std::to_string(n));
    if (np < 0) throw ConfigError("HybridSystem::param_dim() must be >= 0, got " + std::to_string(np));
    if (system->num_domains() < 1) throw ConfigError("HybridSystem::num_domains() must be >= 1");
    seeded = options.sensitivity_directions > 0;
    ns = seeded ? options.sensitivity_directions : n + np;
    if (seeded) {
      seed_x.resize(n, ns);
      seed_p.resize(np, ns);
    }

    x_cb.resize(n);
    jacobian_cache_x.resize(n);
    xdot_cb.resize(n);
    dfdx_cb.resize(n, n);
    if (options.sensitivities) {
      sens_cb.resize(n, ns);
      sens_dot_cb.resize(n, ns);
    }
    dfdp_cb.resize(n, np);
    x_start.resize(n);
    x_minus.resize(n);
    x_plus.resize(n);
    f_minus.resize(n);
    f_plus.resize(n);
    S.resize(n, ns);
    M_minus.resize(n, ns);
    M_plus.resize(n, ns);
    reset_dx.resize(n, n);
    reset_dp.resize(n, np);
    dgdx.resize(n);
    dgdp.resize(np);
    dtau.resize(ns);
    num_extrema = static_cast<int>(options.extremum_rows.rows());
    if (num_extrema > 0 && options.extremum_rows.cols() != n)
      throw ConfigError("simulation option extremum_rows: has " + std::to_string(options.extremum_rows.cols()) +
                        " columns, the system's state has " + std::to_string(n));
    if (num_extrema > 0) {
      slope_begin.resize(num_extrema);
      slope_end.resize(num_extrema);
      S_interior.resize(n, ns);
      extremum_derivative.resize(ns);
    }

    require_cvodes(SUNContext_Create(nullptr, &context), "SUNContext_Create");
    try {
      const int lmm = options.method == SimulationOptions::Method::cvodes_bdf ? CV_BDF : CV_ADAMS;
      cvode = CVodeCreate(lmm, context);
      if (cvode == nullptr) throw gait::Error(ExitCode::software, "CVodeCreate returned null");
      y = N_VNew_Serial(n, context);
      if (y == nullptr) throw gait::Error(ExitCode::software, "N_VNew_Serial returned null");
      // Fused and vector-array kernels: CVODES then updates all sensitivity columns per call
      // instead of one N_Vector operation per column. The clones below inherit the setting.
      require_cvodes(N_VEnableFusedOps_Serial(y, SUNTRUE), "N_VEnableFusedOps_Serial");
      if (options.sensitivities) {
        yS = N_VCloneVectorArray(ns, y);
        if (yS == nullptr) throw gait::Error(ExitCode::software, "N_VCloneVectorArray returned null");
      }
      if (num_extrema > 0) {
        interpolated = N_VClone(y);
        if (interpolated == nullptr) throw gait::Error(ExitCode::software, "N_VClone returned null");
        if (options.sensitivities) {
          interpolated_sens = N_VCloneVectorArray(ns, y);
          if (interpolated_sens == nullptr) throw gait::Error(ExitCode::software, "N_VCloneVectorArray returned null");
        }
      }
      jacobian_matrix = SUNDenseMatrix(n, n, context);
      structured_solver = std::make_unique<StructuredDenseSolver>(n);
      linear_solver = structured_solver->make(context);
      if (jacobian_matrix == nullptr || linear_solver == nullptr)
        throw gait::Error(ExitCode::software, "dense matrix or linear solver creation failed");
    } catch (...) {
      release();
      throw;
    }
  }

  ~Impl() { release(); }

  void release() {
    if (cvode != nullptr) CVodeFree(&cvode);
    if (linear_solver != nullptr) SUNLinSolFree(linear_solver);
    if (jacobian_matrix != nullptr) SUNMatDestroy(jacobian_matrix);
    if (yS != nullptr) N_VDestroyVectorArray(yS, ns);
    if (interpolated_sens != nullptr) N_VDestroyVectorArray(interpolated_sens, ns);
    if (interpolated != nullptr) N_VDestroy(interpolated);
    if (y != nullptr) N_VDestroy(y);
    if (context != nullptr) SUNContext_Free(&context);
    cvode = nullptr;
    linear_solver = nullptr;
    jacobian_matrix = nullptr;
    yS = nullptr;
    interpolated_sens = nullptr;
    interpolated = nullptr;
    y = nullptr;
    context = nullptr;
  }

  // The staggered corrector evaluates the sensitivity right-hand side once per Newton iteration
  // at the same corrected state, and the Newton matrix is often set up at a state just used:
  // the model Jacobians are computed once per (domain, t, x) and reused.
  void update_flow_jacobians(double t, N_Vector y) {
    const auto x = as_eigen(y, n);
    if (jacobian_cache_valid && jacobian_cache_domain == domain && jacobian_cache_t == t && x == jacobian_cache_x) return;
    jacobian_cache_valid = false;
    jacobian_cache_x = x;
    system->flow_jacobians(domain, t, jacobian_cache_x, params, dfdx_cb, dfdp_cb);
    require_shape(dfdx_cb, n, n, "flow_jacobians (dfdx)");
    require_shape(dfdp_cb, n, np, "flow_jacobians (dfdp)");
    jacobian_cache_domain = domain;
    jacobian_cache_t = t;
    jacobian_cache_valid = true;
  }

  // ---- C callbacks: no exception may cross into CVODES. ----

  static int rhs_callback(sunrealtype t, N_Vector y, N_Vector ydot, void* user_data) {
    auto& self = *static_cast<Impl*>(user_data);
    try {
      self.x_cb = as_eigen(y, self.n);
      self.system->flow(self.domain, t, self.x_cb, self.params, self.xdot_cb);
      require_size(self.xdot_cb.size(), self.n, "flow");
      as_eigen(ydot, self.n) = self.xdot_cb;
      return self.xdot_cb.allFinite() ? 0 : 1;  // recoverable: CVODES retries with a smaller step
    } catch (...) {
      self.pending_exception = std::current_exception();
      return -1;
    }
  }

  static int root_callback(sunrealtype t, N_Vector y, sunrealtype* gout, void* user_data) {
    auto& self = *static_cast<Impl*>(user_data);
    try {
      self.x_cb = as_eigen(y, self.n);
      self.system->guards(self.domain, t, self.x_cb, self.params, self.g_cb);
      require_size(self.g_cb.size(), self.num_guards, "guards");
      Eigen::Map<VectorXd>(gout, self.num_guards) = self.g_cb;
      return self.g_cb.allFinite() ? 0 : 1;
    } catch (...) {
      self.pending_exception = std::current_exception();
      return -1;
    }
  }

  static int jacobian_callback(sunrealtype t, N_Vector y, N_Vector /*fy*/, SUNMatrix jac, void* user_data,
                               N_Vector, N_Vector, N_Vector) {
    auto& self = *static_cast<Impl*>(user_data);
    try {
      self.update_flow_jacobians(t, y);
      Eigen::Map<MatrixXd>(SUNDenseMatrix_Data(jac), self.n, self.n) = self.dfdx_cb;
      return self.dfdx_cb.allFinite() ? 0 : 1;
    } catch (...) {
      self.pending_exception = std::current_exception();
      return -1;
    }
  }

  // All sensitivity columns at once: sdot_j = df/dx s_j + df/dz_j, with df/dz = [0 | df/dp]
  // (seeded: df/dz Z = df/dp Z_p).
  static int sens_rhs_callback(int num_sens, sunrealtype t, N_Vector y, N_Vector /*ydot*/, N_Vector* yS,
                               N_Vector* ySdot, void* user_data, N_Vector, N_Vector) {
    auto& self = *static_cast<Impl*>(user_data);
    try {
      self.update_flow_jacobians(t, y);
      // One matrix product for all columns (blocked, vectorised) instead of one product each.
      for (int j = 0; j < num_sens; ++j) self.sens_cb.col(j) = as_eigen(yS[j], self.n);
      self.sens_dot_cb.leftCols(num_sens).noalias() = self.dfdx_cb * self.sens_cb.leftCols(num_sens);
      if (self.seeded) self.sens_dot_cb.noalias() += self.dfdp_cb * self.seed_p;
      for (int j = 0; j < num_sens; ++j) {
        auto sdot = as_eigen(ySdot[j], self.n);
        sdot = self.sens_dot_cb.col(j);
        if (!self.seeded && j >= self.n) sdot += self.dfdp_cb.col(j - self.n);
      }
      return self.dfdx_cb.allFinite() && self.dfdp_cb.allFinite() ? 0 : 1;
    } catch (...) {
      self.pending_exception = std::current_exception();
      return -1;
    }
  }

  static void error_handler(int error_code, const char* /*module*/, const char* function, char* message,
                            void* user_data) {
    if (error_code >= 0) return;  // warnings (e.g. t + h == t) are not failures
    auto& self = *static_cast<Impl*>(user_data);
    try {
      self.cvodes_message = std::string(function != nullptr ? function : "CVODES") + ": " +
                            (message != nullptr ? message : "");
    } catch (...) {
    }
  }

  void rethrow_pending() {
    if (pending_exception) {
      std::exception_ptr e = std::exchange(pending_exception, nullptr);
      std::rethrow_exception(e);
    }
  }

  // ---- integrator set-up per flow segment ----

  void configure_once(double t0) {
    require_cvodes(CVodeInit(cvode, rhs_callback, t0, y), "CVodeInit");
    require_cvodes(CVodeSetUserData(cvode, this), "CVodeSetUserData");
    require_cvodes(CVodeSetErrHandlerFn(cvode, error_handler, this), "CVodeSetErrHandlerFn");
    require_cvodes(CVodeSStolerances(cvode, options.rel_tol, options.abs_tol), "CVodeSStolerances");
    require_cvodes(CVodeSetLinearSolver(cvode, linear_solver, jacobian_matrix), "CVodeSetLinearSolver");
    require_cvodes(CVodeSetJacFn(cvode, jacobian_callback), "CVodeSetJacFn");
    require_cvodes(CVodeSetMaxStep(cvode, options.max_step), "CVodeSetMaxStep");
    require_cvodes(CVodeSetMaxNumSteps(cvode, options.max_num_steps), "CVodeSetMaxNumSteps");
    if (options.max_order > 0) require_cvodes(CVodeSetMaxOrd(cvode, options.max_order), "CVodeSetMaxOrd");
    require_cvodes(CVodeSetNoInactiveRootWarn(cvode), "CVodeSetNoInactiveRootWarn");
    initialized = true;
  }

  int corrector() const {
    return options.sensitivity_corrector == SimulationOptions::SensitivityCorrector::simultaneous ? CV_SIMULTANEOUS
                                                                                                   : CV_STAGGERED;
  }

  void begin_segment(int segment_domain, double t, double t_stop) {
    domain = segment_domain;
    as_eigen(y, n) = x_start;
    if (!initialized)
      configure_once(t);
    else
      require_cvodes(CVodeReInit(cvode, t, y), "CVodeReInit");

    if (options.sensitivities) {
      for (int j = 0; j < ns; ++j) as_eigen(yS[j], n) = S.col(j);
      if (!sens_initialized) {
        require_cvodes(CVodeSensInit(cvode, ns, corrector(), sens_rhs_callback, yS), "CVodeSensInit");
        require_cvodes(CVodeSensEEtolerances(cvode), "CVodeSensEEtolerances");
        require_cvodes(CVodeSetSensErrCon(cvode, options.sensitivity_error_control ? SUNTRUE : SUNFALSE),
                       "CVodeSetSensErrCon");
        sens_initialized = true;
      } else {
        require_cvodes(CVodeSensReInit(cvode, corrector(), yS), "CVodeSensReInit");
      }
    }

    num_guards = system->num_guards(domain);
    if (num_guards < 0) throw ConfigError("HybridSystem::num_guards(" + std::to_string(domain) + ") is negative");
    g_cb.resize(num_guards);
    root_direction.resize(num_guards);
    roots_found.resize(num_guards);
    for (int i = 0; i < num_guards; ++i) {
      const int direction = system->guard_direction(domain, i);
      if (direction < -1 || direction > 1)
        throw ConfigError("HybridSystem::guard_direction(" + std::to_string(domain) + ", " + std::to_string(i) +
                          ") must be -1, 0 or +1, got " + std::to_string(direction));
      root_direction[i] = direction;
    }
    require_cvodes(CVodeRootInit(cvode, num_guards, num_guards > 0 ? root_callback : nullptr), "CVodeRootInit");
    if (num_guards > 0) require_cvodes(CVodeSetRootDirection(cvode, root_direction.data()), "CVodeSetRootDirection");
    require_cvodes(CVodeSetStopTime(cvode, t_stop), "CVodeSetStopTime");
    cvodes_message.clear();
  }

  void collect_stats(IntegratorStats& stats) const {
    long value = 0;
    if (CVodeGetNumSteps(cvode, &value) == CV_SUCCESS) stats.steps += value;
    if (CVodeGetNumRhsEvals(cvode, &value) == CV_SUCCESS) stats.rhs_evals += value;
    if (CVodeGetNumJacEvals(cvode, &value) == CV_SUCCESS) stats.jacobian_evals += value;
    if (CVodeGetNumGEvals(cvode, &value) == CV_SUCCESS) stats.guard_evals += value;
    if (options.sensitivities && CVodeGetSensNumRhsEvals(cvode, &value) == CV_SUCCESS) stats.sens_rhs_evals += value;
  }

  void record_sample(TrajectorySegment& segment, double t, const VectorXd& x) {
    segment.time.push_back(t);
    segment.state_data.insert(segment.state_data.end(), x.data(), x.data() + n);
    const auto channels = static_cast<Index>(segment.output_names.size());
    if (channels > 0) {
      sample_outputs.resize(channels);
      system->outputs(segment.domain, t, x, params, sample_outputs);
      require_size(sample_outputs.size(), channels, "outputs");
      segment.output_data.insert(segment.output_data.end(), sample_outputs.data(), sample_outputs.data() + channels);
    }
  }

  void read_sensitivities() {
    sunrealtype t_sens = 0.0;
    require_cvodes(CVodeGetSens(cvode, &t_sens, yS), "CVodeGetSens");
    for (int j = 0; j < ns; ++j) S.col(j) = as_eigen(yS[j], n);
  }

  // A candidate state for every extremum row; D is its total derivative w.r.t. (x0, p), if known.
  void consider_extremum(SimulationResult& result, double t, int at_domain, Eigen::Ref<const VectorXd> x,
                         const MatrixXd* D) {
    consider_extremum_lazily(result, t, at_domain, x, [D] { return D; });
  }
  // The same with the derivative computed only if the state is a new extremum of some row.
  template <class Derivative>
  void consider_extremum_lazily(SimulationResult& result, double t, int at_domain, Eigen::Ref<const VectorXd> x,
                                Derivative&& derivative) {
    const MatrixXd* D = nullptr;
    bool known = false;
    const auto take = [&](StateExtremum& e, int row, double v) {
      if (!known) {
        D = derivative();
        known = true;
      }
      record_extremum(e, row, v, t, at_domain, D);
    };
    for (int i = 0; i < num_extrema; ++i) {
      const double v = options.extremum_rows.row(i).dot(x);
      if (v > result.maxima[static_cast<size_t>(i)].value) take(result.maxima[static_cast<size_t>(i)], i, v);
      if (v < result.minima[static_cast<size_t>(i)].value) take(result.minima[static_cast<size_t>(i)], i, v);
    }
  }

  // Allocation-free once the result's extrema are sized (they are, at the start of a run).
  void record_extremum(StateExtremum& e, int row, double v, double t, int at_domain, const MatrixXd* D) {
    e.value = v;
    e.time = t;
    e.domain = at_domain;
    if (D == nullptr) return;
    extremum_derivative.noalias() = options.extremum_rows.row(row) * *D;
    if (seeded) {
      e.d_dseed = extremum_derivative;
      return;
    }
    e.d_dx0 = extremum_derivative.head(n);
    e.d_dp = extremum_derivative.tail(np);
  }

  // r·ẋ(t) of every row, on the interpolant of the last internal step.
  void interpolated_slopes(double t, VectorXd& out) {
    require_cvodes(CVodeGetDky(cvode, t, 1, interpolated), "CVodeGetDky");
    out.noalias() = options.extremum_rows * as_eigen(interpolated, n);
  }

  // Interior extrema inside the internal step [a, b] (the last one CVODES took, or its part up to
  // a root): where r·ẋ changes sign, located by regula falsi (Illinois) on the interpolant.
  void scan_step(SimulationResult& result, double a, double b, int at_domain) {
    if (!(b > a)) return;
    interpolated_slopes(a, slope_begin);
    interpolated_slopes(b, slope_end);
    for (int i = 0; i < num_extrema; ++i) {
      const double fa0 = slope_begin[i], fb0 = slope_end[i];
      const bool maximum = fa0 > 0.0 && fb0 < 0.0, minimum = fa0 < 0.0 && fb0 > 0.0;
      if (!maximum && !minimum) continue;
      const auto slope = [&](double t) {
        require_cvodes(CVodeGetDky(cvode, t, 1, interpolated), "CVodeGetDky");
        return options.extremum_rows.row(i).dot(as_eigen(interpolated, n));
      };
      const double t_star = numerics::illinois_root(slope, a, b, fa0, fb0, 1e-13 * (1.0 + std::abs(b)), 0.0, 60).last;
      require_cvodes(CVodeGetDky(cvode, t_star, 0, interpolated), "CVodeGetDky");
      const double v = options.extremum_rows.row(i).dot(as_eigen(interpolated, n));
      StateExtremum& e = maximum ? result.maxima[static_cast<size_t>(i)] : result.minima[static_cast<size_t>(i)];
      if (maximum ? !(v > e.value) : !(v < e.value)) continue;
      const MatrixXd* D = nullptr;
      if (options.sensitivities) {
        require_cvodes(CVodeGetSensDky(cvode, t_star, 0, interpolated_sens), "CVodeGetSensDky");
        for (int j = 0; j < ns; ++j) S_interior.col(j) = as_eigen(interpolated_sens[j], n);
        D = &S_interior;
      }
      record_extremum(e, i, v, t_star, at_domain, D);
    }
  }

  void set_jacobians(SimulationResult& result, const MatrixXd& dx_dz, const RowVectorXd& dt_dz) const {
    if (seeded)
      result.directional_jacobians = DirectionalJacobians{dx_dz, dt_dz};
    else
      result.jacobians = split(dx_dz, dt_dz);
  }

  StepJacobians split(const MatrixXd& dx_dz, const RowVectorXd& dt_dz) const {
    StepJacobians jac;
    jac.dxf_dx0 = dx_dz.leftCols(n);
    jac.dxf_dp = dx_dz.rightCols(np);
    jac.dtf_dx0 = dt_dz.head(n);
    jac.dtf_dp = dt_dz.tail(np);
    return jac;
  }

  void validate_run(int initial_domain, double t0, const VectorXd& x0, const VectorXd& p,
                    const StopCondition& stop) const {
    const int domains = system->num_domains();
    if (initial_domain < 0 || initial_domain >= domains)
      throw ConfigError("initial domain " + std::to_string(initial_domain) + " out of range [0, " +
                        std::to_string(domains) + ")");
    if (x0.size() != n)
      throw ConfigError("initial state has size " + std::to_string(x0.size()) + ", expected " + std::to_string(n));
    if (p.size() != np)
      throw ConfigError("parameter vector has size " + std::to_string(p.size()) + ", expected " + std::to_string(np));
    if (!std::isfinite(t0) || !x0.allFinite() || !p.allFinite())
      throw ConfigError("initial time, state and parameters must be finite");
    switch (stop.kind) {
      case StopCondition::Kind::at_event:
        if (stop.domain < 0 || stop.domain >= domains)
          throw ConfigError("stop condition: domain " + std::to_string(stop.domain) + " out of range");
        if (stop.guard < 0 || stop.guard >= system->num_guards(stop.domain))
          throw ConfigError("stop condition: guard " + std::to_string(stop.guard) + " out of range for domain " +
                            system->domain_name(stop.domain));
        if (stop.occurrence < 1) throw ConfigError("stop condition: occurrence must be >= 1");
        break;
      case StopCondition::Kind::at_time:
        if (!(stop.time > t0) || !std::isfinite(stop.time))
          throw ConfigError("stop condition: stop time must be finite and after t0");
        break;
      case StopCondition::Kind::after_events:
        if (stop.num_events < 1) throw ConfigError("stop condition: num_events must be >= 1");
        break;
    }
  }

  SimulationResult run(int initial_domain, double t0, const VectorXd& x0, const VectorXd& p,
                       const StopCondition& stop);
};

SimulationResult Simulator::Impl::run(int initial_domain, double t0, const VectorXd& x0, const VectorXd& p,
                                      const StopCondition& stop) {
  validate_run(initial_domain, t0, x0, p, stop);
  params = p;
  jacobian_cache_valid = false;
  pending_exception = nullptr;

  SimulationResult result;
  const bool sens = options.sensitivities;
  const bool record = options.record_trajectory;
  const bool every_step = record && options.sample_dt == 0.0;
  const bool sampled = record && options.sample_dt > 0.0;
  const double t_limit = t0 + options.t_max;
  const bool stop_in_time = stop.kind == StopCondition::Kind::at_time && stop.time <= t_limit;
  const double t_end = stop_in_time ? stop.time : t_limit;
  long sample_index = 1;  // next sample at t0 + sample_index * sample_dt

  int current = initial_domain;
  double t = t0;
  int stop_occurrences = 0;
  x_start = x0;
  if (sens && seeded) {
    S = seed_x;
  } else if (sens) {
    S.setZero();
    S.leftCols(n).setIdentity();
  }
  if (num_extrema > 0) {
    const double inf = std::numeric_limits<double>::infinity();
    StateExtremum none{-inf, t0, initial_domain, {}, {}, {}};
    if (sens && seeded) none.d_dseed = RowVectorXd::Zero(ns);
    if (sens && !seeded) {
      none.d_dx0 = RowVectorXd::Zero(n);
      none.d_dp = RowVectorXd::Zero(np);
    }
    result.maxima.assign(static_cast<size_t>(num_extrema), none);
    none.value = inf;
    result.minima.assign(static_cast<size_t>(num_extrema), none);
    consider_extremum(result, t0, initial_domain, x0, sens ? &S : nullptr);
  }

  auto finish = [&](StopReason reason, double tf, const VectorXd& xf, int domain_f) {
    result.stop_reason = reason;
    result.final_time = tf;
    result.final_state = xf;
    result.final_domain = domain_f;
    collect_stats(result.stats);
  };
  auto fail = [&](int flag, double tf, const std::string& why) {
    result.cvodes_flag = flag;
    result.cvodes_flag_name = cvodes_flag_name(flag);
    result.message = why.empty() ? result.cvodes_flag_name : why;
    finish(StopReason::integrator_failure, tf, as_eigen(y, n), current);
    return result;
  };

  for (;;) {
    begin_segment(current, t, t_end);
    ++result.stats.reinits;
    scan_from = t;
    TrajectorySegment* segment = nullptr;
    if (record) {
      auto& seg = result.segments.emplace_back();
      seg.domain = current;
      seg.domain_name = system->domain_name(current);
      seg.output_names = system->output_names(current);
      seg.state_dim = n;
      segment = &seg;
      record_sample(seg, t, x_start);
    }

    for (;;) {
      // One step per call when extrema are scanned: the step sequence is the same as CV_NORMAL's.
      const int task = every_step || num_extrema > 0 ? CV_ONE_STEP : CV_NORMAL;
      const double tout = sampled ? std::min(t0 + static_cast<double>(sample_index) * options.sample_dt, t_end) : t_end;
      sunrealtype t_return = t;
      const int flag = CVode(cvode, tout, y, &t_return, task);
      rethrow_pending();
      if (flag < 0) return fail(flag, t_return, cvodes_message);
      if (num_extrema > 0) {
        scan_step(result, scan_from, t_return, current);
        scan_from = t_return;
      }

      if (flag == CV_ROOT_RETURN) {
        require_cvodes(CVodeGetRootInfo(cvode, roots_found.data()), "CVodeGetRootInfo");
        // Simultaneous crossings: the lowest-index guard wins (documented).
        const auto hit = std::find_if(roots_found.begin(), roots_found.end(), [](int r) { return r != 0; });
        assert(hit != roots_found.end());
        const int guard = static_cast<int>(hit - roots_found.begin());
        const double tau = t_return;
        x_minus = as_eigen(y, n);
        if (segment != nullptr) record_sample(*segment, tau, x_minus);

        const Transition transition = system->transition(current, guard);
        if (!transition.is_terminal() &&
            (transition.next_domain < 0 || transition.next_domain >= system->num_domains()))
          throw ConfigError("HybridSystem::transition(" + std::to_string(current) + ", " + std::to_string(guard) +
                            ") leads to domain " + std::to_string(transition.next_domain) + ", out of range");
        ++result.num_events;
        const bool matches =
            stop.kind == StopCondition::Kind::at_event && stop.domain == current && stop.guard == guard;
        if (matches) ++stop_occurrences;
        const bool stop_here = (matches && stop_occurrences == stop.occurrence) ||
                               (stop.kind == StopCondition::Kind::after_events && result.num_events == stop.num_events);

        if (sens) {
          read_sensitivities();
          system->flow(current, tau, x_minus, params, f_minus);
          require_size(f_minus.size(), n, "flow");
          system->guard_gradients(current, guard, tau, x_minus, params, dgdx, dgdp);
          require_size(dgdx.size(), n, "guard_gradients (dgdx)");
          require_size(dgdp.size(), np, "guard_gradients (dgdp)");
          const double dgdt = system->guard_time_partial(current, guard, tau, x_minus, params);
          const double rate = dgdx.dot(f_minus) + dgdt;
          const double scale = dgdx.norm() * f_minus.norm() + std::abs(dgdt);
          if (!(std::abs(rate) > grazing_relative_threshold * scale)) {
            result.message = "guard '" + system->guard_name(current, guard) + "' crossed tangentially at t = " +
                             std::to_string(tau) + " (dg/dt along the flow = " + std::to_string(rate) +
                             "): the event time is not differentiable";
            finish(StopReason::grazing_event, tau, x_minus, current);
            return result;
          }
          // dtau/dz = -(dg/dx S- + [0 | dg/dp]) / (dg/dx f- + dg/dt)
          dtau.noalias() = -dgdx * S;
          if (seeded)
            dtau.noalias() -= dgdp * seed_p;
          else
            dtau.tail(np) -= dgdp;
          dtau /= rate;
          // Total derivative of the pre-event state x(tau(z)-; z).
          M_minus = S;
          M_minus.noalias() += f_minus * dtau;
        }
        if (num_extrema > 0) consider_extremum(result, tau, current, x_minus, sens ? &M_minus : nullptr);

        if (transition.is_terminal()) {
          if (options.record_events) result.events.push_back({tau, current, -1, guard, x_minus, x_minus});
          result.terminal_reason = transition.reason;
          result.message = "terminal guard '" + system->guard_name(current, guard) + "': " + transition.reason;
          if (sens) set_jacobians(result, M_minus, dtau);
          finish(StopReason::terminal_guard, tau, x_minus, current);
          return result;
        }

        system->reset(current, guard, x_minus, params, x_plus);
        require_size(x_plus.size(), n, "reset");
        if (sens) {
          system->reset_jacobians(current, guard, x_minus, params, reset_dx, reset_dp);
          require_shape(reset_dx, n, n, "reset_jacobians (dx_plus_dx)");
          require_shape(reset_dp, n, np, "reset_jacobians (dx_plus_dp)");
          // Total derivative of the post-event state Delta(x(tau(z)-; z), p).
          M_plus.noalias() = reset_dx * M_minus;
          if (seeded)
            M_plus.noalias() += reset_dp * seed_p;
          else
            M_plus.rightCols(np) += reset_dp;
        }
        const int next = transition.next_domain;
        if (num_extrema > 0 && !(stop_here && stop.side == StopCondition::Side::before_reset))
          consider_extremum(result, tau, next, x_plus, sens ? &M_plus : nullptr);
        if (options.record_events) result.events.push_back({tau, current, next, guard, x_minus, x_plus});

        const bool limit = !stop_here && result.num_events >= options.max_events;
        if (stop_here || limit) {
          const bool before = stop_here && stop.side == StopCondition::Side::before_reset;
          if (sens) set_jacobians(result, before ? M_minus : M_plus, dtau);
          if (limit) result.message = "reached max_events = " + std::to_string(options.max_events);
          const StopReason reason = limit ? StopReason::max_events
                                    : stop.kind == StopCondition::Kind::at_event ? StopReason::reached_stop_event
                                                                                 : StopReason::reached_event_count;
          if (before)
            finish(reason, tau, x_minus, current);
          else
            finish(reason, tau, x_plus, next);
          return result;
        }

        if (sens) {
          system->flow(next, tau, x_plus, params, f_plus);
          require_size(f_plus.size(), n, "flow");
          // S+ = M+ - f+ dtau/dz: sensitivity of x(t) at fixed t just after the event.
          S = M_plus;
          S.noalias() -= f_plus * dtau;
        }
        collect_stats(result.stats);
        current = next;
        t = tau;
        x_start = x_plus;
        if (sampled)
          while (t0 + static_cast<double>(sample_index) * options.sample_dt <= tau) ++sample_index;
        break;  // next flow segment
      }

      // A plain step or output time.
      const bool at_end = flag == CV_TSTOP_RETURN || t_return >= t_end;
      // Every step's end is a candidate too: the sign test above misses an extremum that falls on
      // a step boundary, where r·ẋ changes sign between two interpolants rather than inside one.
      if (num_extrema > 0 && !at_end)
        consider_extremum_lazily(result, t_return, current, as_eigen(y, n), [&]() -> const MatrixXd* {
          if (!sens) return nullptr;
          read_sensitivities();
          return &S;
        });
      if (segment != nullptr) {
        if (sampled && !at_end) ++sample_index;
        record_sample(*segment, t_return, as_eigen(y, n));
      }
      if (at_end) {
        if (sens) {
          read_sensitivities();
          set_jacobians(result, S, RowVectorXd::Zero(ns));
        }
        if (num_extrema > 0) consider_extremum(result, t_return, current, as_eigen(y, n), sens ? &S : nullptr);
        if (!stop_in_time) result.message = "reached t0 + t_max = " + std::to_string(t_limit);
        finish(stop_in_time ? StopReason::reached_stop_time : StopReason::t_max, t_return, as_eigen(y, n), current);
        return result;
      }
      if (every_step || sampled || num_extrema > 0) {
        // CVODES counts its step limit per call; one call per step or sample needs our own count.
        long steps = 0;
        require_cvodes(CVodeGetNumSteps(cvode, &steps), "CVodeGetNumSteps");
        if (steps >= options.max_num_steps)
          return fail(CV_TOO_MUCH_WORK, t_return,
                      "max_num_steps = " + std::to_string(options.max_num_steps) +
                          " internal steps taken in one flow segment before reaching an event or the end time");
      }
    }
  }
}

Simulator::Simulator(const HybridSystem& system, const SimulationOptions& options)
    : impl_(std::make_unique<Impl>(system, options)) {}
Simulator::~Simulator() = default;
Simulator::Simulator(Simulator&&) noexcept = default;
Simulator& Simulator::operator=(Simulator&&) noexcept = default;

const SimulationOptions& Simulator::options() const { return impl_->options; }

SimulationResult Simulator::run(int initial_domain, double t0, const Eigen::VectorXd& x0, const Eigen::VectorXd& p,
                                const StopCondition& stop) {
  if (impl_->seeded)
    throw ConfigError("seeded sensitivities (sensitivity_directions > 0): pass the seed matrix to run()");
  return impl_->run(initial_domain, t0, x0, p, stop);
}

SimulationResult Simulator::run(int initial_domain, double t0, const Eigen::VectorXd& x0, const Eigen::VectorXd& p,
                                const StopCondition& stop, const Eigen::MatrixXd& seeds) {
  Impl& s = *impl_;
  if (!s.seeded) throw ConfigError("a seed matrix needs sensitivity_directions > 0 in the simulation options");
  if (seeds.rows() != s.n + s.np || seeds.cols() != s.ns || !seeds.allFinite())
    throw ConfigError("seed matrix is " + std::to_string(seeds.rows()) + " x " + std::to_string(seeds.cols()) +
                      ", expected a finite (n + np) x k = " + std::to_string(s.n + s.np) + " x " + std::to_string(s.ns));
  s.seed_x = seeds.topRows(s.n);
  s.seed_p = seeds.bottomRows(s.np);
  return s.run(initial_domain, t0, x0, p, stop);
}

SimulationResult simulate(const HybridSystem& system, int initial_domain, double t0, const Eigen::VectorXd& x0,
                          const Eigen::VectorXd& p, const StopCondition& stop, const SimulationOptions& options) {
  Simulator simulator(system, options);
  return simulator.run(initial_domain, t0, x0, p, stop);
}

}  // namespace gait::sim
