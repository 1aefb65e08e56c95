#include "gait/hzd/parameters.hpp"

#include <stdexcept>

#include "gait/errors.hpp"

namespace gait::hzd {

int ParameterLayout::add_block(const std::string& name, const std::vector<std::string>& entry_names) {
  if (find_block(name)) throw std::invalid_argument("ParameterLayout: duplicate block '" + name + "'");
  for (const auto& e : entry_names)
    if (find_entry(e)) throw std::invalid_argument("ParameterLayout: duplicate entry '" + e + "'");
  ParameterBlock block{name, size_, static_cast<int>(entry_names.size()), entry_names};
  blocks_.push_back(block);
  names_.insert(names_.end(), entry_names.begin(), entry_names.end());
  size_ += block.size;
  return block.offset;
}

const ParameterBlock* ParameterLayout::find_block(const std::string& name) const {
  for (const auto& b : blocks_)
    if (b.name == name) return &b;
  return nullptr;
}

const ParameterBlock& ParameterLayout::block(const std::string& name) const {
  if (const ParameterBlock* b = find_block(name)) return *b;
  std::string known;
  for (const auto& b : blocks_) known += (known.empty() ? "" : ", ") + b.name;
  throw ConfigError("unknown parameter block '" + name + "' (blocks: " + known + ")");
}

std::optional<int> ParameterLayout::find_entry(const std::string& entry_name) const {
  for (size_t i = 0; i < names_.size(); ++i)
    if (names_[i] == entry_name) return static_cast<int>(i);
  return std::nullopt;
}

int ParameterLayout::entry(const std::string& entry_name) const {
  if (const auto i = find_entry(entry_name)) return *i;
  throw ConfigError("unknown parameter '" + entry_name + "' (names look like alpha.<domain>.<output>.<k>, "
                    "theta.<domain>.plus, vc.<subphase>.<input>.stiffness, beta.<name>)");
}

}  // namespace gait::hzd
