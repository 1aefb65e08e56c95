// The [optimisation] sections of problem files: every value read as written, and every mistake
// rejected with a DataError that names the file, the line, the key path and the reason.
#include <gtest/gtest.h>

#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "gait/errors.hpp"
#include "gait/gaitopt/description.hpp"
#include "gait/gaitopt/optimise.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "paths.hpp"

namespace {

using gait::gaitopt::load_optimisation_problem;

// The shipped RABBIT controller (its [robot] path made absolute) with `optimisation` appended;
// returns the path and the line number at which the appended text starts.
std::string write_problem(const std::string& name, const std::string& optimisation, int* first_line = nullptr) {
  std::ifstream in(gait::test::source_path("problems/rabbit_walking.toml"));
  std::stringstream text;
  std::string line;
  int lines = 0;
  bool in_optimisation = false;
  while (std::getline(in, line)) {
    // Keep the controller and gait sections only: the test writes its own optimisation sections.
    if (line.rfind("[optimisation", 0) == 0) in_optimisation = true;
    else if (!line.empty() && line[0] == '[' && line.rfind("[[optimisation", 0) != 0) in_optimisation = false;
    if (in_optimisation) continue;
    if (line.rfind("file = ", 0) == 0) line = "file = \"" + gait::test::source_path("data/robots/rabbit.toml") + "\"";
    text << line << "\n";
    ++lines;
  }
  if (first_line) *first_line = lines + 1;
  const std::string path = gait::test::scratch_dir("gaitopt_problem_file_" + name) + "/problem.toml";
  std::ofstream(path) << text.str() << optimisation;
  return path;
}

std::string error_of(const std::string& path) {
  try {
    load_optimisation_problem(path);
  } catch (const gait::DataError& e) {
    return e.what();
  }
  return "(no DataError)";
}

TEST(OptimisationProblemFile, ReadsEveryValueAsWritten) {
  const std::string path = write_problem("values", R"(
[optimisation]
speed = 0.65

[optimisation.variables]
hybrid_invariance = "constraint"
fixed = ["alpha.single_support.q_knee_st.3"]
bounds = [{ name = "alpha.single_support.q_hip_sw.4", lower = -1.0, upper = 0.5 }]

[optimisation.cost]
kind = "torque_squared"

[optimisation.constraints]
friction = false
speed_tolerance = 0.01
path_tolerance = 1e-7
phase_end = 0.97

[optimisation.scaling]
length = 0.8
time = 0.4
force = 300.0

[optimisation.solver]
name = "nlopt-slsqp"
tolerance = 1e-5
max_iterations = 77
max_time = 12.5
derivatives = "central_difference"
options = { xtol_rel = 1e-6 }
options_by_solver = { ipopt = { tol_test = 3 }, fpsqp = { activity = 1e-7 } }
feasibility_stages = [["speed", "clearance"], []]
finish_with = "fpsqp"

[optimisation.simulation]
rel_tol = 1e-7

[optimisation.initial_guess]
method = "walking"
leg_length = 0.78
step_length = 0.3
swing_height = 0.06
posture = { q_Tor = 0.1 }
settle_steps = 3
)");
  const auto problem = load_optimisation_problem(path);
  const auto& d = problem.description;
  EXPECT_DOUBLE_EQ(d.speed, 0.65);
  EXPECT_EQ(d.variables.hybrid_invariance, gait::gaitopt::InvarianceMode::constraint);
  ASSERT_EQ(d.variables.fixed.size(), 1u);
  EXPECT_EQ(problem.closed_loop->parameter_layout().entry_name(d.variables.fixed_indices[0]),
            "alpha.single_support.q_knee_st.3");
  ASSERT_EQ(d.variables.bounds.size(), 1u);
  EXPECT_DOUBLE_EQ(d.variables.bounds[0].lower, -1.0);
  EXPECT_DOUBLE_EQ(d.variables.bounds[0].upper, 0.5);
  EXPECT_EQ(d.cost.kind, gait::gaitopt::CostKind::torque_squared);
  EXPECT_FALSE(d.constraints.friction);
  EXPECT_TRUE(d.constraints.torque_limits);
  EXPECT_DOUBLE_EQ(d.constraints.speed_tolerance, 0.01);
  EXPECT_DOUBLE_EQ(d.constraints.path_tolerance, 1e-7);
  EXPECT_DOUBLE_EQ(d.constraints.phase_end, 0.97);
  EXPECT_DOUBLE_EQ(d.scaling.length, 0.8);
  ASSERT_TRUE(d.scaling.force.has_value());
  EXPECT_DOUBLE_EQ(*d.scaling.force, 300.0);
  EXPECT_FALSE(d.scaling.torque.has_value());
  EXPECT_EQ(d.solver.name, "nlopt-slsqp");
  EXPECT_EQ(d.solver.max_iterations, 77);
  EXPECT_DOUBLE_EQ(d.solver.max_time, 12.5);
  EXPECT_EQ(d.solver.derivatives, gait::opt::DerivativeMode::central_difference);
  ASSERT_EQ(d.solver.options.count("xtol_rel"), 1u);
  EXPECT_DOUBLE_EQ(std::get<double>(d.solver.options.at("xtol_rel")), 1e-6);
  ASSERT_EQ(d.solver.feasibility_stages.size(), 2u);
  EXPECT_EQ(d.solver.feasibility_stages[0], (std::vector<std::string>{"speed", "clearance"}));
  EXPECT_TRUE(d.solver.feasibility_stages[1].empty());
  EXPECT_EQ(d.solver.finish_with, "fpsqp");
  ASSERT_EQ(d.solver.options_by_solver.size(), 2u);
  EXPECT_EQ(std::get<int>(d.solver.options_by_solver.at("ipopt").at("tol_test")), 3);
  EXPECT_DOUBLE_EQ(std::get<double>(d.solver.options_by_solver.at("fpsqp").at("activity")), 1e-7);
  // Each solver gets its own options: the file's `options` for `name`, the table for the others.
  gait::gaitopt::OptimiseOptions as_fpsqp;
  as_fpsqp.solver = "fpsqp";
  EXPECT_EQ(gait::gaitopt::solver_options(d, as_fpsqp).solver_specific.count("activity"), 1u);
  EXPECT_EQ(gait::gaitopt::solver_options(d, {}).solver_specific.count("xtol_rel"), 1u);
  as_fpsqp.solver = "lm";
  EXPECT_TRUE(gait::gaitopt::solver_options(d, as_fpsqp).solver_specific.empty());
  EXPECT_DOUBLE_EQ(d.simulation.rel_tol, 1e-7);
  EXPECT_EQ(d.initial_guess.method, gait::gaitopt::GuessMethod::walking);
  EXPECT_EQ(d.initial_guess.settle_steps, 3);
  EXPECT_DOUBLE_EQ(d.initial_guess.step_length, 0.3);
  ASSERT_EQ(d.initial_guess.posture.size(), 1u);
  EXPECT_EQ(d.initial_guess.posture[0].first, "q_Tor");
}

// A file's pass-through iteration limit (NLopt's maxeval, Ipopt's max_iter) holds when nothing
// overrides it; --max-iterations (OptimiseOptions::max_iterations) overrides it with the rest.
TEST(OptimisationProblemFile, AnExplicitIterationLimitOverridesThePassThroughOnes) {
  gait::gaitopt::OptimisationDescription d;
  d.solver.name = "ipopt";
  d.solver.max_iterations = 300;
  d.solver.options = {{"max_iter", 700}, {"tol_test", 3}};
  d.solver.options_by_solver["nlopt-slsqp"] = {{"maxeval", 5000}, {"xtol_rel", 1e-12}};
  gait::gaitopt::OptimiseOptions from_file, slsqp;
  slsqp.solver = "nlopt-slsqp";
  EXPECT_EQ(gait::gaitopt::solver_options(d, from_file).solver_specific.count("max_iter"), 1u);
  EXPECT_EQ(gait::gaitopt::solver_options(d, slsqp).solver_specific.count("maxeval"), 1u);
  gait::gaitopt::OptimiseOptions limited = from_file;
  limited.max_iterations = 2;
  const auto ipopt = gait::gaitopt::solver_options(d, limited);
  EXPECT_EQ(ipopt.max_iterations, 2);
  EXPECT_EQ(ipopt.solver_specific.count("max_iter"), 0u);
  EXPECT_EQ(ipopt.solver_specific.count("tol_test"), 1u);
  slsqp.max_iterations = 2;
  const auto nlopt = gait::gaitopt::solver_options(d, slsqp);
  EXPECT_EQ(nlopt.max_iterations, 2);
  EXPECT_EQ(nlopt.solver_specific.count("maxeval"), 0u);
  EXPECT_EQ(nlopt.solver_specific.count("xtol_rel"), 1u);
}

TEST(OptimisationProblemFile, DefaultsWhenOnlyTheSpeedIsGiven) {
  const auto problem = load_optimisation_problem(write_problem("defaults", "[optimisation]\nspeed = 0.5\n"));
  const auto& d = problem.description;
  EXPECT_EQ(d.cost.kind, gait::gaitopt::CostKind::energy_per_distance);
  EXPECT_EQ(d.variables.hybrid_invariance, gait::gaitopt::InvarianceMode::exact);
  EXPECT_EQ(d.solver.name, "ipopt");
  EXPECT_EQ(d.initial_guess.method, gait::gaitopt::GuessMethod::gait);
  EXPECT_TRUE(problem.gait.has_value());
}

TEST(OptimisationProblemFile, MisspeltKeyNamesFileLineAndKey) {
  int first = 0;
  const std::string path = write_problem("bad_key", "[optimisation]\nspeed = 0.5\n\n[optimisation.constraints]\ntorque_limit = true\n", &first);
  const std::string what = error_of(path);
  // The misspelt key is on the 5th appended line.
  EXPECT_NE(what.find(path + ":" + std::to_string(first + 4) + ": optimisation.constraints.torque_limit: unknown key"),
            std::string::npos)
      << what;
  EXPECT_NE(what.find("torque_limits"), std::string::npos) << "the message lists the allowed keys: " << what;
}

struct BadCase {
  const char* name;
  const char* section;
  const char* key_path;
  const char* reason;
};

class OptimisationProblemFileErrors : public ::testing::TestWithParam<BadCase> {};

TEST_P(OptimisationProblemFileErrors, NamesKeyAndReason) {
  const BadCase& c = GetParam();
  const std::string path = write_problem(c.name, c.section);
  const std::string what = error_of(path);
  EXPECT_TRUE(std::regex_search(what, std::regex(std::string("problem\\.toml:[0-9]+: ") + c.key_path)))
      << "message: " << what;
  EXPECT_NE(what.find(c.reason), std::string::npos) << "message: " << what;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, OptimisationProblemFileErrors,
    ::testing::Values(
        BadCase{"speed_zero", "[optimisation]\nspeed = 0.0\n", "optimisation\\.speed", "must be > 0"},
        BadCase{"speed_text", "[optimisation]\nspeed = \"fast\"\n", "optimisation\\.speed", "expected a number"},
        BadCase{"cost_kind", "[optimisation]\nspeed = 1.0\n[optimisation.cost]\nkind = \"fuel\"\n",
                "optimisation\\.cost\\.kind", "unknown cost 'fuel'"},
        BadCase{"fixed_name", "[optimisation]\nspeed = 1.0\n[optimisation.variables]\nfixed = [\"alpha.flight.q_Tor.2\"]\n",
                "optimisation\\.variables\\.fixed", "is not a gait parameter"},
        BadCase{"fraction_domain",
                "[optimisation]\nspeed = 1.0\n[optimisation.constraints]\ndomain_fractions = { flight = [0.2, 0.4] }\n",
                "optimisation\\.constraints\\.domain_fractions\\.flight", "unknown hybrid-model domain"},
        BadCase{"fraction_order",
                "[optimisation]\nspeed = 1.0\n[optimisation.constraints]\ndomain_fractions = { single_support = [0.6, 0.4] }\n",
                "optimisation\\.constraints\\.domain_fractions\\.single_support", "lower must not exceed upper"},
        BadCase{"solver_name", "[optimisation]\nspeed = 1.0\n[optimisation.solver]\nname = \"snopt\"\n",
                "optimisation\\.solver\\.name", "unknown solver 'snopt'"},
        BadCase{"stage_group", "[optimisation]\nspeed = 1.0\n[optimisation.solver]\nfeasibility_stages = [[\"gravity\"]]\n",
                "optimisation\\.solver\\.feasibility_stages", "unknown constraint group 'gravity'"},
        BadCase{"finish_with_lm", "[optimisation]\nspeed = 1.0\n[optimisation.solver]\nfinish_with = \"lm\"\n",
                "optimisation\\.solver\\.finish_with", "a solver that minimises the cost"},
        BadCase{"options_unknown_solver",
                "[optimisation]\nspeed = 1.0\n[optimisation.solver]\noptions_by_solver = { snopt = { a = 1 } }\n",
                "optimisation\\.solver\\.options_by_solver", "unknown solver 'snopt'"},
        BadCase{"options_of_main_solver",
                "[optimisation]\nspeed = 1.0\n[optimisation.solver]\noptions_by_solver = { ipopt = { tol = 1e-3 } }\n",
                "optimisation\\.solver\\.options_by_solver", "its options go in 'options'"},
        BadCase{"stage_shape", "[optimisation]\nspeed = 1.0\n[optimisation.solver]\nfeasibility_stages = [\"speed\"]\n",
                "optimisation\\.solver\\.feasibility_stages", "expected an array of stages"},
        BadCase{"guess_missing",
                "[optimisation]\nspeed = 1.0\n[optimisation.initial_guess]\nmethod = \"slip\"\nleg_length = 0.8\n",
                "optimisation\\.initial_guess", "needs 'leg_stiffness'"},
        BadCase{"posture_coordinate",
                "[optimisation]\nspeed = 1.0\n[optimisation.initial_guess]\nposture = { q_elbow = 0.0 }\n",
                "optimisation\\.initial_guess\\.posture", "'q_elbow' is not a generalised coordinate"},
        BadCase{"phase_end", "[optimisation]\nspeed = 1.0\n[optimisation.constraints]\nphase_end = 1.5\n",
                "optimisation\\.constraints\\.phase_end", "must lie in (0.5, 1]"},
        BadCase{"settle_steps", "[optimisation]\nspeed = 1.0\n[optimisation.initial_guess]\nsettle_steps = 2.5\n",
                "optimisation\\.initial_guess\\.settle_steps", "must be an integer 0..10000"},
        BadCase{"formulation", "[optimisation]\nspeed = 1.0\nformulation = \"collocation\"\n",
                "optimisation\\.formulation", "got 'collocation'"},
        BadCase{"zero_dynamics_intervals", "[optimisation]\nspeed = 1.0\n[optimisation.zero_dynamics]\nintervals = 1\n",
                "optimisation\\.zero_dynamics\\.intervals", "must be >= 2"},
        BadCase{"zero_dynamics_solver", "[optimisation]\nspeed = 1.0\n[optimisation.zero_dynamics]\nsolver = \"lm\"\n",
                "optimisation\\.zero_dynamics\\.solver", "a solver that minimises the cost"},
        BadCase{"zero_dynamics_options",
                "[optimisation]\nspeed = 1.0\n[optimisation.zero_dynamics]\noptions_by_solver = { snopt = { a = 1 } }\n",
                "optimisation\\.zero_dynamics\\.options_by_solver", "unknown solver 'snopt'"},
        BadCase{"missing_section", "", "\\(top level\\)", "no [optimisation] section"}),
    [](const ::testing::TestParamInfo<BadCase>& info) { return std::string(info.param.name); });

}  // namespace
