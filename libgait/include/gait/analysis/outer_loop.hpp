#pragma once
/// The two event-based outer loops of seed 001 (§III-K, §IV-A; docs/stability.md).
///
/// Γ^β (eqs. 82–85): at every crossing of the Poincaré section the event parameters β (offsets
/// of the gait parameters, gait/hzd/parameters.hpp block "beta") are set from the deviation of
/// the state from the fixed point, β[k] = sat(K ξ[k]). The design model is the linearised map
///   ξ[k+1] = A_ξ ξ[k] + B_ξ β[k],
/// ξ = (δz, β_m[k−1]) where δz = z − z* (local coordinates) and β_m are the entries of β that move
/// the section itself (the θ_sc→sd offset on S_sc→sd): the state then starts the next step on
/// the moved section, which the start of the next step "remembers":
///   A_ξ = [A  C_m; 0  0],   B_ξ = [B; E_m]   (E_m selects β_m).
/// With no such entry ξ = δz, A_ξ = A, B_ξ = B. K is the discrete LQR gain (gait/stability/
/// riccati.hpp, convention β = K ξ, closed loop A_ξ + B_ξ K) for Σ ξᵀQξ + βᵀRβ. Defaults:
/// Q = I on δz and 0 on β_m, R = I (SI units of each β entry).
///
/// Γ^γ (eqs. 86–90): at every touchdown (after the impact) each term j sets
///   γ_j = sat_[lo_j, hi_j]( K_j · side_j(m_j − m_j*) ),
/// m_j a measured quantity of the post-impact state (a coordinate or defined coordinate, or its
/// rate: "q.q_LS_st", "dq.p_h"), m_j* its value on the periodic orbit, side_j the identity
/// ("both"), max(0, ·) ("positive") or min(0, ·) ("negative"); γ_j is added to the parameter
/// entries `targets` until the next touchdown.
#include <Eigen/Dense>

#include <limits>
#include <string>
#include <vector>

#include "gait/analysis/periodic_orbit.hpp"
#include "gait/stability/eigen_report.hpp"
#include "gait/stability/riccati.hpp"

namespace gait::analysis {

struct EventLqrSettings {
  Eigen::MatrixXd Q;  ///< N_ξ × N_ξ; empty: identity on δz, 0 on β_m
  Eigen::MatrixXd R;  ///< P × P; empty: identity
  /// β entries used (names with or without "beta."); empty: all of the map's parameters.
  std::vector<std::string> parameters;
  /// Saturation of each used β entry (P each; empty: unbounded).
  Eigen::VectorXd lower, upper;
};

struct EventLqr {
  std::vector<std::string> state_names;      ///< local coordinates, then "beta_prev.<name>"
  std::vector<std::string> parameter_names;  ///< full entry names ("beta.torso_offset")
  std::vector<int> parameter_positions;      ///< positions among the orbit's parameter_names
  std::vector<int> remembered;               ///< positions (in parameter_names) of β_m
  Eigen::MatrixXd A, B, Q, R, K;             ///< A_ξ, B_ξ, weights, gain (P × N_ξ)
  Eigen::VectorXd lower, upper;              ///< saturation, P each (±∞ when unbounded)
  stability::DareSolution dare;              ///< structure-preserving doubling
  stability::DareSolution twin;              ///< Riccati iteration, the independent check
  double gain_difference = 0.0;              ///< max |K − K_twin| / max |K|
  stability::EigenvalueReport open_loop;     ///< of A_ξ
  stability::EigenvalueReport closed_loop;   ///< of A_ξ + B_ξ K

  /// β = sat(K ξ) for a deviation ξ (N_ξ).
  Eigen::VectorXd feedback(const Eigen::VectorXd& xi) const;
};

/// Designs Γ^β on a converged orbit. Throws gait::ConfigError for an unknown β name, weights of
/// the wrong size, or a Riccati equation without a stabilising solution (what solve_dare throws);
/// gait::Error (failure) if the orbit did not converge.
EventLqr design_event_lqr(const PeriodicOrbit& orbit, const EventLqrSettings& settings = {});

/// Rebuilds a stored design (gain, names, saturation) for use on an orbit; the state names must
/// equal the local coordinates of the orbit's map (plus beta_prev entries). Throws
/// gait::DataError naming the mismatch.
EventLqr event_lqr_from_gain(const PeriodicOrbit& orbit, const std::vector<std::string>& state_names,
                             const std::vector<std::string>& parameter_names, const Eigen::MatrixXd& gain,
                             const Eigen::VectorXd& lower = {}, const Eigen::VectorXd& upper = {});

struct GammaTerm {
  enum class Side { both, positive, negative };
  std::string name;
  std::string measurement;           ///< "q.<coordinate or defined>" or "dq.<...>"
  std::vector<std::string> targets;  ///< parameter entry names the update is added to
  double gain = 0.0;
  Side side = Side::both;
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
};

/// "both", "positive", "negative"; gait::ConfigError otherwise.
GammaTerm::Side parse_gamma_side(const std::string& text);

struct GammaLaw {
  std::vector<GammaTerm> terms;
  bool empty() const { return terms.empty(); }
};

/// Resolved Γ^γ for one closed loop: measurement combinations, target indices and the nominal
/// measurements m* on the orbit (post-impact state of the orbit's touchdown).
struct GammaController {
  GammaLaw law;
  std::vector<Eigen::VectorXd> position_coefficients;  ///< per term: c (n) of c·q (0 if a rate)
  std::vector<Eigen::VectorXd> rate_coefficients;      ///< per term: c (n) of c·q̇ (0 if a position)
  std::vector<double> offsets;                         ///< per term: constant of the combination
  std::vector<std::vector<int>> targets;               ///< per term: parameter indices
  Eigen::VectorXd nominal;                             ///< m* per term
  /// When true, one-sided terms act on both sides (the linearisation on their active side).
  bool linearised = false;

  /// m (per term) of a closed-loop state.
  Eigen::VectorXd measure(const Eigen::VectorXd& x) const;
  /// γ (per term) of a post-impact closed-loop state.
  Eigen::VectorXd update(const Eigen::VectorXd& x_post_impact) const;
  /// p with γ added to the targets.
  void apply(const Eigen::VectorXd& gamma, Eigen::VectorXd& p) const;
};

/// Resolves the law on an orbit (simulates from the orbit's fixed point to its touchdown to get
/// m*). Throws gait::ConfigError for an unknown measurement or target name.
GammaController make_gamma_controller(const PeriodicOrbit& orbit, const GammaLaw& law);

}  // namespace gait::analysis
