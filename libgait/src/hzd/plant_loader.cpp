// The HybridPlant of a robot file: gait::hybrid::HybridModel behind the closed loop's interface.
#include <memory>
#include <mutex>
#include <type_traits>
#include <vector>

#include "gait/hybrid/hybrid_model.hpp"
#include "gait/hzd/problem.hpp"

namespace gait::hzd {
namespace {

/// Workspaces handed out one per concurrent call, so that the plant stays immutable and
/// thread-safe while repeated calls reuse their buffers instead of reallocating them. AutoDiff
/// workspaces are kept per derivative-vector size: a buffer left with derivatives of another size
/// would be combined with the new ones by the algorithms' incremental updates.
template <class Workspace>
class WorkspacePool {
 public:
  explicit WorkspacePool(const hybrid::HybridModel& model) : model_(&model) {}

  class Lease {
   public:
    Lease(WorkspacePool& pool, std::unique_ptr<Workspace> w, Eigen::Index size)
        : pool_(&pool), workspace_(std::move(w)), size_(size) {}
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ~Lease() { pool_->give_back(std::move(workspace_), size_); }
    Workspace& operator*() { return *workspace_; }

   private:
    WorkspacePool* pool_;
    std::unique_ptr<Workspace> workspace_;
    Eigen::Index size_;
  };

  Lease take(Eigen::Index derivative_size = 0) {
    std::unique_ptr<Workspace> w;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (auto it = free_.begin(); it != free_.end(); ++it)
        if (it->first == derivative_size) {
          w = std::move(it->second);
          free_.erase(it);
          break;
        }
    }
    if (!w) w = std::make_unique<Workspace>(*model_);
    return Lease(*this, std::move(w), derivative_size);
  }

 private:
  void give_back(std::unique_ptr<Workspace> w, Eigen::Index derivative_size) {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.emplace_back(derivative_size, std::move(w));
  }

  const hybrid::HybridModel* model_;
  std::mutex mutex_;
  std::vector<std::pair<Eigen::Index, std::unique_ptr<Workspace>>> free_;
};

template <class S>
Eigen::Index derivative_size(const Vector<S>& v) {
  Eigen::Index size = 0;
  for (Eigen::Index i = 0; i < v.size(); ++i) size = std::max(size, v[i].derivatives().size());
  return size;
}

int plant_axis(int world_axis) { return world_axis == 0 ? 0 : 1; }

PlantConstraint to_plant(const hybrid::Constraint& c, const robot::RobotDescription& robot) {
  PlantConstraint out;
  if (c.kind == hybrid::Constraint::Kind::point) {
    out.kind = PlantConstraint::Kind::point;
    out.point = robot.points.at(static_cast<size_t>(c.point)).name;
    out.axis = plant_axis(c.axis);
  } else {
    out.kind = PlantConstraint::Kind::coordinate;
    out.coordinate = c.coordinate;
    out.value = c.value.value_or(0.0);
  }
  return out;
}

class HybridModelPlant final : public HybridPlant {
 public:
  explicit HybridModelPlant(hybrid::HybridModel model)
      : model_(std::move(model)), double_pool_(model_), ad_pool_(model_), ad_plant_pool_(model_), ad_loop_pool_(model_),
        ad_pair_pool_(model_) {
    const auto& robot = model_.robot().description();
    for (const auto& d : model_.domains()) {
      PlantDomain pd;
      pd.name = d.name;
      pd.inputs = d.inputs;
      for (const auto& c : d.constraints) pd.constraints.push_back(to_plant(c, robot));
      for (const auto& g : d.guards) {
        PlantGuard pg;
        pg.name = g.name;
        pg.threshold = g.threshold;
        pg.direction = g.direction;
        pg.next_domain = g.next_domain;
        switch (g.kind) {
          case hybrid::GuardKind::point_position:
            pg.kind = PlantGuard::Kind::point_position;
            pg.point = robot.points.at(static_cast<size_t>(g.point)).name;
            pg.axis = plant_axis(g.axis);
            break;
          case hybrid::GuardKind::constraint_force:
            pg.kind = PlantGuard::Kind::constraint_force;
            pg.lambda_index = g.constraint;
            break;
          case hybrid::GuardKind::coordinate_value:
            pg.kind = PlantGuard::Kind::coordinate_value;
            pg.coordinate = g.coordinate;
            break;
        }
        pd.guards.push_back(pg);
      }
      domains_.push_back(std::move(pd));
    }
  }

  const robot::RobotDescription& description() const override { return model_.robot().description(); }
  const std::vector<PlantDomain>& domains() const override { return domains_; }

  void dynamics(int domain, const Vector<double>& q, const Vector<double>& dq, AffineDynamics<double>& out) const override {
    auto lease = double_pool_.take();
    dynamics_t(domain, *lease, q, dq, out);
  }
  void dynamics(int domain, const Vector<ADScalar>& q, const Vector<ADScalar>& dq,
                AffineDynamics<ADScalar>& out) const override {
    auto lease = ad_pool_.take(derivative_size(q));
    dynamics_t(domain, *lease, q, dq, out);
  }
  void dynamics(int domain, const Vector<ADPlantScalar>& q, const Vector<ADPlantScalar>& dq,
                AffineDynamics<ADPlantScalar>& out) const override {
    auto lease = ad_plant_pool_.take(derivative_size(q));
    dynamics_t(domain, *lease, q, dq, out);
  }
  void dynamics(int domain, const Vector<ADPairScalar>& q, const Vector<ADPairScalar>& dq,
                AffineDynamics<ADPairScalar>& out) const override {
    auto lease = ad_pair_pool_.take();
    dynamics_t(domain, *lease, q, dq, out);
  }
  void dynamics_and_rest(int domain, const Vector<double>& q, const Vector<double>& dq, AffineDynamics<double>& out,
                         AffineDynamics<double>& at_rest) const override {
    auto lease = double_pool_.take();
    dynamics_and_rest_t(domain, *lease, q, dq, out, at_rest);
  }
  void dynamics_residual(int domain, const Vector<double>& q, const Vector<double>& dq, const Vector<double>& ddq,
                         const Eigen::VectorXd& u, const Eigen::VectorXd& lambda, Vector<double>& force,
                         Vector<double>& constraint) const override {
    auto lease = double_pool_.take();
    hybrid::dynamics_residual<double>(model_, domain, *lease, q, dq, ddq, u, lambda, force, constraint);
  }
  void dynamics_residual(int domain, const Vector<ADPairScalar>& q, const Vector<ADPairScalar>& dq,
                         const Vector<ADPairScalar>& ddq, const Eigen::VectorXd& u, const Eigen::VectorXd& lambda,
                         Vector<ADPairScalar>& force, Vector<ADPairScalar>& constraint) const override {
    auto lease = ad_pair_pool_.take();
    hybrid::dynamics_residual<ADPairScalar>(model_, domain, *lease, q, dq, ddq, u, lambda, force, constraint);
  }
  void dynamics_residuals_with_rest(int domain, const Vector<double>& q, const Vector<double>& dq,
                                    const Vector<double>& ddq, const Eigen::VectorXd& u, const Eigen::VectorXd& lambda,
                                    const Vector<double>& ddq_rest, const Eigen::VectorXd& u_rest,
                                    const Eigen::VectorXd& lambda_rest, Vector<double>& force,
                                    Vector<double>& constraint, Vector<double>& force_rest,
                                    Vector<double>& constraint_rest) const override {
    auto lease = double_pool_.take();
    hybrid::dynamics_residuals_with_rest<double>(model_, domain, *lease, q, dq, ddq, u, lambda, ddq_rest, u_rest,
                                                 lambda_rest, force, constraint, force_rest, constraint_rest);
  }
  void dynamics_residuals_with_rest(int domain, const Vector<ADPairScalar>& q, const Vector<ADPairScalar>& dq,
                                    const Vector<ADPairScalar>& ddq, const Eigen::VectorXd& u,
                                    const Eigen::VectorXd& lambda, const Vector<ADPairScalar>& ddq_rest,
                                    const Eigen::VectorXd& u_rest, const Eigen::VectorXd& lambda_rest,
                                    Vector<ADPairScalar>& force, Vector<ADPairScalar>& constraint,
                                    Vector<ADPairScalar>& force_rest,
                                    Vector<ADPairScalar>& constraint_rest) const override {
    auto lease = ad_pair_pool_.take();
    hybrid::dynamics_residuals_with_rest<ADPairScalar>(model_, domain, *lease, q, dq, ddq, u, lambda, ddq_rest,
                                                       u_rest, lambda_rest, force, constraint, force_rest,
                                                       constraint_rest);
  }
  void dynamics_matrices(int domain, const Vector<double>& q, Eigen::MatrixXd& mass,
                         Eigen::MatrixXd& input) const override {
    auto lease = double_pool_.take();
    mass = robot::mass_matrix<double>(model_.robot(), (*lease).robot, q);
    input = model_.domain(domain).input_matrix;
  }
  void reset(int domain, int guard, const Vector<double>& q, const Vector<double>& dq, Vector<double>& q_plus,
             Vector<double>& dq_plus) const override {
    auto lease = double_pool_.take();
    reset_t(domain, guard, *lease, q, dq, q_plus, dq_plus);
  }
  void reset(int domain, int guard, const Vector<ADScalar>& q, const Vector<ADScalar>& dq, Vector<ADScalar>& q_plus,
             Vector<ADScalar>& dq_plus) const override {
    auto lease = ad_pool_.take(derivative_size(q));
    reset_t(domain, guard, *lease, q, dq, q_plus, dq_plus);
  }
  void reset(int domain, int guard, const Vector<ADLoopScalar>& q, const Vector<ADLoopScalar>& dq,
             Vector<ADLoopScalar>& q_plus, Vector<ADLoopScalar>& dq_plus) const override {
    auto lease = ad_loop_pool_.take(derivative_size(q));
    reset_t(domain, guard, *lease, q, dq, q_plus, dq_plus);
  }
  Eigen::Matrix<double, 2, 1> point_position(int point, const Vector<double>& q) const override {
    return position_t(double_pool_, point, q);
  }
  Eigen::Matrix<ADScalar, 2, 1> point_position(int point, const Vector<ADScalar>& q) const override {
    return position_t(ad_pool_, point, q);
  }
  Eigen::Matrix<ADPlantScalar, 2, 1> point_position(int point, const Vector<ADPlantScalar>& q) const override {
    return position_t(ad_plant_pool_, point, q);
  }
  Eigen::Matrix<ADLoopScalar, 2, 1> point_position(int point, const Vector<ADLoopScalar>& q) const override {
    return position_t(ad_loop_pool_, point, q);
  }
  Eigen::Matrix<ADPairScalar, 2, 1> point_position(int point, const Vector<ADPairScalar>& q) const override {
    return position_t(ad_pair_pool_, point, q);
  }
  Eigen::Matrix<double, 2, 1> point_velocity(int point, const Vector<double>& q, const Vector<double>& dq) const override {
    return velocity_t(double_pool_, point, q, dq);
  }
  Eigen::Matrix<ADScalar, 2, 1> point_velocity(int point, const Vector<ADScalar>& q,
                                               const Vector<ADScalar>& dq) const override {
    return velocity_t(ad_pool_, point, q, dq);
  }
  Eigen::Matrix<ADPlantScalar, 2, 1> point_velocity(int point, const Vector<ADPlantScalar>& q,
                                                    const Vector<ADPlantScalar>& dq) const override {
    return velocity_t(ad_plant_pool_, point, q, dq);
  }
  Eigen::Matrix<ADLoopScalar, 2, 1> point_velocity(int point, const Vector<ADLoopScalar>& q,
                                                   const Vector<ADLoopScalar>& dq) const override {
    return velocity_t(ad_loop_pool_, point, q, dq);
  }
  Eigen::Matrix<ADPairScalar, 2, 1> point_velocity(int point, const Vector<ADPairScalar>& q,
                                                   const Vector<ADPairScalar>& dq) const override {
    return velocity_t(ad_pair_pool_, point, q, dq);
  }
  Eigen::Matrix<double, 2, Eigen::Dynamic> point_jacobian(int point, const Vector<double>& q) const override {
    auto lease = double_pool_.take();
    robot::Matrix2X<double> J;
    robot::planar_point_jacobian<double>(model_.robot(), (*lease).robot, q, point, J);
    return J;
  }

 private:
  template <class S>
  static Eigen::Index derivative_size_of(const Vector<S>& q) {
    // Workspaces of the fixed-size scalars need no sizing.
    if constexpr (std::is_same_v<S, double> || std::is_same_v<S, ADPairScalar>)
      return 0;
    else
      return derivative_size(q);
  }
  template <class S>
  Eigen::Matrix<S, 2, 1> position_t(WorkspacePool<hybrid::HybridData<S>>& pool, int point, const Vector<S>& q) const {
    auto lease = pool.take(derivative_size_of(q));
    const robot::Vector3<S> p = robot::point_position<S>(model_.robot(), (*lease).robot, q, point);
    return {p[0], p[2]};
  }
  template <class S>
  Eigen::Matrix<S, 2, 1> velocity_t(WorkspacePool<hybrid::HybridData<S>>& pool, int point, const Vector<S>& q,
                                    const Vector<S>& dq) const {
    auto lease = pool.take(derivative_size_of(q));
    const robot::Vector3<S> v = robot::point_velocity<S>(model_.robot(), (*lease).robot, q, dq, point);
    return {v[0], v[2]};
  }

  template <class S>
  static void read_dynamics(const hybrid::HybridData<S>& data, AffineDynamics<S>& out) {
    out.ddq_drift = data.ddq_drift;
    out.ddq_input = data.ddq_input;
    out.lambda_drift = data.lambda_drift;
    out.lambda_input = data.lambda_input;
  }

  template <class S>
  void dynamics_t(int domain, hybrid::HybridData<S>& data, const Vector<S>& q, const Vector<S>& dq,
                  AffineDynamics<S>& out) const {
    hybrid::constrained_dynamics<S>(model_, domain, data, q, dq);
    read_dynamics(data, out);
  }

  template <class S>
  void dynamics_and_rest_t(int domain, hybrid::HybridData<S>& data, const Vector<S>& q, const Vector<S>& dq,
                           AffineDynamics<S>& out, AffineDynamics<S>& at_rest) const {
    hybrid::constrained_dynamics_and_rest<S>(model_, domain, data, q, dq);
    read_dynamics(data, out);
    // The input parts do not depend on q̇.
    at_rest = out;
    at_rest.ddq_drift = data.ddq_drift_at_rest;
    at_rest.lambda_drift = data.lambda_drift_at_rest;
  }

  template <class S>
  void reset_t(int domain, int guard, hybrid::HybridData<S>& data, const Vector<S>& q, const Vector<S>& dq,
               Vector<S>& q_plus, Vector<S>& dq_plus) const {
    const int reset = model_.domain(domain).guards.at(static_cast<size_t>(guard)).reset;
    if (reset < 0) {
      q_plus = q;
      dq_plus = dq;
      return;
    }
    hybrid::apply_reset<S>(model_, reset, data, q, dq, q_plus, dq_plus);
  }

  hybrid::HybridModel model_;
  std::vector<PlantDomain> domains_;
  mutable WorkspacePool<hybrid::HybridData<double>> double_pool_;
  mutable WorkspacePool<hybrid::HybridData<ADScalar>> ad_pool_;
  mutable WorkspacePool<hybrid::HybridData<ADPlantScalar>> ad_plant_pool_;
  mutable WorkspacePool<hybrid::HybridData<ADLoopScalar>> ad_loop_pool_;
  mutable WorkspacePool<hybrid::HybridData<ADPairScalar>> ad_pair_pool_;
};

}  // namespace

std::shared_ptr<const HybridPlant> load_plant(const std::string& robot_file) {
  return std::make_shared<HybridModelPlant>(hybrid::load_hybrid_model(robot_file));
}

}  // namespace gait::hzd
