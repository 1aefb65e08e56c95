#pragma once
/// The gait as one flat parameter vector p with named blocks (docs/hzd-controller.md, "Parameter
/// vector"). The closed loop reads every gait quantity from p, so the simulator's sensitivities
/// dx/dp exist for every block: Bézier coefficients, phase ranges, virtual compliance, subphase
/// switches and the event parameters β of seed 001 eq. 82.
///
/// Blocks, in this order, for each hybrid-model domain d that has a controller (in the order of
/// the hybrid model), then β:
///   alpha.<d>        p_d (M_d + 1)  vec(α_d), column-major as in gait/control/bezier.hpp:
///                                   entry i + p_d k is coefficient k of output i
///   theta.<d>        2              θ⁺_d, θ⁻_d (phase at s = 0 and s = 1)
///   switch.<d>       S_d − 1        θ at which subphase j ≥ 1 begins (only if S_d > 1 subphases)
///   vc.<d>_<sub>     2 V_d          per virtual-compliance input v: stiffness k_vc, rest q̄ (one
///                                   block per subphase; the subphase suffix is dropped when
///                                   S_d = 1)
///   beta             B              event-parameter offsets, all 0 on the nominal gait
/// Entry names: "alpha.<d>.<output>.<k>", "theta.<d>.plus" / ".minus", "switch.<d>.<sub>",
/// "vc.<block>.<input>.stiffness" / ".rest", "beta.<name>".
#include <Eigen/Dense>

#include <optional>
#include <string>
#include <vector>

namespace gait::hzd {

/// A contiguous named slice p[offset, offset + size) with one name per entry.
struct ParameterBlock {
  std::string name;
  int offset = 0;
  int size = 0;
  std::vector<std::string> entry_names;  ///< size entries, full names ("alpha.stance.q_Tor.3")
};

/// Index map of the flat parameter vector. Immutable once built by the closed loop.
class ParameterLayout {
 public:
  /// Appends a block; returns its offset. Throws std::invalid_argument for a duplicate block or
  /// entry name (a programming error of the caller).
  int add_block(const std::string& name, const std::vector<std::string>& entry_names);

  int size() const { return size_; }
  const std::vector<ParameterBlock>& blocks() const { return blocks_; }
  /// The block by name, or nullptr.
  const ParameterBlock* find_block(const std::string& name) const;
  /// The block by name; throws gait::ConfigError naming the known blocks if absent.
  const ParameterBlock& block(const std::string& name) const;
  /// Index of an entry by its full name, or std::nullopt.
  std::optional<int> find_entry(const std::string& entry_name) const;
  /// Index of an entry by its full name; throws gait::ConfigError if unknown.
  int entry(const std::string& entry_name) const;
  /// Name of entry i (0 ≤ i < size()).
  const std::string& entry_name(int i) const { return names_.at(static_cast<size_t>(i)); }
  const std::vector<std::string>& entry_names() const { return names_; }

 private:
  std::vector<ParameterBlock> blocks_;
  std::vector<std::string> names_;
  int size_ = 0;
};

}  // namespace gait::hzd
