#include "gait/solvers/ipopt_solver.hpp"

#include "gait/errors.hpp"
#include "gait/opt/solve_session.hpp"

#include <IpIpoptApplication.hpp>
#include <IpJournalist.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <Eigen/Core>

#include <cstdarg>
#include <cstdio>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

namespace gait::solvers {

namespace {

using Ipopt::Index;
using Ipopt::Number;

// Process-wide on purpose: Ipopt 3.11 + MUMPS keeps global state and crashes when two solves
// run at once (see ipopt_solver.hpp). This is the one piece of shared mutable state in gait.
std::mutex& ipopt_mutex() {
  static std::mutex mutex;
  return mutex;
}

// Collects what Ipopt's derivative checker prints (category J_NLP), whatever the console
// print_level, so that its findings can be returned in the result.
class DerivativeTestJournal final : public Ipopt::Journal {
 public:
  DerivativeTestJournal() : Ipopt::Journal("gait-derivative-test", Ipopt::J_NONE) {
    SetPrintLevel(Ipopt::J_NLP, Ipopt::J_WARNING);
  }
  const std::string& text() const { return text_; }

 protected:
  void PrintImpl(Ipopt::EJournalCategory, Ipopt::EJournalLevel, const char* str) override { text_ += str; }
  void PrintfImpl(Ipopt::EJournalCategory, Ipopt::EJournalLevel, const char* format, va_list args) override {
    va_list copy;
    va_copy(copy, args);
    const int length = std::vsnprintf(nullptr, 0, format, copy);
    va_end(copy);
    if (length <= 0) return;
    std::string piece(static_cast<std::size_t>(length) + 1, '\0');
    std::vsnprintf(piece.data(), piece.size(), format, args);
    piece.resize(static_cast<std::size_t>(length));
    text_ += piece;
  }
  void FlushBufferImpl() override {}

 private:
  std::string text_;
};

// Reads the checker's lines "* grad_f[  j] = <given> v  ~ <estimate> [<rel>]" and
// "* jac_g [  i,  j] = ..." and names the sets of i and j.
opt::SolverDerivativeTest parse_derivative_test(const std::string& text, const opt::Layout& layout) {
  opt::SolverDerivativeTest test;
  test.ran = true;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    int row = 0, col = 0;
    double given = 0, estimate = 0, relative = 0;
    std::string function;
    // Ipopt 3.11 marks gradient entries with "v" in some builds and not in others (Debian's: not).
    if (std::sscanf(line.c_str(), "* grad_f[%d] = %lf v ~ %lf [%lf]", &col, &given, &estimate, &relative) == 4 ||
        std::sscanf(line.c_str(), "* grad_f[%d] = %lf ~ %lf [%lf]", &col, &given, &estimate, &relative) == 4) {
      function = "objective";
    } else if (std::sscanf(line.c_str(), "* jac_g [%d,%d] = %lf v ~ %lf [%lf]", &row, &col, &given, &estimate,
                           &relative) == 5) {
      Eigen::Index local = 0;
      const auto& set = layout.constraint_set_at(row, local);
      function = set.name + "[" + std::to_string(local) + "]";
    } else {
      continue;
    }
    Eigen::Index local = 0;
    const auto& variable = layout.variable_set_at(col, local);
    char buffer[256];
    std::snprintf(buffer, sizeof buffer, ": given % .9e, finite difference % .9e, relative error %.3e (solver scaling)",
                  given, estimate, relative);
    test.findings.push_back("d " + function + " / d " + variable.name + "[" + std::to_string(local) + "]" + buffer);
  }
  test.errors = static_cast<int>(test.findings.size());
  int reported = 0;
  const auto summary = text.find("Derivative checker detected");
  if (summary != std::string::npos &&
      std::sscanf(text.c_str() + summary, "Derivative checker detected %d error", &reported) == 1)
    test.errors = std::max(test.errors, reported);
  return test;
}

// How the adapter gives Ipopt second derivatives: none (Ipopt's limited-memory quasi-Newton
// matrix), or the Lagrangian's Hessian differenced from the exact first derivatives.
struct HessianMode {
  bool differenced = false;
  double relative_step = 1e-5;
};

class ProblemTnlp final : public Ipopt::TNLP {
 public:
  ProblemTnlp(opt::SolveSession& session, HessianMode hessian) : session_(session), hessian_mode_(hessian) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = static_cast<Index>(session_.num_variables());
    m = static_cast<Index>(session_.num_constraints());
    nnz_jac_g = static_cast<Index>(session_.jacobian_nonzeros());
    nnz_h_lag = hessian_mode_.differenced ? n * (n + 1) / 2 : 0;  // dense lower triangle
    index_style = C_STYLE;
    return true;
  }

  bool eval_h(Index n, const Number* x, bool, Number obj_factor, Index, const Number* lambda, bool, Index nele_hess,
              Index* iRow, Index* jCol, Number* values) override {
    if (!hessian_mode_.differenced) return false;
    if (values == nullptr) {
      Index k = 0;
      for (Index row = 0; row < n; ++row)
        for (Index col = 0; col <= row; ++col, ++k) {
          iRow[k] = row;
          jCol[k] = col;
        }
      return k == nele_hess;
    }
    if (!session_.lagrangian_hessian(x, obj_factor, lambda, hessian_mode_.relative_step, hessian_)) return false;
    Index k = 0;
    for (Index row = 0; row < n; ++row)
      for (Index col = 0; col <= row; ++col) values[k++] = hessian_(row, col);
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l, Number* g_u) override {
    // Infinite bounds pass as they are: they compare beyond nlp_{lower,upper}_bound_inf.
    for (Index j = 0; j < n; ++j) {
      x_l[j] = session_.z_lower()[j];
      x_u[j] = session_.z_upper()[j];
    }
    for (Index i = 0; i < m; ++i) {
      g_l[i] = session_.g_lower()[i];
      g_u[i] = session_.g_upper()[i];
    }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number*, Number*, Index, bool init_lambda,
                          Number*) override {
    if (init_z || init_lambda) return false;  // no multipliers to warm-start from
    if (init_x)
      for (Index j = 0; j < n; ++j) x[j] = session_.initial_z()[j];
    return true;
  }

  bool eval_f(Index, const Number* x, bool, Number& obj_value) override { return session_.objective(x, obj_value); }
  bool eval_grad_f(Index, const Number* x, bool, Number* grad_f) override { return session_.gradient(x, grad_f); }
  bool eval_g(Index, const Number* x, bool, Index, Number* g) override { return session_.constraints(x, g); }

  bool eval_jac_g(Index, const Number* x, bool, Index, Index nele_jac, Index* iRow, Index* jCol,
                  Number* values) override {
    if (values == nullptr) {
      const auto& structure = session_.jacobian_structure();
      for (Index k = 0; k < nele_jac; ++k) {
        iRow[k] = static_cast<Index>(structure[static_cast<std::size_t>(k)].row);
        jCol[k] = static_cast<Index>(structure[static_cast<std::size_t>(k)].col);
      }
      return true;
    }
    return session_.jacobian_values(x, values);
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*, const Number*, Index,
                         const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    if (x != nullptr) final_z_.assign(x, x + n);
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Index iter, Number obj_value, Number inf_pr, Number, Number,
                             Number, Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    session_.report_iteration(static_cast<int>(iter), obj_value, inf_pr);
    return !session_.should_stop();
  }

  const std::vector<double>& final_z() const { return final_z_; }

 private:
  opt::SolveSession& session_;
  HessianMode hessian_mode_;
  Eigen::MatrixXd hessian_;
  std::vector<double> final_z_;
};

const char* status_name(Ipopt::ApplicationReturnStatus status) {
  switch (status) {
    case Ipopt::Solve_Succeeded: return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates: return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop: return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found: return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed: return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option: return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected: return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception: return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory: return "Insufficient_Memory";
    case Ipopt::Internal_Error: return "Internal_Error";
  }
  return "unknown Ipopt status";
}

opt::SolveStatus map_status(Ipopt::ApplicationReturnStatus status, opt::SolveSession::StopReason stop) {
  using opt::SolveStatus;
  switch (status) {
    case Ipopt::Solve_Succeeded: return SolveStatus::converged;
    case Ipopt::Solved_To_Acceptable_Level:
    case Ipopt::Feasible_Point_Found: return SolveStatus::acceptable;
    case Ipopt::Infeasible_Problem_Detected: return SolveStatus::infeasible;
    case Ipopt::Maximum_Iterations_Exceeded: return SolveStatus::max_iterations;
    case Ipopt::Maximum_CpuTime_Exceeded: return SolveStatus::max_time;
    case Ipopt::Restoration_Failed: return SolveStatus::restoration_failed;
    case Ipopt::Invalid_Number_Detected: return SolveStatus::evaluation_error;
    case Ipopt::User_Requested_Stop:
      if (stop == opt::SolveSession::StopReason::time_limit) return SolveStatus::max_time;
      if (stop == opt::SolveSession::StopReason::evaluation_error) return SolveStatus::evaluation_error;
      return SolveStatus::user_stop;
    default: return SolveStatus::other;
  }
}

std::string describe(const opt::OptionValue& value) {
  if (const int* i = std::get_if<int>(&value)) return std::to_string(*i) + " (integer)";
  if (const double* d = std::get_if<double>(&value)) return std::to_string(*d) + " (number)";
  return "'" + std::get<std::string>(value) + "' (string)";
}

// The adapter's own option, not Ipopt's: the relative step of the differenced Hessian.
constexpr const char* kHessianStep = "hessian_step";

// Options this adapter cannot honour, rejected before Ipopt sees them.
void check_supported(const std::string& name, const opt::OptionValue& value) {
  const std::string* text = std::get_if<std::string>(&value);
  if (name == "linear_solver" && (text == nullptr || *text != "mumps"))
    throw ConfigError("Ipopt option linear_solver = " + describe(value) +
                      " is not usable with this Ipopt build (3.11 with MUMPS, no HSL, no Pardiso); use 'mumps'");
  if (name == "hessian_approximation" && (text == nullptr || (*text != "limited-memory" && *text != "exact")))
    throw ConfigError("Ipopt option hessian_approximation = " + describe(value) +
                      ": expected 'limited-memory' or 'exact' (the Lagrangian's Hessian differenced from the exact "
                      "first derivatives)");
  if (name == kHessianStep) {
    const double* step = std::get_if<double>(&value);
    if (step == nullptr || !(*step > 0.0 && *step <= 1e-1))
      throw ConfigError(std::string("Ipopt adapter option ") + kHessianStep + " = " + describe(value) +
                        ": expected a number in (0, 0.1]");
  }
}

HessianMode hessian_mode(const opt::SolverOptions& options) {
  HessianMode mode;
  bool step_given = false;
  for (const auto& [name, value] : options.solver_specific) {
    if (name == "hessian_approximation") mode.differenced = std::get<std::string>(value) == "exact";
    if (name == kHessianStep) {
      mode.relative_step = std::get<double>(value);
      step_given = true;
    }
  }
  if (step_given && !mode.differenced)
    throw ConfigError(std::string("Ipopt adapter option ") + kHessianStep +
                      " applies to hessian_approximation = 'exact' only");
  return mode;
}

void set_option(Ipopt::IpoptApplication& app, const std::string& name, const opt::OptionValue& value) {
  check_supported(name, value);
  Ipopt::SmartPtr<const Ipopt::RegisteredOption> registered = app.RegOptions()->GetOption(name);
  if (!Ipopt::IsValid(registered)) throw ConfigError("unknown Ipopt option '" + name + "'");
  Ipopt::OptionsList& list = *app.Options();
  bool accepted = false;
  switch (registered->Type()) {
    case Ipopt::OT_Number:
      if (const double* d = std::get_if<double>(&value)) accepted = list.SetNumericValue(name, *d);
      else if (const int* i = std::get_if<int>(&value)) accepted = list.SetNumericValue(name, *i);
      else throw ConfigError("Ipopt option '" + name + "' takes a number, got " + describe(value));
      break;
    case Ipopt::OT_Integer:
      if (const int* i = std::get_if<int>(&value)) accepted = list.SetIntegerValue(name, *i);
      else throw ConfigError("Ipopt option '" + name + "' takes an integer, got " + describe(value));
      break;
    case Ipopt::OT_String:
      if (const std::string* s = std::get_if<std::string>(&value)) accepted = list.SetStringValue(name, *s);
      else throw ConfigError("Ipopt option '" + name + "' takes a string, got " + describe(value));
      break;
    default: throw ConfigError("Ipopt option '" + name + "' has an unknown type");
  }
  if (!accepted) throw ConfigError("Ipopt rejected the value " + describe(value) + " of option '" + name + "'");
}

}  // namespace

opt::SolveResult IpoptSolver::solve(const opt::Problem& problem, const opt::SolverOptions& options) {
  if (problem.num_variables() == 0) throw ConfigError("Ipopt: the problem has no variables");
  for (const auto& [name, value] : options.solver_specific) check_supported(name, value);

  std::lock_guard<std::mutex> lock(ipopt_mutex());
  opt::SolveSession session(problem, options);

  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  set_option(*app, "sb", std::string("yes"));  // no banner
  set_option(*app, "print_level", options.print_level);
  set_option(*app, "max_iter", options.max_iterations);
  set_option(*app, "tol", options.tolerance);
  set_option(*app, "constr_viol_tol", options.constraint_tolerance);
  set_option(*app, "hessian_approximation", std::string("limited-memory"));
  set_option(*app, "linear_solver", std::string("mumps"));
  set_option(*app, "derivative_test", std::string(options.derivative_test ? "first-order" : "none"));
  // Ipopt checks at the starting point moved at random by up to this much (default 10, in solver
  // scaling); a simulation-based problem need not even evaluate there (Ipopt then gives up with
  // "f could not be evaluated at reference point"). The check belongs at the starting point.
  if (options.derivative_test) set_option(*app, "point_perturbation_radius", 0.0);
  for (const auto& [name, value] : options.solver_specific)
    if (name != kHessianStep) set_option(*app, name, value);

  DerivativeTestJournal* capture = nullptr;
  if (options.derivative_test) {
    capture = new DerivativeTestJournal();
    app->Jnlst()->AddJournal(Ipopt::SmartPtr<Ipopt::Journal>(capture));
  }

  // An empty file name keeps Ipopt from reading an ipopt.opt it finds in the working directory.
  if (app->Initialize(std::string()) != Ipopt::Solve_Succeeded)
    throw ConfigError("Ipopt could not be initialised with the given options");

  Ipopt::SmartPtr<ProblemTnlp> tnlp = new ProblemTnlp(session, hessian_mode(options));
  Ipopt::ApplicationReturnStatus status = Ipopt::Internal_Error;
  try {
    status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(Ipopt::GetRawPtr(tnlp)));
  } catch (const std::exception& error) {
    session.record_failure(std::string("Ipopt threw: ") + error.what());
  }
  if (status == Ipopt::Invalid_Option) throw ConfigError("Ipopt reported an invalid option combination");

  int iterations = 0;
  if (Ipopt::IsValid(app->Statistics())) iterations = static_cast<int>(app->Statistics()->IterationCount());
  if (status == Ipopt::Invalid_Number_Detected)
    session.record_failure("Ipopt detected a NaN or infinite value in a function or derivative");

  const std::vector<double>& final_z = tnlp->final_z();
  opt::SolveResult result = session.finish(map_status(status, session.stop_reason()), name(), status_name(status),
                                           iterations, final_z.empty() ? nullptr : final_z.data());
  if (capture != nullptr) result.derivative_test = parse_derivative_test(capture->text(), problem.layout());
  return result;
}

std::unique_ptr<opt::Solver> make_ipopt_solver() { return std::make_unique<IpoptSolver>(); }

}  // namespace gait::solvers
