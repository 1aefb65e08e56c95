#pragma once
/// The closed loop as the stability pipeline simulates it (docs/stability.md): a
/// gait::sim::HybridSystem that wraps a gait::hzd::ClosedLoop and
///  - exposes only a chosen subset of the closed loop's parameter vector as its parameters
///    (p_full = base with the selected entries replaced), so that sensitivities are computed for
///    the event parameters β only and not for every Bézier coefficient;
///  - optionally adds a Poincaré-section guard at a fixed phase fraction s₀ of one hybrid-model
///    domain (g = s − s₀, rising, identity reset into the same domain), e.g. mid-flight;
///  - optionally moves the ground seen by the re-origin (touchdown) guard by `ground_height`
///    (g = z_toe − ground_height): a step down of h metres is ground_height = −h;
///  - optionally runs a different ("true") plant than the one the controller was designed on
///    (model mismatch): the controller computes u from its own model, the accelerations,
///    constraint forces (liftoff guard) and impacts come from the true plant.
///
/// Everything the closed loop defines is delegated unchanged: domains, guards (the added section
/// guard comes last in each domain of its hybrid domain), resets, outputs. Immutable and
/// thread-compatible: several simulators may use one AnalysisSystem at the same time.
#include <Eigen/Dense>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gait/hzd/closed_loop.hpp"
#include "gait/sim/hybrid_system.hpp"

namespace gait::analysis {

/// An extra section guard g = s − s₀ in every closed-loop domain of `hybrid_domain`.
struct PhaseSectionGuard {
  int hybrid_domain = -1;
  double phase_fraction = 0.5;  ///< s₀ ∈ (0, 1)
  std::string name = "section";
};

struct AnalysisSystemOptions {
  /// Indices into the closed loop's parameter vector exposed as this system's parameters, in
  /// this order. Empty: none (param_dim() = 0).
  std::vector<int> parameters;
  std::optional<PhaseSectionGuard> phase_section;
  /// Height of the ground for the re-origin guard (m); 0 is the nominal ground.
  double ground_height = 0.0;
  /// Plant that produces the motion; null: the controller's own plant.
  std::shared_ptr<const hzd::HybridPlant> true_plant;
  /// Keep the closed loop's accumulator states (integrals of effort, penalties, domain times).
  /// false drops them from the state: nothing in the flow depends on them, and without them the
  /// sensitivities have far fewer columns (the Poincaré-map Jacobians). States passed to and
  /// returned by the simulator are then reduced(x); expand() restores the closed-loop layout.
  bool accumulators = true;
};

class AnalysisSystem final : public sim::HybridSystem {
 public:
  /// `base_parameters`: the closed loop's full parameter vector (its parameter_layout().size()).
  /// Throws gait::ConfigError for a wrong size, a parameter index out of range or repeated, a
  /// phase-section domain out of range or s₀ ∉ (0, 1), or a true plant whose coordinates,
  /// domains or guards differ from the controller's plant.
  AnalysisSystem(std::shared_ptr<const hzd::ClosedLoop> closed_loop, Eigen::VectorXd base_parameters,
                 AnalysisSystemOptions options = {});
  ~AnalysisSystem() override;

  /// p_full (closed-loop size) for the selected values (param_dim()). Throws ConfigError on size.
  Eigen::VectorXd full_parameters(const Eigen::VectorXd& selected) const;
  /// The selected entries of a full parameter vector.
  Eigen::VectorXd selected_parameters(const Eigen::VectorXd& full) const;
  const Eigen::VectorXd& base_parameters() const;
  const std::vector<int>& parameter_indices() const;
  const hzd::ClosedLoop& closed_loop() const;
  std::shared_ptr<const hzd::ClosedLoop> closed_loop_ptr() const;
  const AnalysisSystemOptions& options() const;
  /// The system's state from a closed-loop state (drops the accumulators when they are off).
  Eigen::VectorXd reduce(const Eigen::VectorXd& closed_loop_state) const;
  /// The closed-loop state from the system's (accumulators 0 when they are off).
  Eigen::VectorXd expand(const Eigen::VectorXd& state) const;
  /// Index of the added section guard in `domain`, −1 if the domain has none.
  int phase_section_guard(int domain) const;

  // ---- gait::sim::HybridSystem ----
  int state_dim() const override;
  int param_dim() const override;
  int num_domains() const override;
  std::string domain_name(int domain) const override;
  void flow(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
            Eigen::VectorXd& xdot) const override;
  void flow_jacobians(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                      Eigen::MatrixXd& dfdx, Eigen::MatrixXd& dfdp) const override;
  int num_guards(int domain) const override;
  std::string guard_name(int domain, int guard) const override;
  void guards(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
              Eigen::VectorXd& g) const override;
  void guard_gradients(int domain, int guard, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                       Eigen::RowVectorXd& dgdx, Eigen::RowVectorXd& dgdp) const override;
  int guard_direction(int domain, int guard) const override;
  sim::Transition transition(int domain, int guard) const override;
  void reset(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
             Eigen::VectorXd& x_plus) const override;
  void reset_jacobians(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
                       Eigen::MatrixXd& dx_plus_dx, Eigen::MatrixXd& dx_plus_dp) const override;
  std::vector<std::string> output_names(int domain) const override;
  void outputs(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
               Eigen::VectorXd& y) const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The coordinate that translates the whole robot vertically (every point's z moves by +1 per
/// unit, x not at all), e.g. MABEL's p_v; −1 if there is none. Evaluated at configuration q.
int vertical_coordinate(const hzd::HybridPlant& plant, const Eigen::VectorXd& q);

}  // namespace gait::analysis
