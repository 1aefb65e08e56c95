#include "gait/spatial/spatial.hpp"

namespace gait::spatial {

Eigen::Matrix<double, 6, 6> Inertia::matrix() const {
  const Eigen::Matrix3d c = skew<double>(com);
  Eigen::Matrix<double, 6, 6> out;
  out.topLeftCorner<3, 3>() = inertia_about_com + mass * c * c.transpose();
  out.topRightCorner<3, 3>() = mass * c;
  out.bottomLeftCorner<3, 3>() = mass * c.transpose();
  out.bottomRightCorner<3, 3>() = mass * Eigen::Matrix3d::Identity();
  return out;
}

}  // namespace gait::spatial
