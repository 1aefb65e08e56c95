// The gait NLP: exact derivatives against finite differences on both robots, the exact hybrid
// invariance (outputs and their rates vanish at every domain's start) and the phase structure.
// Solves are tested in test_gaitopt_acceptance.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <iomanip>
#include <random>
#include <string>

#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/gaitopt/optimise.hpp"
#include "gait/opt/derivative_check.hpp"
#include "gait/opt/evaluator.hpp"
#include "gait/sim/simulate.hpp"
#include "gait/solvers/factory.hpp"
#include "paths.hpp"

namespace {

using namespace gait;

// A shipped problem file with its robot path made absolute, written to a scratch directory, so
// that the test can override the optimisation settings it depends on.
std::string shipped(const std::string& problem, const std::string& extra_name = "", const std::string& extra = "") {
  return test::shipped_problem_copy(problem, "gaitopt_nlp_" + problem + extra_name, extra);
}

struct Loaded {
  gaitopt::OptimisationProblem problem;
  std::unique_ptr<gaitopt::GaitNlp> nlp;
};

// With `accurate`, the step simulations run at tolerances far below the finite-difference steps
// (rel 1e-10, abs 1e-12): a central difference with step h of a function computed to tolerance
// tol carries an error of about tol / h, which at the shipped tolerances (1e-8) and h ~ 1e-6 is
// as large as the differences the derivative tests must resolve.
Loaded load(const std::string& problem, bool accurate = false, double rel_tol = 1e-10, double abs_tol = 1e-12) {
  Loaded l{gaitopt::load_optimisation_problem(shipped(problem)), nullptr};
  if (accurate) {
    l.problem.description.simulation.rel_tol = rel_tol;
    l.problem.description.simulation.abs_tol = abs_tol;
  }
  const gaitopt::GaitPoint start = gaitopt::initial_gait(l.problem, l.problem.description.speed);
  l.nlp = std::make_unique<gaitopt::GaitNlp>(l.problem.closed_loop, l.problem.description, l.problem.description.speed,
                                             start);
  return l;
}

TEST(GaitNlp, PhasesOfOneStep) {
  const auto mabel = load("mabel_running.toml");
  std::vector<std::string> names;
  for (const auto& ph : mabel.nlp->phases()) names.push_back(ph.name);
  EXPECT_EQ(names, (std::vector<std::string>{"stance_compression", "stance_decompression", "flight"}));
  EXPECT_TRUE(mabel.nlp->phases().back().re_origin);
  const auto rabbit = load("rabbit_walking.toml");
  ASSERT_EQ(rabbit.nlp->phases().size(), 1u);
  EXPECT_TRUE(rabbit.nlp->phases()[0].first_of_domain && rabbit.nlp->phases()[0].last_of_domain);
}

// With exact invariance the first two Bézier coefficients of every domain come from its start
// state: the outputs and their time derivatives must vanish there (y = H q + y₀ − h_d(0) and
// ẏ = H q̇ − h_d'(0) ṡ, evaluated by the closed loop, not by the transcription).
TEST(GaitNlp, ExactInvarianceZeroesOutputsAtEveryDomainStart) {
  for (const std::string problem : {"mabel_running.toml", "rabbit_walking.toml"}) {
    const auto l = load(problem);
    const auto gait = l.nlp->decode(l.nlp->problem().initial_point());
    const auto& cl = l.nlp->closed_loop();
    const int n = cl.plant().num_coordinates();
    for (size_t k = 0; k < l.nlp->phases().size(); ++k) {
      const auto& ph = l.nlp->phases()[k];
      if (!ph.first_of_domain) continue;
      const auto& z = gait.starts[k];
      const auto e = cl.evaluate(ph.domain, cl.make_state(ph.domain, z.head(n), z.tail(n), gait.parameters), gait.parameters);
      EXPECT_LT(e.y.cwiseAbs().maxCoeff(), 1e-12) << problem << " " << ph.name;
      EXPECT_LT(e.y_dot.cwiseAbs().maxCoeff(), 1e-10) << problem << " " << ph.name;
      EXPECT_NEAR(e.s, 0.0, 1e-12) << problem << " " << ph.name;
    }
  }
}

// RABBIT's closed loop walks stably: letting the inverted-pendulum guess run step after step
// (each step from where the last ended) must shrink its periodicity defect |P(z) − z| by orders of
// magnitude, P the closed-loop step map, evaluated here by simulation independent of settle_gait.
TEST(GaitNlp, SettlingAStableWalkingGuessMakesItNearlyPeriodic) {
  auto problem = gaitopt::load_optimisation_problem(shipped("rabbit_walking.toml"));
  auto& g = problem.description.initial_guess;
  g.method = gaitopt::GuessMethod::walking;
  g.leg_length = 0.78;
  g.step_length = 0.36;
  g.swing_height = 0.08;
  g.posture = {{"q_Tor", 0.1}};
  g.ik_start = {{"q_knee_st", 0.3}, {"q_knee_sw", 0.3}, {"q_hip_st", -0.3}, {"q_hip_sw", 0.3}, {"p_v", 0.75}};
  const auto& cl = *problem.closed_loop;
  const int n = cl.plant().num_coordinates();
  const auto& st = cl.state_layout();
  const auto phases = gaitopt::step_phases(cl);
  auto defect = [&](const gaitopt::GaitPoint& gait) {
    sim::SimulationOptions o;
    o.rel_tol = 1e-10;
    o.abs_tol = 1e-12;
    const auto& z = gait.starts.front();
    const auto run = sim::simulate(cl, phases[0].domain, 0.0, cl.make_state(phases[0].domain, z.head(n), z.tail(n), gait.parameters),
                                   gait.parameters,
                                   sim::StopCondition::at_event(phases[0].domain, phases[0].end_guard, sim::StopCondition::Side::after_reset), o);
    EXPECT_EQ(run.stop_reason, sim::StopReason::reached_stop_event);
    Eigen::VectorXd next(2 * n);
    next << run.final_state.segment(st.q_offset, n), run.final_state.segment(st.dq_offset, n);
    return (next - z).cwiseAbs().maxCoeff();
  };
  g.settle_steps = 0;
  const double raw = defect(gaitopt::initial_gait(problem, problem.description.speed));
  g.settle_steps = 20;
  const double settled = defect(gaitopt::initial_gait(problem, problem.description.speed));
  EXPECT_GT(raw, 0.1);
  EXPECT_LT(settled, 1e-2 * raw);
}

// MABEL's stance leg is the B-spring in series with the leg-shape motor under a virtual
// compliance u = −k_vc (q_mLS − q̄). Quasi-statically the leg force loads both, so their
// compliances add: a SLIP reference leg softer than the spring alone is reproduced by some
// k_vc > 0 (the motor yields as the load grows), a stiffer one is not (the motor would have to
// lengthen the leg under load: the inverse-dynamics inputs fall as the motor angle rises).
TEST(GaitNlp, SlipVirtualComplianceIsSpringLikeOnlyForALegSofterThanTheSeriesSpring) {
  auto problem = gaitopt::load_optimisation_problem(shipped("mabel_running.toml"));
  auto& g = problem.description.initial_guess;
  g.method = gaitopt::GuessMethod::slip;
  g.leg_length = 0.92;
  g.flight_fraction = 0.3;
  g.swing_height = 0.1;
  g.trailing_retraction = 0.08;
  const auto& layout = problem.closed_loop->parameter_layout();
  auto fit = [&](double leg_stiffness) {
    g.leg_stiffness = leg_stiffness;
    gaitopt::GuessReport report;
    const gaitopt::GaitPoint start = gaitopt::initial_gait(problem, problem.description.speed, &report);
    std::string notes;
    for (const auto& line : report.notes) notes += line + "\n";
    return std::pair{start.parameters[layout.entry("vc.stance_compression.u_mLS_st.stiffness")], notes};
  };
  const auto [soft_k, soft_notes] = fit(8000.0);
  EXPECT_GT(soft_k, 1.0) << soft_notes;  // 1 is the fallback
  EXPECT_EQ(soft_notes.find("no spring-like relation"), std::string::npos) << soft_notes;
  const auto [stiff_k, stiff_notes] = fit(12000.0);
  EXPECT_EQ(stiff_k, 1.0) << stiff_notes;
  EXPECT_NE(stiff_notes.find("lower leg_stiffness"), std::string::npos) << stiff_notes;
}

// A time fraction passes within `criteria.fraction` of its bound and fails beyond it: the NLP's
// fraction rows are unscaled, so a solution within the constraint tolerance may end just below.
TEST(GaitNlp, DomainFractionCheckAllowsItsToleranceAndNoMore) {
  const auto mabel = load("mabel_running.toml");
  const gaitopt::GaitPoint gait = gaitopt::initial_gait(mabel.problem, mabel.problem.description.speed);
  gaitopt::AcceptanceCriteria criteria = gaitopt::default_criteria(mabel.problem.description);
  criteria.fractions.clear();
  const gaitopt::AcceptanceReport measured = gaitopt::check_gait(*mabel.nlp, gait, criteria);
  ASSERT_TRUE(measured.metrics.simulated) << measured.metrics.failure;
  double flight = -1.0;
  for (size_t i = 0; i < measured.metrics.domain_names.size(); ++i)
    if (measured.metrics.domain_names[i] == "flight") flight = measured.metrics.domain_fractions[i];
  ASSERT_GT(flight, 0.0);
  const auto flight_check = [&](double lower, double tolerance) {
    gaitopt::AcceptanceCriteria c = criteria;
    c.fraction = tolerance;
    c.fractions.push_back({"flight", -1, lower, 1.0});
    for (const auto& check : gaitopt::check_gait(*mabel.nlp, gait, c).checks)
      if (check.name == "fraction.flight") return check.passed;
    ADD_FAILURE() << "no fraction.flight check";
    return false;
  };
  EXPECT_TRUE(flight_check(flight + 5e-7, 1e-6));   // 5e-7 short of its bound: within 1e-6
  EXPECT_FALSE(flight_check(flight + 5e-7, 1e-7));  // the same, with a tolerance of 1e-7
  EXPECT_FALSE(flight_check(flight + 2e-6, 1e-6));  // 2e-6 short
  EXPECT_TRUE(flight_check(flight, 0.0));
}

// MABEL's stance begins with the unilateral B-spring at its stop, where the normal force has a
// kink: compressing the spring loads the leg, moving it past the stop does almost nothing. The
// derivative of contact_start along it must be the slope on the compression side, the side the
// stance flow (and so every simulated row) moves into, not the average of the two slopes.
TEST(GaitNlp, ContactStartIsDifferencedIntoTheSpringAtItsStop) {
  const auto l = load("mabel_running.toml");
  const opt::Problem& P = l.nlp->problem();
  const Eigen::VectorXd w = P.initial_point();
  const auto& description = l.nlp->closed_loop().plant().description();
  const Eigen::Index column = P.layout().variable_set("start.stance_compression").offset + description.coordinate_index("q_Bsp_st");
  const Eigen::Index row = P.layout().constraint_set("contact_start").offset;
  ASSERT_NEAR(w[column], 0.0, 1e-9) << "the stance start is expected at the spring's stop";
  opt::Evaluator exact(P);
  const double analytic = Eigen::MatrixXd(exact.jacobian(w))(row, column);
  const double h = 1e-6 * P.variable_scaling()[column];
  opt::Evaluator fd(P);
  Eigen::VectorXd wp = w, wm = w;
  wp[column] += h;
  wm[column] -= h;
  const double g0 = fd.constraints(w)[row];
  const double compressing = (fd.constraints(wp)[row] - g0) / h;
  const double past_the_stop = (g0 - fd.constraints(wm)[row]) / h;
  // The kink is real: the two sides differ by far more than any difference error.
  ASSERT_GT(std::abs(compressing - past_the_stop), 0.5 * std::abs(compressing));
  EXPECT_NEAR(analytic, compressing, 1e-4 * std::abs(compressing));
}

TEST(GaitNlp, EncodeDecodeRoundTrip) {
  const auto l = load("mabel_running.toml");
  const Eigen::VectorXd w = l.nlp->problem().initial_point();
  EXPECT_EQ((l.nlp->encode(l.nlp->decode(w)) - w).cwiseAbs().maxCoeff(), 0.0);
}

// RABBIT: the full derivative table (31 variables) against central differences.
TEST(GaitNlp, RabbitJacobianMatchesFiniteDifferences) {
  const auto l = load("rabbit_walking.toml");
  opt::DerivativeCheckOptions o;
  // The reference's own error: a central difference with step h ≈ 6e-6 (relative) of values
  // computed to rel_tol 1e-8 is good to about 1e-8 / 6e-6 ≈ 2e-3; a wrong derivative (a missing
  // saltation term, a dropped chain-rule factor) is off by O(1).
  o.tolerance = 2e-3;
  const auto report = opt::check_derivatives(l.nlp->problem(), l.nlp->problem().initial_point(), o);
  EXPECT_TRUE(report.passed()) << report.to_string();
}

// Ipopt's own checker compares every entry with a forward difference of one step size, so the step
// simulations must be accurate to far below it: at rel_tol 1e-13 and a step of 3e-7 the noise is
// ~1e-13 / 3e-7 ≈ 3e-7 relative, and the truncation error on the stiff rows (the motor velocities
// after the B-spring's oscillation) stays below 1e-3, the tolerance the problem file ships
// (measured worst entry 7.5e-4). A wrong derivative, a missing saltation term, is off by O(1).
// At the shipped rel_tol 1e-8 the same check flags hundreds of entries: integration noise.
TEST(GaitNlp, IpoptDerivativeCheckerPassesOnMabelAtTheColdStart) {
  const auto l = load("mabel_running.toml", true, 1e-13, 1e-14);
  opt::SolverOptions options;
  options.print_level = 0;
  options.max_iterations = 0;
  options.derivative_test = true;
  options.solver_specific = {{"derivative_test_perturbation", 3e-7}, {"derivative_test_tol", 1e-3}};
  const auto solver = solvers::make_solver("ipopt");
  const opt::SolveResult result = solver->solve(l.nlp->problem(), options);
  ASSERT_TRUE(result.derivative_test.ran);
  std::string findings;
  for (const auto& f : result.derivative_test.findings) findings += f + "\n";
  EXPECT_EQ(result.derivative_test.errors, 0) << findings;
}

// MABEL: the full table costs 2 × 93 step simulations; directional derivatives J v against
// central differences along random directions test every column at the price of two.
TEST(GaitNlp, MabelJacobianMatchesFiniteDifferencesAlongRandomDirections) {
  const auto l = load("mabel_running.toml", true);
  const opt::Problem& P = l.nlp->problem();
  const Eigen::VectorXd w = P.initial_point();
  const Eigen::VectorXd scale = P.variable_scaling();
  opt::Evaluator exact(P);
  const Eigen::MatrixXd J = exact.jacobian(w);
  const Eigen::VectorXd grad = exact.gradient(w);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // The stance starts with the B-spring at its stop, a kink of the normal force; the exact
  // derivative of contact_start is the one on the compression side (ContactStartIsDifferenced...),
  // so the directions compress it and that row is compared with a one-sided difference.
  const Eigen::Index spring_at_stop = P.layout().variable_set("start.stance_compression").offset +
                                      l.nlp->closed_loop().plant().description().coordinate_index("q_Bsp_st");
  const auto& contact = P.layout().constraint_set("contact_start");
  for (int trial = 0; trial < 2; ++trial) {
    Eigen::VectorXd v(w.size());
    for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = u(rng) * scale[i];
    v[spring_at_stop] = std::abs(v[spring_at_stop]);
    const double h = 1e-5;  // truncation O(h²) ~ 1e-10; round-off ~ tol / h ~ 1e-5
    opt::Evaluator fd(P);
    const Eigen::VectorXd g0 = fd.constraints(w);
    const Eigen::VectorXd gp = fd.constraints(w + h * v), gm = fd.constraints(w - h * v);
    const double fp = fd.objective(w + h * v), fm = fd.objective(w - h * v);
    Eigen::VectorXd directional = (gp - gm) / (2 * h);
    // No integration noise in this algebraic row: a forward difference is good to O(h) ~ 1e-5.
    directional.segment(contact.offset, contact.size) =
        (gp - g0).segment(contact.offset, contact.size) / h;
    const Eigen::VectorXd analytic = J * v;
    const Eigen::VectorXd cscale = P.constraint_scaling();
    for (Eigen::Index r = 0; r < analytic.size(); ++r) {
      Eigen::Index local = 0;
      const auto& set = P.layout().constraint_set_at(r, local);
      // Round-off of the difference quotient: tol / h = 1e-10 / 1e-5 relative, amplified by the
      // stiff spring; a wrong derivative is off by O(1).
      const double tol = 1e-3 * std::max({std::abs(analytic[r]), std::abs(directional[r]), cscale[r]});
      EXPECT_NEAR(analytic[r], directional[r], tol) << set.name << "[" << local << "], direction " << trial;
    }
    const double df = grad.dot(v), dfd = (fp - fm) / (2 * h);
    EXPECT_NEAR(df, dfd, 1e-3 * std::max({std::abs(df), std::abs(dfd), 1.0})) << "objective, direction " << trial;
  }
}

// The workspace rows hold each robot-file limit over the whole of each phase, not only where the
// phases meet: every row must equal its limit's largest (or smallest) value over a densely
// sampled simulation of that phase, and the cold start has limits whose extremum lies inside a
// phase, which rows at the phase ends would not see.
TEST(GaitNlp, WorkspaceRowsAreTheLimitsExtremaOverEachPhase) {
  // Tight tolerances: the sampled runs take other steps than the NLP's (CVODES sizes its first
  // step by the first output time), so both must be accurate well below the sampling error.
  const auto l = load("mabel_running.toml", true);
  const opt::Problem& P = l.nlp->problem();
  const Eigen::VectorXd w = P.initial_point();
  opt::Evaluator evaluator(P);
  const auto& set = P.layout().constraint_set("workspace");
  const Eigen::VectorXd rows = evaluator.constraints(w).segment(set.offset, set.size);
  const auto& names = l.nlp->workspace_row_names();
  ASSERT_EQ(static_cast<Eigen::Index>(names.size()), rows.size());
  const gaitopt::GaitPoint gait = l.nlp->decode(w);
  const auto& robot = l.nlp->closed_loop().plant().description();
  const auto& st = l.nlp->closed_loop().state_layout();
  const auto& phases = l.nlp->phases();
  std::vector<gaitopt::PhaseOutcome> runs;
  for (size_t k = 0; k < phases.size(); ++k) {
    runs.push_back(l.nlp->simulate_phase(gait, static_cast<int>(k), 1e-4));
    ASSERT_TRUE(runs.back().ok) << runs.back().failure;
  }
  int interior = 0;
  for (Eigen::Index r = 0; r < rows.size(); ++r) {
    const std::string& name = names[static_cast<size_t>(r)];
    const auto dot = name.find('.'), at = name.find('@');
    ASSERT_NE(at, std::string::npos) << name;
    const std::string limit_name = name.substr(0, dot), kind = name.substr(dot + 1, at - dot - 1),
                      phase_name = name.substr(at + 1);
    const auto limit = std::find_if(robot.limits.begin(), robot.limits.end(),
                                    [&](const auto& x) { return x.name == limit_name; });
    ASSERT_NE(limit, robot.limits.end()) << name;
    const auto phase = std::find_if(phases.begin(), phases.end(), [&](const auto& p) { return p.name == phase_name; });
    ASSERT_NE(phase, phases.end()) << name;
    const auto& run = runs[static_cast<size_t>(phase - phases.begin())];
    const double sign = kind == "max" ? 1.0 : -1.0;
    double sampled = -std::numeric_limits<double>::infinity(), at_ends = sampled;
    for (const auto& seg : run.simulation.segments)
      for (Eigen::Index j = 0; j < seg.size(); ++j)
        sampled = std::max(sampled, sign * limit->coordinate.value(seg.states().col(j).segment(st.q_offset, l.nlp->closed_loop().plant().num_coordinates())));
    const auto value_of = [&](const Eigen::VectorXd& x) { return sign * limit->coordinate.value(x.segment(st.q_offset, robot.num_coordinates())); };
    at_ends = std::max(value_of(run.simulation.segments.front().states().col(0)), value_of(run.x_minus));
    sampled = std::max(sampled, value_of(run.x_minus));
    // The row is the extremum of the interpolant; samples 0.1 ms apart lie below it by at most
    // |q̈| (dt/2)² / 2 ≈ 6e-6 for the stiffest coordinate (the B-springs, |q̈| up to ~5e3 rad/s²),
    // and above it by no more than the two integrations differ (rel_tol 1e-10).
    EXPECT_GE(sign * rows[r], sampled - 1e-8) << name << ": " << std::setprecision(12) << sign * rows[r] << " vs " << sampled;
    EXPECT_LE(sign * rows[r], sampled + 1e-5) << name;
    if (sign * rows[r] > at_ends + 1e-4) ++interior;
  }
  EXPECT_GT(interior, 0);
}

// Multiple shooting makes the phases of a step independent, and an evaluation may simulate them
// on several threads (SimulationSettings::threads). Each phase is the same computation on any
// thread, so values and Jacobians (seeded and all-columns) must equal the serial ones bit for
// bit, and a step whose phases fail must fail the same way.
TEST(GaitNlp, PhasesOnSeveralThreadsGiveTheSerialResultBitForBit) {
  const auto base = gaitopt::load_optimisation_problem(shipped("mabel_running.toml"));
  const gaitopt::GaitPoint start = gaitopt::initial_gait(base, base.description.speed);
  struct Outcome {
    Eigen::VectorXd values, jacobian;
  };
  auto evaluate = [&](int threads, bool seeded, double max_phase_time) {
    gaitopt::OptimisationDescription d = base.description;
    d.simulation.threads = threads;
    d.simulation.seeded_sensitivities = seeded;
    d.simulation.max_phase_time = max_phase_time;
    const gaitopt::GaitNlp nlp(base.closed_loop, d, d.speed, start);
    EXPECT_GE(nlp.phases().size(), 3u);
    opt::Evaluator e(nlp.problem());
    const Eigen::VectorXd w = nlp.problem().initial_point();
    return Outcome{e.constraints(w), e.jacobian_values(w)};
  };
  for (bool seeded : {true, false}) {
    const Outcome serial = evaluate(1, seeded, 3.0);
    ASSERT_TRUE(serial.values.allFinite());
    for (int threads : {2, 3}) {
      const Outcome parallel = evaluate(threads, seeded, 3.0);
      EXPECT_TRUE(parallel.values == serial.values) << threads << " threads, seeded " << seeded;
      EXPECT_TRUE(parallel.jacobian == serial.jacobian) << threads << " threads, seeded " << seeded;
    }
  }
  // No phase reaches its guard within 10 ms: the evaluation fails, serial or not.
  const Outcome serial = evaluate(1, true, 0.01), parallel = evaluate(3, true, 0.01);
  EXPECT_TRUE(serial.values.array().isNaN().any());
  EXPECT_TRUE((serial.values.array().isNaN() == parallel.values.array().isNaN()).all());
  for (Eigen::Index i = 0; i < serial.values.size(); ++i)
    if (!std::isnan(serial.values[i])) EXPECT_EQ(parallel.values[i], serial.values[i]) << "row " << i;
}

}  // namespace
