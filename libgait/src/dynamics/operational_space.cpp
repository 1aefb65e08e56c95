#include "gait/dynamics/operational_space.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "gait/dynamics/algorithms.hpp"

namespace gait::dynamics {

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using spatial::Transform;

/// The inertia of a body whose frame changes by F (old → new frame, x_new = E (x_old − r)).
spatial::Inertia move_inertia(const spatial::Inertia& inertia, const Transform<double>& F) {
  spatial::Inertia moved;
  moved.mass = inertia.mass;
  moved.com = F.E * (inertia.com - F.r);
  moved.inertia_about_com = F.E * inertia.inertia_about_com * F.E.transpose();
  return moved;
}

Eigen::Vector3d move_point(const Eigen::Vector3d& p, const Transform<double>& F) { return F.E * (p - F.r); }

void require_floating_base_tree(const Model& model) {
  if (model.num_bodies() < 2 || model.body(1).joint != JointType::free_flyer || model.body(1).parent != 0)
    throw std::invalid_argument(
        "OperationalSpaceModel: expected a floating-base tree (body 1 a free flyer on the world)");
  for (int i = 2; i < model.num_bodies(); ++i)
    if (model.body(i).parent == 0)
      throw std::invalid_argument("OperationalSpaceModel: expected every body below the floating base, but body \"" +
                                  model.body(i).name + "\" hangs on the world");
}

/// Writes the v-columns of each body's strict descendants.
std::vector<std::vector<int>> strict_descendant_columns(const Model& model) {
  std::vector<std::vector<int>> columns(static_cast<std::size_t>(model.num_bodies()));
  for (int j = 1; j < model.num_bodies(); ++j)
    for (int a = model.body(j).parent; a > 0; a = model.body(a).parent)
      for (int k = 0; k < model.body(j).nv; ++k)
        columns[static_cast<std::size_t>(a)].push_back(model.body(j).v_index + k);
  return columns;
}

/// One inward step of seed Table 1 for a joint of NV coordinates: eliminates the interaction
/// force of body i with its parent p, updating I^A_p, β^A_p and the couplings B_p,k (k ∈ {i} ∪ c*(i)).
template <int NV>
void inward_step(const Model& model, const std::vector<std::vector<int>>& descendants, OperationalSpaceData& os,
                 int i) {
  const Body& body = model.body(i);
  const auto iu = static_cast<std::size_t>(i);
  const auto pu = static_cast<std::size_t>(body.parent);
  const Data<double>& d = os.renumbered;
  const Transform<double>& X = d.parent_to_body[iu];
  const Mat6& IA = os.articulated_inertia[iu];
  const Eigen::Matrix<double, 6, NV> Phi = d.motion_subspace[iu].leftCols<NV>();
  Eigen::Matrix<double, 6, NV> U;
  U.noalias() = IA * Phi;
  Eigen::Matrix<double, NV, NV> D;
  D.noalias() = Phi.transpose() * U;
  Eigen::Matrix<double, NV, NV> D_inverse;
  if constexpr (NV == 1)
    D_inverse(0, 0) = 1.0 / D(0, 0);
  else if constexpr (NV <= 4)
    D_inverse = D.inverse();
  else
    D_inverse = D.llt().solve(Eigen::Matrix<double, NV, NV>::Identity());
  Eigen::Matrix<double, 6, NV> UD;
  UD.noalias() = U * D_inverse;
  // Lᵀ = 1 − I^A K = 1 − U D Φᵀ (eq. 37); Lᵀ I^A is the articulated inertia handed to the parent.
  Mat6 Ia = IA;
  Ia.noalias() -= UD * U.transpose();
  os.articulated_inertia[pu] += X.inverse_apply_inertia(Ia, body.parent_rotation);
  Vec6 carried = os.articulated_bias[iu];
  carried.noalias() += IA * d.velocity_product[iu];
  const Eigen::Matrix<double, NV, 1> along = Phi.transpose() * carried;
  carried.noalias() -= UD * along;
  os.articulated_bias[pu] += X.inverse_apply_force(carried);
  // B_p,i = −^iX_pᵀ I^A Φ D, and B_p,k = ^iX_pᵀ Lᵀ B_i,k for the descendants.
  for (int k = 0; k < NV; ++k)
    os.coupling[pu].col(body.v_index + k) = -X.inverse_apply_force(Vec6(UD.col(k)));
  for (const int column : descendants[iu]) {
    const Vec6 b = os.coupling[iu].col(column);
    const Eigen::Matrix<double, NV, 1> b_along = Phi.transpose() * b;
    Vec6 moved = b;
    moved.noalias() -= UD * b_along;
    os.coupling[pu].col(column) = X.inverse_apply_force(moved);
  }
}

}  // namespace

OperationalSpaceModel::OperationalSpaceModel(const Model& model, int task_body, std::vector<int> contact_points)
    : model_(&model), renumbered_(model.gravity()), task_body_(task_body), contact_points_(std::move(contact_points)) {
  require_floating_base_tree(model);
  if (task_body < 1 || task_body >= model.num_bodies())
    throw std::invalid_argument("OperationalSpaceModel: expected a task body in [1, " +
                                std::to_string(model.num_bodies() - 1) + "], got " + std::to_string(task_body));
  for (const int point : contact_points_)
    if (point < 0 || point >= model.num_points())
      throw std::invalid_argument("OperationalSpaceModel: expected contact point ids in [0, " +
                                  std::to_string(model.num_points() - 1) + "], got " + std::to_string(point));
  const int n = model.num_bodies();
  const auto nu = static_cast<std::size_t>(n);

  // Path from the task body to the old base; the joints on it are reversed (§4.3, Fig. 4).
  std::vector<bool> on_path(nu, false);  // body whose own joint lies on the path
  for (int b = task_body; b > 1; b = model.body(b).parent) {
    const JointType type = model.body(b).joint;
    if (type != JointType::revolute && type != JointType::prismatic)
      throw std::invalid_argument("OperationalSpaceModel: the joint of \"" + model.body(b).name +
                                  "\" on the path to the base is " + to_string(type) +
                                  "; only revolute and prismatic joints can be reversed");
    on_path[static_cast<std::size_t>(b)] = true;
  }

  // New order: depth first from the task body over the undirected tree (parents first).
  std::vector<std::vector<int>> neighbours(nu);
  for (int b = 2; b < n; ++b) {
    neighbours[static_cast<std::size_t>(b)].push_back(model.body(b).parent);
    neighbours[static_cast<std::size_t>(model.body(b).parent)].push_back(b);
  }
  std::vector<int> order, new_parent_old(nu, 0);
  if (task_body == 1) {
    for (int b = 1; b < n; ++b) order.push_back(b);
    for (int b = 2; b < n; ++b) new_parent_old[static_cast<std::size_t>(b)] = model.body(b).parent;
  } else {
    std::vector<bool> seen(nu, false);
    std::vector<int> stack{task_body};
    seen[static_cast<std::size_t>(task_body)] = true;
    while (!stack.empty()) {
      const int b = stack.back();
      stack.pop_back();
      order.push_back(b);
      const auto& next = neighbours[static_cast<std::size_t>(b)];
      for (auto it = next.rbegin(); it != next.rend(); ++it)
        if (!seen[static_cast<std::size_t>(*it)]) {
          seen[static_cast<std::size_t>(*it)] = true;
          new_parent_old[static_cast<std::size_t>(*it)] = b;
          stack.push_back(*it);
        }
    }
  }

  // Frame changes (old frame → new frame) and the renumbered model.
  std::vector<Transform<double>> frame_change(nu, Transform<double>::identity());
  std::vector<int> new_index(nu, 0);
  for (const int b : order) {
    const Body& old = model.body(b);
    const auto bu = static_cast<std::size_t>(b);
    if (b == task_body) {
      // Renumbered, the new free flyer's coordinates are the task body's world pose.
      new_index[bu] = renumbered_.add_body(0, JointType::free_flyer, Eigen::Vector3d::UnitZ(),
                                           task_body == 1 ? old.placement : Transform<double>::identity(), old.inertia,
                                           old.name);
      continue;
    }
    const int parent = new_parent_old[bu];
    const auto pu = static_cast<std::size_t>(parent);
    if (old.parent == parent) {  // same direction: the joint is kept, expressed in the new parent frame
      new_index[bu] = renumbered_.add_body(new_index[pu], old.joint, old.axis, old.placement * frame_change[pu].inverse(),
                                           old.inertia, old.name);
    } else {  // reversed: b was the parent of `parent`, whose joint now connects them the other way
      const Body& child = model.body(parent);
      frame_change[bu] = child.placement;  // b's new frame is that joint's frame
      new_index[bu] = renumbered_.add_body(new_index[pu], child.joint, child.axis, frame_change[pu].inverse(),
                                           move_inertia(old.inertia, frame_change[bu]), old.name);
    }
  }
  for (const Point& point : model.points())
    renumbered_.add_point(point.body == 0 ? 0 : new_index[static_cast<std::size_t>(point.body)],
                          point.body == 0 ? point.position
                                          : move_point(point.position, frame_change[static_cast<std::size_t>(point.body)]),
                          point.name);
  old_base_in_renumbered_ = new_index[1];
  old_base_frame_change_ = frame_change[1];

  // Coordinate map: the joint of old body c lives on new body c (same sign) or, when reversed,
  // on new body parent(c) with the opposite sign.
  renumbered_coordinate_.assign(static_cast<std::size_t>(model.nv()), -1);
  coordinate_sign_.assign(static_cast<std::size_t>(model.nv()), 1.0);
  host_q_index_.assign(nu, 0);
  for (int c = 2; c < n; ++c) {
    const Body& old = model.body(c);
    const bool reversed = on_path[static_cast<std::size_t>(c)];
    const int host = reversed ? old.parent : c;
    const Body& now = renumbered_.body(new_index[static_cast<std::size_t>(host)]);
    host_q_index_[static_cast<std::size_t>(c)] = now.q_index;
    for (int k = 0; k < old.nv; ++k) {
      renumbered_coordinate_[static_cast<std::size_t>(old.v_index + k)] = now.v_index + k;
      coordinate_sign_[static_cast<std::size_t>(old.v_index + k)] = reversed ? -1.0 : 1.0;
    }
  }
  descendant_columns_ = strict_descendant_columns(renumbered_);

  // Seed eq. 58 with the smallest mass between the contacts and the task body.
  double smallest = std::numeric_limits<double>::infinity();
  const auto consider = [&](int b) {
    const double m = renumbered_.body(b).inertia.mass;
    if (m > 0.0) smallest = std::min(smallest, m);
  };
  if (contact_points_.empty()) {
    for (int b = 2; b < renumbered_.num_bodies(); ++b) consider(b);
  } else {
    for (const int point : contact_points_)
      for (int b = renumbered_.point(point).body; b > 1; b = renumbered_.body(b).parent) consider(b);
  }
  if (!std::isfinite(smallest)) smallest = renumbered_.body(1).inertia.mass;
  recommended_ground_mass_ = smallest / std::sqrt(std::numeric_limits<double>::epsilon());
}

void OperationalSpaceModel::map_state(const Data<double>& data, const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                      Eigen::VectorXd& q_renumbered, Eigen::VectorXd& v_renumbered) const {
  if (!is_renumbered()) {
    q_renumbered = q;
    v_renumbered = v;
    return;
  }
  const Model& model = *model_;
  const auto& X = data.world_to_body[static_cast<std::size_t>(task_body_)];
  const Eigen::Quaterniond orientation(Eigen::Matrix3d(X.E.transpose()));
  q_renumbered.head<3>() = X.r;
  q_renumbered.segment<4>(3) << orientation.x(), orientation.y(), orientation.z(), orientation.w();
  v_renumbered.head<6>() = data.v[static_cast<std::size_t>(task_body_)];
  for (int c = 2; c < model.num_bodies(); ++c) {
    const Body& old = model.body(c);
    const int first = renumbered_coordinate_[static_cast<std::size_t>(old.v_index)];
    const double sign = coordinate_sign_[static_cast<std::size_t>(old.v_index)];
    const int host_q = host_q_index_[static_cast<std::size_t>(c)];
    for (int k = 0; k < old.nq; ++k) q_renumbered[host_q + k] = sign * q[old.q_index + k];
    for (int k = 0; k < old.nv; ++k) v_renumbered[first + k] = sign * v[old.v_index + k];
  }
}

OperationalSpaceData::OperationalSpaceData(const OperationalSpaceModel& model)
    : original(model.model()),
      renumbered(model.renumbered()),
      q_renumbered(Eigen::VectorXd::Zero(model.renumbered().nq())),
      v_renumbered(Eigen::VectorXd::Zero(model.renumbered().nv())),
      articulated_inertia(static_cast<std::size_t>(model.renumbered().num_bodies()), Mat6::Zero()),
      articulated_bias(static_cast<std::size_t>(model.renumbered().num_bodies()), Vec6::Zero()),
      coupling(static_cast<std::size_t>(model.renumbered().num_bodies()),
               Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model.renumbered().nv())),
      renumbered_pseudoinverse(Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model.renumbered().nv())),
      old_base_jacobian(Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model.renumbered().nv())) {
  result.jacobian_pseudoinverse_transpose = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model.model().nv());
}

const OperationalSpaceQuantities& operational_space(const OperationalSpaceModel& os_model, OperationalSpaceData& os,
                                                    const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                                    std::optional<double> ground_mass) {
  const Model& original = os_model.model();
  const Model& model = os_model.renumbered();
  detail::require_size("operational_space", "q", original.nq(), q.size());
  detail::require_size("operational_space", "v", original.nv(), v.size());
  const double m_ground = ground_mass.value_or(os_model.recommended_ground_mass());
  if (!(m_ground > 0.0) && !os_model.contact_points().empty())
    throw std::invalid_argument("operational_space: expected a positive ground mass, got " + std::to_string(m_ground));

  if (os_model.is_renumbered()) forward_kinematics(original, os.original, q, v);
  os_model.map_state(os.original, q, v, os.q_renumbered, os.v_renumbered);
  Data<double>& d = os.renumbered;
  // World placements are needed only to turn gravity into the contact bodies' frames.
  detail::kinematics_pass<double>(model, d, os.q_renumbered, &os.v_renumbered, !os_model.contact_points().empty());

  // Outward pass (Table 1): I^A_i = I_i, β^A_i = v_i ×* I_i v_i.
  for (int i = 1; i < model.num_bodies(); ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const Mat6& I = model.body(i).spatial_inertia;
    os.articulated_inertia[iu] = I;
    const Vec6 momentum = I * d.v[iu];
    os.articulated_bias[iu] = spatial::cross_force<double>(d.v[iu], momentum);
  }
  // Table 2: each contact point holds a ground body of mass m_g through a spherical joint. Its
  // free modes are rotations, so it acts on the body as a point mass m_g at the contact that
  // gravity does not pull: Ĩ^A_i = I_i + ^cX_iᵀ L_cᵀ I_c ^cX_i, β̃ += ^cX_iᵀ L_cᵀ I_c ^cX_0 a_g.
  for (const int point : os_model.contact_points()) {
    const Point& contact = model.point(point);
    if (contact.body == 0) continue;
    const auto bu = static_cast<std::size_t>(contact.body);
    spatial::Inertia ground;
    ground.mass = m_ground;
    ground.com = contact.position;
    os.articulated_inertia[bu] += ground.matrix();
    const Eigen::Vector3d weight = m_ground * (d.world_to_body[bu].E * model.gravity());
    os.articulated_bias[bu].head<3>() += contact.position.cross(weight);
    os.articulated_bias[bu].tail<3>() += weight;
  }
  // Inward pass: eliminate every interaction force except the task body's.
  const auto& descendants = os_model.descendant_columns();
  for (int i = model.num_bodies() - 1; i >= 2; --i) {
    switch (model.body(i).nv) {
      case 1: inward_step<1>(model, descendants, os, i); break;
      case 3: inward_step<3>(model, descendants, os, i); break;
      default: inward_step<6>(model, descendants, os, i); break;
    }
  }
  OperationalSpaceQuantities& out = os.result;
  const Mat6& IA = os.articulated_inertia[1];
  out.inertia = 0.5 * (IA + IA.transpose());
  // b_t = β^A_1 − I^A_1 (^1X_0 a_g + [0; ω_1 × v_1]) (Table 1): gravity and the conventional
  // (not spatial) acceleration of the task frame.
  Vec6 offset = Vec6::Zero();
  offset.tail<3>() = d.parent_to_body[1].E * model.gravity() + d.v[1].head<3>().cross(d.v[1].tail<3>());  // ^1X_0 a_g
  out.bias = os.articulated_bias[1];
  out.bias.noalias() -= IA * offset;
  // J̄ᵀ = [1 B_12 … B_1N] in renumbered coordinates.
  Eigen::Matrix<double, 6, Eigen::Dynamic>& jbar = os.renumbered_pseudoinverse;
  jbar.leftCols<6>().setIdentity();
  jbar.rightCols(model.nv() - 6) = os.coupling[1].rightCols(model.nv() - 6);
  if (!os_model.is_renumbered()) {
    out.jacobian_pseudoinverse_transpose = jbar;
    return out;
  }
  // Back to the original coordinates, J̄ᵀ_orig = J̄ᵀ_new (∂v_orig/∂v_new)ᵀ: reversed joints flip
  // sign; the old base's twist is its body Jacobian in the renumbered tree, moved to its old frame.
  const auto& sign = os_model.coordinate_sign();
  const auto& column = os_model.renumbered_coordinate();
  for (int k = 6; k < original.nv(); ++k)
    out.jacobian_pseudoinverse_transpose.col(k) = sign[static_cast<std::size_t>(k)] * jbar.col(column[static_cast<std::size_t>(k)]);
  body_jacobian(model, d, os.q_renumbered, os_model.old_base_in_renumbered(), os.old_base_jacobian);
  const Mat6 to_old_frame = os_model.old_base_frame_change().inverse().motion_matrix();
  out.jacobian_pseudoinverse_transpose.leftCols<6>().noalias() =
      (jbar * os.old_base_jacobian.transpose()) * to_old_frame.transpose();
  return out;
}

Eigen::Matrix<double, 6, 1> task_bias_acceleration(const Model& model, Data<double>& data, const Eigen::VectorXd& q,
                                                   const Eigen::VectorXd& v, int task_body) {
  detail::require_body(model, "task_bias_acceleration", task_body);
  forward_kinematics(model, data, q, v);
  detail::acceleration_pass<double>(model, data, nullptr, Vec6::Zero(), data.a);
  const auto tu = static_cast<std::size_t>(task_body);
  Vec6 bias = data.a[tu];
  bias.tail<3>() += data.v[tu].head<3>().cross(data.v[tu].tail<3>());
  return bias;
}

OperationalSpaceQuantities operational_space_direct(const Model& model, Data<double>& data, const Eigen::VectorXd& q,
                                                    const Eigen::VectorXd& v, int task_body,
                                                    const std::vector<int>& contact_points) {
  detail::require_size("operational_space_direct", "q", model.nq(), q.size());
  detail::require_size("operational_space_direct", "v", model.nv(), v.size());
  if (task_body < 1 || task_body >= model.num_bodies())
    throw std::invalid_argument("operational_space_direct: expected a task body in [1, " +
                                std::to_string(model.num_bodies() - 1) + "], got " + std::to_string(task_body));
  const int n = model.nv();
  const Eigen::MatrixXd H = crba(model, data, q);
  // One kinematics pass serves the bias, the Jacobians and the J̇ v terms.
  const Eigen::VectorXd nle = nonlinear_effects(model, data, q, v);
  detail::acceleration_pass<double>(model, data, nullptr, Vec6::Zero(), data.a);
  Eigen::Matrix<double, 6, Eigen::Dynamic> Jt(6, n);
  detail::body_jacobian_from_placements<double>(model, data, task_body, Jt);
  const auto tu = static_cast<std::size_t>(task_body);
  Vec6 jt_dot_v = data.a[tu];
  jt_dot_v.tail<3>() += data.v[tu].head<3>().cross(data.v[tu].tail<3>());
  const Eigen::LLT<Eigen::MatrixXd> H_factor(H);
  const Eigen::MatrixXd Hinv_JtT = H_factor.solve(Jt.transpose());  // H⁻¹ J_tᵀ (n × 6)

  OperationalSpaceQuantities out;
  if (contact_points.empty()) {
    // Seed eqs. 10–13.
    out.inertia = (Jt * Hinv_JtT).inverse();
    out.inertia = 0.5 * (out.inertia + out.inertia.transpose()).eval();
    out.jacobian_pseudoinverse_transpose = out.inertia * Hinv_JtT.transpose();  // Λ J_t H⁻¹ (H symmetric)
    out.bias = out.jacobian_pseudoinverse_transpose * nle - out.inertia * jt_dot_v;
    return out;
  }
  // Seed eqs. 20–26 with stacked point contacts.
  const int m = 3 * static_cast<int>(contact_points.size());
  Eigen::MatrixXd Jc(m, n);
  Eigen::VectorXd jc_dot_v(m);
  Eigen::Matrix<double, 3, Eigen::Dynamic> Jp(3, n);
  for (std::size_t k = 0; k < contact_points.size(); ++k) {
    const int point = contact_points[k];
    detail::require_point(model, "operational_space_direct", point);
    detail::point_jacobian_from_placements<double>(model, data, point, Jp);
    Jc.middleRows(3 * static_cast<Eigen::Index>(k), 3) = Jp;
    jc_dot_v.segment<3>(3 * static_cast<Eigen::Index>(k)) = point_acceleration(model, data, point);
  }
  const Eigen::MatrixXd Hinv_JcT = H_factor.solve(Jc.transpose());                // H⁻¹ J_cᵀ (n × m)
  const Eigen::MatrixXd Lambda_c = (Jc * Hinv_JcT).inverse();                    // Λ_c (m × m)
  // J_t N_c H⁻¹ = J_t H⁻¹ − (J_t H⁻¹ J_cᵀ) Λ_c (J_c H⁻¹).
  const Eigen::MatrixXd Jt_Hinv = Hinv_JtT.transpose();                           // 6 × n
  const Eigen::MatrixXd Jt_Hinv_JcT = Jt * Hinv_JcT;                              // 6 × m
  const Eigen::MatrixXd Jt_Nc_Hinv = Jt_Hinv - Jt_Hinv_JcT * Lambda_c * Hinv_JcT.transpose();
  out.inertia = (Jt_Nc_Hinv * Jt.transpose()).inverse();
  out.inertia = 0.5 * (out.inertia + out.inertia.transpose()).eval();
  out.jacobian_pseudoinverse_transpose = out.inertia * Jt_Nc_Hinv;
  out.bias = out.jacobian_pseudoinverse_transpose * nle - out.inertia * jt_dot_v +
             out.inertia * (Jt_Hinv_JcT * (Lambda_c * jc_dot_v));
  return out;
}

}  // namespace gait::dynamics
