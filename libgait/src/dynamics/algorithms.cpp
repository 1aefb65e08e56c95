// Explicit instantiation of the dynamics algorithms for double, so that users compile fast.
#include "gait/dynamics/algorithms.hpp"

namespace gait::dynamics {

template struct Data<double>;
template void forward_kinematics<double>(const Model&, Data<double>&, const InVector<double>&);
template void forward_kinematics<double>(const Model&, Data<double>&, const InVector<double>&,
                                         const InVector<double>&);
template void forward_kinematics<double>(const Model&, Data<double>&, const InVector<double>&,
                                         const InVector<double>&, const InVector<double>&);
template spatial::Vec3<double> point_position<double>(const Model&, const Data<double>&, int);
template spatial::Vec3<double> point_velocity<double>(const Model&, const Data<double>&, int);
template spatial::Vec3<double> point_acceleration<double>(const Model&, const Data<double>&, int);
template void point_jacobian<double>(const Model&, Data<double>&, const InVector<double>&, int,
                                     Eigen::Matrix<double, 3, Eigen::Dynamic>&);
template spatial::Vec3<double> point_jdot_v<double>(const Model&, Data<double>&, const InVector<double>&,
                                                    const InVector<double>&, int);
template void body_jacobian<double>(const Model&, Data<double>&, const InVector<double>&, int,
                                    Eigen::Matrix<double, 6, Eigen::Dynamic>&);
template const VectorX<double>& rnea<double>(const Model&, Data<double>&, const InVector<double>&,
                                             const InVector<double>&, const InVector<double>&);
template const VectorX<double>& nonlinear_effects<double>(const Model&, Data<double>&, const InVector<double>&,
                                                          const InVector<double>&);
template const MatrixX<double>& crba<double>(const Model&, Data<double>&, const InVector<double>&);
template const VectorX<double>& aba<double>(const Model&, Data<double>&, const InVector<double>&,
                                            const InVector<double>&, const InVector<double>&);
template double kinetic_energy<double>(const Model&, Data<double>&, const InVector<double>&,
                                       const InVector<double>&);
template double potential_energy<double>(const Model&, Data<double>&, const InVector<double>&);
template spatial::Vec3<double> center_of_mass<double>(const Model&, Data<double>&, const InVector<double>&);

double total_mass(const Model& model) {
  double mass = 0.0;
  for (const Body& body : model.bodies()) mass += body.inertia.mass;
  return mass;
}

}  // namespace gait::dynamics
