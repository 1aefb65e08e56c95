#pragma once
/// The gait table: everything that leaves the toolkit about one periodic gait, as plain data.
///
/// The optimiser and the stability/LQR pipeline fill it; the HDF5 writer (gait/io/hdf5.hpp),
/// the exports (gait/io/export.hpp) and the plots (gait/plot/gait_figures.hpp) read it. It depends
/// on Eigen only. Every optional part may be absent: a freshly optimised gait has no LQR design,
/// an imported gait may have no trajectories. The on-disk schema is in docs/gait-table.md.
///
/// Conventions: SI units and radians; matrices are Eigen (column-major in memory), stored
/// row-major on disk with the first index being the first HDF5 dimension; time series have one
/// row per sample (time first).
#include <Eigen/Dense>

#include <optional>
#include <string>
#include <vector>

#include "gait/version.hpp"

namespace gait::io {

/// A vector whose entries have names and units, e.g. the event parameters β or summary metrics.
/// Invariant (checked by validate()): names, values and units have one entry each, names unique
/// and non-empty.
struct NamedVector {
  std::vector<std::string> names;
  Eigen::VectorXd values;
  std::vector<std::string> units;

  Eigen::Index size() const { return values.size(); }
  bool empty() const { return values.size() == 0; }
  /// Appends one entry. Does not check uniqueness (validate() does).
  void add(const std::string& name, double value, const std::string& unit);
  /// Index of `name`, or -1.
  Eigen::Index find(const std::string& name) const;
  /// Value of `name`; throws gait::DataError naming `name` if it is absent.
  double at(const std::string& name) const;
};

/// Per-entry bounds, e.g. actuator torque limits or joint ranges: lower(i) <= value <= upper(i).
struct Limits {
  std::vector<std::string> names;
  Eigen::VectorXd lower;
  Eigen::VectorXd upper;
  std::vector<std::string> units;

  Eigen::Index size() const { return lower.size(); }
  bool empty() const { return lower.size() == 0; }
  void add(const std::string& name, double lower_bound, double upper_bound, const std::string& unit);
};

/// Who made the gait, from what.
struct Identity {
  std::string robot_name;
  std::string robot_file_text;    ///< the robot file verbatim, so the table is self-describing
  std::string problem_name;
  std::string problem_file_text;  ///< the problem file verbatim
  std::string toolkit_version = kVersion;  ///< version of gait that produced the gait
  std::string created;            ///< ISO 8601 UTC, e.g. utc_timestamp()
};

/// The coordinates and channels that trajectories and phase variables refer to.
struct Layout {
  std::vector<std::string> coordinate_names;  ///< q (n); the state is x = (q, q̇), size 2n
  std::vector<std::string> coordinate_units;  ///< n; velocities carry unit + "/s"
  std::vector<std::string> input_names;       ///< u (m)
  std::vector<std::string> input_units;       ///< m
  std::vector<std::string> ground_force_names;  ///< ground reaction force components (k)
  std::vector<std::string> ground_force_units;  ///< k
  std::vector<std::string> stick_point_names;   ///< body points of the stick figure (p)
  /// Segments of the stick figure, drawn between two named points; `group` (e.g. "stance leg",
  /// "swing leg", "torso") selects the colour.
  struct StickLink {
    std::string from, to, group;
  };
  std::vector<StickLink> stick_links;

  Eigen::Index coordinate_count() const { return static_cast<Eigen::Index>(coordinate_names.size()); }
};

/// Phase variable θ = c·q + θ₀, an affine function of the coordinates (Layout::coordinate_names).
/// MABEL stance: θ = π − q_LA,st − q_Tor (c = −1 at q_LA_st and q_Tor, θ₀ = π); flight: θ = p_h.
struct PhaseVariable {
  Eigen::VectorXd coefficients;  ///< c, one per coordinate (n)
  double offset = 0.0;           ///< θ₀
  std::string unit;              ///< unit of θ ("rad" for stance, "m" for MABEL's flight)
};

/// A part of a domain with its own controller parameters, active for θ between theta_begin and
/// theta_end (MABEL stance: compression until θ_sc→sd, then decompression, each with k_vc and q̄_mLS).
struct Subphase {
  std::string name;
  double theta_begin = 0.0;  ///< switch value at which it starts (θ⁺ for the first subphase)
  double theta_end = 0.0;    ///< switch value at which the next one starts (θ⁻ for the last)
  NamedVector parameters;
};

/// One continuous phase of the gait with its virtual constraints
/// y = H q − h_d(s, α), h_d,i(s) = Σ_k α(i,k) C(M,k) s^k (1−s)^(M−k), s = (θ − θ⁺)/(θ⁻ − θ⁺).
struct Domain {
  std::string name;  ///< used as an HDF5 group name: no '/', not "." or ".."
  PhaseVariable phase;
  double theta_plus = 0.0;   ///< θ⁺, phase at the start of the domain (s = 0)
  double theta_minus = 0.0;  ///< θ⁻, phase at its end (s = 1)
  std::vector<std::string> output_names;  ///< one per virtual constraint (rows of alpha)
  std::vector<std::string> output_units;
  Eigen::MatrixXd alpha;  ///< Bézier coefficients, outputs × (degree + 1)
  std::vector<Subphase> subphases;  ///< empty, or covering [θ⁺, θ⁻] in order

  int degree() const { return static_cast<int>(alpha.cols()) - 1; }
};

/// The periodic orbit's point on the Poincaré section.
struct FixedPoint {
  std::string section;  ///< e.g. "theta_sc_sd" (S_sc→sd), "touchdown", "apex"
  std::vector<std::string> state_names;
  std::vector<std::string> state_units;
  Eigen::VectorXd state;
};

/// Linearisation of a Poincaré map P about the fixed point, δx[k+1] = J δx[k].
struct PoincareAnalysis {
  std::vector<std::string> state_names;  ///< coordinates of δx on the section (N)
  Eigen::MatrixXd jacobian;     ///< N×N from sensitivities; 0×0 if not computed
  Eigen::MatrixXd jacobian_fd;  ///< N×N by finite differences, the check; 0×0 if not computed
  Eigen::VectorXcd eigenvalues; ///< of the Jacobian (N)
  double spectral_radius = 0.0; ///< max |λ|; < 1 means locally exponentially stable
};

/// Discrete LQR of the event-based outer loop: δx[k+1] = A δx[k] + B β[k], β[k] = K δx[k],
/// minimising Σ δxᵀQδx + βᵀRβ; closed loop A + B K.
struct LqrDesign {
  std::vector<std::string> state_names;      ///< δx (N)
  std::vector<std::string> parameter_names;  ///< β (P), normally GaitTable::event_parameters.names
  Eigen::MatrixXd A;     ///< N×N, or 0×0 if not stored
  Eigen::MatrixXd B;     ///< N×P, or 0×0 if not stored
  Eigen::MatrixXd gain;  ///< K, P×N
  Eigen::MatrixXd Q;     ///< N×N
  Eigen::MatrixXd R;     ///< P×P
  Eigen::VectorXcd closed_loop_eigenvalues;  ///< eigenvalues of A + B K (N)
  double spectral_radius = 0.0;              ///< max |λ| of the closed loop
  double riccati_residual = 0.0;             ///< ‖S − (AᵀSA − AᵀSB(R+BᵀSB)⁻¹BᵀSA + Q)‖ of the solution S
};

/// What the optimiser reported.
struct SolverStats {
  std::string name;    ///< e.g. "ipopt", "nlopt:slsqp"
  std::string status;  ///< the solver's own status word
  long iterations = 0;
  long function_evaluations = 0;
  long gradient_evaluations = 0;
  double wall_time = 0.0;             ///< s
  double objective = 0.0;             ///< final cost
  double constraint_violation = 0.0;  ///< final max violation
};

/// Sampled nominal trajectory of one segment of the step (one pass through one domain).
/// Rows are samples (T); t is time since the start of the step, non-decreasing.
/// Optional blocks (u, ground_force, y, stick) are either empty (0×0) or fully sized.
struct TrajectorySegment {
  std::string name;    ///< used as an HDF5 group name, e.g. "0_stance"
  std::string domain;  ///< name of the Domain it runs in
  Eigen::VectorXd t;            ///< T
  Eigen::MatrixXd q;            ///< T × n
  Eigen::MatrixXd dq;           ///< T × n
  Eigen::MatrixXd u;            ///< T × m
  Eigen::MatrixXd ground_force; ///< T × k
  Eigen::MatrixXd y;            ///< T × outputs of the domain
  Eigen::MatrixXd stick_x;      ///< T × p, horizontal position of each stick point (m)
  Eigen::MatrixXd stick_z;      ///< T × p, vertical position (m)

  Eigen::Index sample_count() const { return t.size(); }
};

/// One periodic gait, ready to be stored, exported and plotted.
struct GaitTable {
  Identity identity;
  Layout layout;
  std::vector<Domain> domains;        ///< in the order the step visits them; at least one
  NamedVector parameters;             ///< other named scalars (inner-loop gains, ε, ...)
  NamedVector event_parameters;       ///< nominal β of the outer loop
  NamedVector metrics;                ///< speed, step_length, step_time, stance_fraction, cost, ...
  Limits limits;                      ///< actuator and workspace limits used in the design
  std::optional<FixedPoint> fixed_point;
  std::optional<PoincareAnalysis> restricted_map;  ///< restricted (zero-dynamics) Poincaré map
  std::optional<PoincareAnalysis> full_order_map;  ///< full-order Poincaré map
  std::optional<LqrDesign> lqr;
  std::optional<SolverStats> solver;
  std::vector<TrajectorySegment> trajectories;  ///< segments of one step, in time order

  /// Domain called `name`, or nullptr.
  const Domain* find_domain(const std::string& name) const;
};

/// Checks sizes and names of every present part (shapes as documented above, names non-empty
/// and unique, subphases ordered, segments referring to existing domains, t non-decreasing).
/// Throws gait::DataError "<context>: <what>: <reason>".
void validate(const GaitTable& table, const std::string& context);

/// True if the name can be an HDF5 group name and a path component: non-empty, no '/', not "."
/// or "..".
bool is_valid_group_name(const std::string& name);

/// Current time as ISO 8601 UTC, "YYYY-MM-DDTHH:MM:SSZ", for Identity::created.
std::string utc_timestamp();

}  // namespace gait::io
