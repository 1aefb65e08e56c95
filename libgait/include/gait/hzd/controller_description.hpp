#pragma once
/// What the [controller] section of a problem file says (docs/hzd-controller.md), checked against
/// the robot and its hybrid model: per hybrid-model domain the phase variable, the controlled
/// outputs and their Bézier degree, which inputs the outputs drive and which are virtual
/// compliances, the subphases; the feedback gains, the correction polynomials, the fall limits,
/// the horizontal re-origin at touchdown, the path-constraint settings behind the accumulator
/// states, the event parameters β and the stick-figure points. Gait values (Bézier coefficients,
/// phase ranges, virtual-compliance values) are not here: they are the parameter vector
/// (gait/hzd/parameters.hpp, gait/hzd/gait.hpp).
///
/// All linear combinations are over the generalised coordinates q (n) of the robot; names may be
/// coordinates or [transmission.define] names of the robot file.
#include <optional>
#include <string>
#include <vector>

#include "gait/robot/description.hpp"

namespace gait::hzd {

/// A controlled output y_i = H_i q + offset − h_d,i(s): H_i q + offset is `combination`.
struct OutputDescription {
  std::string name;
  robot::LinearCombination combination;
};

/// u_input = −k_vc (coordinate(q) − q̄) − damping · d/dt coordinate(q) (seed 001 eq. 62), with
/// (k_vc, q̄) taken from the parameter vector per subphase.
struct VirtualComplianceDescription {
  std::string input;          ///< actuator name, one of the domain's inputs
  int input_index = -1;       ///< position in the domain's input list
  std::string coordinate_name;
  robot::LinearCombination coordinate;
  double damping = 0.0;       ///< ≥ 0, same unit as k_vc per second
};

/// Swing-foot clearance target of a domain: clearance(s) = 16 height s² (1 − s)² for 0 < s < 1
/// (0 outside), compared with the height of `point`.
struct ClearanceDescription {
  std::string point;
  double height = 0.0;  ///< m, ≥ 0
};

/// The controller of one hybrid-model domain.
struct DomainControllerDescription {
  std::string domain;            ///< hybrid-model domain name
  int hybrid_domain = -1;        ///< its index in the hybrid model
  std::string phase_name;        ///< e.g. "theta"
  robot::LinearCombination phase;  ///< θ(q) = c·q + θ₀, strictly monotone along the phase
  int degree = 0;                ///< Bézier degree M ≥ 1 (M + 1 coefficients per output)
  std::vector<OutputDescription> outputs;       ///< p outputs
  std::vector<std::string> output_inputs;       ///< p inputs driven by the outputs
  std::vector<int> output_input_indices;        ///< their positions in the domain's input list
  std::vector<VirtualComplianceDescription> virtual_compliance;  ///< the other inputs
  std::vector<std::string> subphases;           ///< ≥ 1 names, in order of increasing s
  std::optional<ClearanceDescription> clearance;
  /// Terminal guard "phase reversed": s falls below −phase_margin (the robot goes backwards).
  double phase_margin = 0.5;

  int num_outputs() const { return static_cast<int>(outputs.size()); }
  int num_subphases() const { return static_cast<int>(subphases.size()); }
  /// Closed-loop domain name of subphase j: "<domain>_<subphase>", or "<domain>" with one subphase.
  std::string subphase_domain_name(int j) const;
};

/// A terminal fall condition: the simulation ends with "fall: <name> ..." when quantity(q) leaves
/// [lower, upper] (either bound may be absent) in one of `domains` (hybrid-model domain names;
/// empty = every domain). The quantity is a linear combination of q or the height (z) of a point
/// (e.g. the swing toe touching the ground during stance: a trip).
struct FallLimitDescription {
  std::string name;
  std::optional<robot::LinearCombination> combination;  ///< set unless `point` is
  std::string point;                                     ///< height of this point when set
  std::optional<double> lower, upper;
  std::vector<std::string> domains;
};

/// Settings of the smooth path-constraint integrals (accumulator states, docs/hzd-controller.md).
struct PathConstraintSettings {
  double min_normal_force = 0.0;      ///< N: ∫ max(0, F_min − F_N)² dt over contact domains
  double friction_coefficient = 1.0;  ///< μ > 0: ∫ max(0, |F_T| − μ F_N)² dt
  double min_phase_rate = 0.0;        ///< θ̇_min in units of s per second: ∫ max(0, ṡ_min − ṡ)² dt
};

/// One event parameter β_j (seed 001 eq. 82), an offset that is 0 on the nominal gait.
struct EventParameterDescription {
  enum class Kind {
    vc_stiffness,   ///< added to k_vc of `input` in closed-loop domain `subphase`
    vc_rest,        ///< added to q̄ of `input` in `subphase`
    output_offset,  ///< added to α_k, k ≥ 2, of `output` in `domain` (keeps α₀, α₁: hybrid invariance)
    switch_offset,  ///< added to every subphase switch θ of `domain`
  };
  std::string name;
  Kind kind = Kind::output_offset;
  std::string domain;    ///< hybrid-model domain (output_offset, switch_offset) or closed-loop subphase domain (vc_*)
  std::string target;    ///< output name (output_offset) or input name (vc_*); empty for switch_offset
};

/// Contact of a domain, for the ground-force channels and the force/friction integrals: the
/// constraint-force components of `point` along x (tangential) and z (normal).
struct ContactDescription {
  std::string point;
  int lambda_tangential = -1;  ///< index into λ of the domain, or −1 if x is not constrained
  int lambda_normal = -1;      ///< index into λ of the domain
};

struct ControllerDescription {
  std::string file;                       ///< problem file it was read from
  std::string kind = "io_linearization";  ///< a name of controller_kinds()
  double epsilon = 0.1;                   ///< ε > 0 (s): the output convergence time scale
  double kp = 1.0;                        ///< K_P > 0 (dimensionless: y/ε²)
  double kd = 2.0;                        ///< K_D > 0 (dimensionless: ẏ/ε)
  bool correction_polynomials = true;
  double correction_width = 0.5;          ///< Δs after entry over which the correction decays to 0
  int correction_degree = 4;              ///< D ≥ 3: C^{D−2} at the end of the blend
  std::string horizontal_coordinate;      ///< base coordinate shifted at re-origin (e.g. p_h)
  int horizontal_index = -1;
  std::string re_origin_guard;            ///< hybrid guard after whose reset the state is re-origined
  std::string re_origin_point;            ///< point put at x = 0 by the re-origin (e.g. toe_st)
  std::vector<DomainControllerDescription> domains;  ///< one per controlled hybrid-model domain
  std::vector<FallLimitDescription> fall_limits;
  PathConstraintSettings path;
  std::vector<EventParameterDescription> event_parameters;
  std::vector<std::string> stick_figure_points;

  /// The domain controller of a hybrid-model domain, or nullptr.
  const DomainControllerDescription* find_domain(const std::string& hybrid_domain) const;
};

/// What the parser needs to know about the hybrid model: domain names with their inputs (actuator
/// names, in the order of the domain's input vector) and the names of its guards.
struct HybridModelInfo {
  struct Domain {
    std::string name;
    std::vector<std::string> inputs;
    std::vector<std::string> guards;
  };
  std::vector<Domain> domains;
};

/// Reads the [controller] section of `problem_file` (docs/hzd-controller.md).
/// Throws gait::NoInputError if the file cannot be read; gait::DataError naming
/// "<file>:<line>: <key path>: <reason>" for a missing, unknown or mistyped key, an unknown
/// coordinate, point, actuator, domain, guard or controller kind, a degree < 1, outputs and
/// output inputs of different counts, an input used twice or neither by an output nor by a
/// virtual compliance, ε, K_P, K_D ≤ 0, or inconsistent fall limits.
ControllerDescription load_controller_description(const std::string& problem_file,
                                                  const robot::RobotDescription& robot,
                                                  const HybridModelInfo& hybrid);

}  // namespace gait::hzd
