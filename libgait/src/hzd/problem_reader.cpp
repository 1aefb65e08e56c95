#include "problem_reader.hpp"

#include <set>

#include "gait/errors.hpp"

namespace gait::hzd {

void check_keys(const robot::detail::TableReader& table, std::initializer_list<const char*> allowed) {
  std::set<std::string> ok;
  for (const char* a : allowed) ok.insert(a);
  for (auto&& [key, node] : table.raw()) {
    const std::string name(key.str());
    if (ok.count(name)) continue;
    const unsigned line = key.source().begin.line > 0 ? key.source().begin.line : node.source().begin.line;
    std::string list;
    for (const auto& a : ok) list += (list.empty() ? "" : ", ") + a;
    throw DataError(robot::detail::format_error(table.context().file, line, table.child_path(name),
                                                "unknown key (allowed here: " + list + "; see docs/hzd-controller.md)"));
  }
}

robot::detail::CombinationResolver make_resolver(const robot::RobotDescription& robot) {
  return [&robot](const std::string& name) -> std::optional<robot::LinearCombination> {
    const int n = robot.num_coordinates();
    const int i = robot.coordinate_index(name);
    if (i >= 0) {
      robot::LinearCombination c{Eigen::VectorXd::Zero(n), 0.0};
      c.coefficients[i] = 1.0;
      return c;
    }
    const auto it = robot.defined_coordinates.find(name);
    if (it != robot.defined_coordinates.end()) return it->second;
    return std::nullopt;
  };
}

}  // namespace gait::hzd
