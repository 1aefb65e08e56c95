#include "model_factory.hpp"

#include <cmath>
#include <stdexcept>

namespace gait::test {

namespace {

using dynamics::JointType;
using dynamics::Model;
using spatial::Inertia;
using spatial::Transform;

constexpr double kStandardGravity = 9.81;

Eigen::Vector3d down_gravity() { return Eigen::Vector3d(0.0, 0.0, -kStandardGravity); }

/// A slender link along −z from its joint: COM at distance com_from_joint below the joint, the
/// given moment about the COM for pitch (y); roll (x) the same, yaw (z) a tenth of it — the
/// planar models never excite x and z.
Inertia link_below_joint(double mass, double com_from_joint, double pitch_inertia) {
  Inertia inertia;
  inertia.mass = mass;
  inertia.com = Eigen::Vector3d(0.0, 0.0, -com_from_joint);
  inertia.inertia_about_com = Eigen::Vector3d(pitch_inertia, pitch_inertia, 0.1 * pitch_inertia).asDiagonal();
  return inertia;
}

struct PlanarBipedNumbers {
  double torso_mass, torso_com_above_hip, torso_inertia;
  double thigh_mass, thigh_length, thigh_com_from_hip, thigh_inertia;
  double shin_mass, shin_length, shin_com_from_knee, shin_inertia;
  const char* thigh_name;
  const char* shin_name;
};

Model planar_biped(const PlanarBipedNumbers& n) {
  Model model(down_gravity());
  const Eigen::Vector3d pitch_axis = Eigen::Vector3d::UnitY();
  Inertia torso;
  torso.mass = n.torso_mass;
  torso.com = Eigen::Vector3d(0.0, 0.0, n.torso_com_above_hip);
  torso.inertia_about_com = Eigen::Vector3d(n.torso_inertia, n.torso_inertia, 0.1 * n.torso_inertia).asDiagonal();
  const int base = model.add_body(0, JointType::planar, pitch_axis, Transform<double>::identity(), torso, "torso");
  for (const std::string side : {"left", "right"}) {
    const int thigh = model.add_body(base, JointType::revolute, pitch_axis, Transform<double>::identity(),
                                     link_below_joint(n.thigh_mass, n.thigh_com_from_hip, n.thigh_inertia),
                                     side + "_" + n.thigh_name);
    const int shin = model.add_body(thigh, JointType::revolute, pitch_axis,
                                    spatial::translation(Eigen::Vector3d(0.0, 0.0, -n.thigh_length)),
                                    link_below_joint(n.shin_mass, n.shin_com_from_knee, n.shin_inertia),
                                    side + "_" + n.shin_name);
    model.add_point(shin, Eigen::Vector3d(0.0, 0.0, -n.shin_length), side + "_toe");
  }
  model.add_point(base, Eigen::Vector3d::Zero(), "hip");
  return model;
}

/// Rotational inertia of a uniform box of the given mass and edge lengths, about its centre.
Eigen::Matrix3d box_inertia(double mass, double lx, double ly, double lz) {
  return Eigen::Vector3d(mass / 12.0 * (ly * ly + lz * lz), mass / 12.0 * (lx * lx + lz * lz),
                         mass / 12.0 * (lx * lx + ly * ly))
      .asDiagonal();
}

Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  q.normalize();
  return q.toRotationMatrix();
}

}  // namespace

Model rabbit_model() {
  // RABBIT: torso 20 kg, 0.625 m, COM 0.2 m from the hip, 2.22 kg m²; femur 6.8 kg, 0.4 m,
  // 0.163 m, 1.08 kg m²; tibia 3.2 kg, 0.4 m, 0.128 m, 0.93 kg m² (mabel.md, "RABBIT").
  return planar_biped({20.0, 0.2, 2.22, 6.8, 0.4, 0.163, 1.08, 3.2, 0.4, 0.128, 0.93, "femur", "tibia"});
}

Model mabel_linkage_model() {
  // mabel.md reconstruction: torso 40.9 kg, COM 0.20 m above the hip, 1.4 kg m² (E); thigh
  // 3.2 kg, 0.5 m (D), COM 0.16 m from the hip, 0.07 kg m² (E); shin 2.9 kg, 0.5 m (D), COM
  // 0.17 m from the knee, 0.06 kg m² (E).
  return planar_biped({40.9, 0.20, 1.4, 3.2, 0.5, 0.16, 0.07, 2.9, 0.5, 0.17, 0.06, "thigh", "shin"});
}

Model planar_chain_model(int n_links) {
  if (n_links < 1) throw std::invalid_argument("planar_chain_model: expected n_links >= 1");
  // Made-up test numbers: a 5 kg base and links of 0.3 m with decreasing mass.
  Model model(down_gravity());
  Inertia base;
  base.mass = 5.0;
  base.inertia_about_com = box_inertia(5.0, 0.3, 0.3, 0.3);
  int parent = model.add_body(0, JointType::planar, Eigen::Vector3d::UnitY(), Transform<double>::identity(), base,
                              "base");
  for (int k = 0; k < n_links; ++k) {
    const double mass = 2.0 - 0.2 * k;
    const auto placement = k == 0 ? Transform<double>::identity()
                                  : spatial::translation(Eigen::Vector3d(0.0, 0.0, -0.3));
    parent = model.add_body(parent, JointType::revolute, Eigen::Vector3d::UnitY(), placement,
                            link_below_joint(mass, 0.15, mass * 0.3 * 0.3 / 12.0), "link" + std::to_string(k + 1));
  }
  model.add_point(parent, Eigen::Vector3d(0.0, 0.0, -0.3), "tip");
  return model;
}

Model quadruped_model() {
  // Stated in seed 000 §5: 76 kg in total, torso 1.2 m long and 0.35 m wide, 0.6 m standing
  // height with the knees slightly bent, legs of hip (ab/ad), thigh (hip swing) and shank
  // (knee). Estimates: torso 52 kg as a uniform 1.2 × 0.35 × 0.2 m box; per leg a 1.5 kg hip
  // link (0.06 m lateral offset), a 3 kg thigh and a 1.5 kg shank of 0.35 m each (24 kg of
  // legs); ab/ad axes at the torso corners (±0.5 m, ±0.175 m).
  Model model(down_gravity());
  Inertia torso;
  torso.mass = 52.0;
  torso.inertia_about_com = box_inertia(52.0, 1.2, 0.35, 0.2);
  const int base = model.add_body(0, JointType::free_flyer, Eigen::Vector3d::UnitZ(), Transform<double>::identity(),
                                  torso, "torso");
  struct Leg {
    const char* name;
    double x, y;
  };
  const double link = 0.35, hip_offset = 0.06;
  for (const Leg& leg : {Leg{"front_left", 0.5, 0.175}, Leg{"front_right", 0.5, -0.175},
                         Leg{"hind_left", -0.5, 0.175}, Leg{"hind_right", -0.5, -0.175}}) {
    const std::string prefix = leg.name;
    const double side = leg.y > 0 ? 1.0 : -1.0;
    Inertia hip;
    hip.mass = 1.5;
    hip.com = Eigen::Vector3d(0.0, side * hip_offset / 2, 0.0);
    hip.inertia_about_com = box_inertia(1.5, 0.08, hip_offset, 0.08);
    const int hip_body = model.add_body(base, JointType::revolute, Eigen::Vector3d::UnitX(),
                                        spatial::translation(Eigen::Vector3d(leg.x, leg.y, 0.0)), hip,
                                        prefix + "_hip");
    Inertia thigh;
    thigh.mass = 3.0;
    thigh.com = Eigen::Vector3d(0.0, 0.0, -link / 2);
    thigh.inertia_about_com = box_inertia(3.0, 0.06, 0.06, link);
    const int thigh_body = model.add_body(hip_body, JointType::revolute, Eigen::Vector3d::UnitY(),
                                          spatial::translation(Eigen::Vector3d(0.0, side * hip_offset, 0.0)),
                                          thigh, prefix + "_thigh");
    Inertia shank;
    shank.mass = 1.5;
    shank.com = Eigen::Vector3d(0.0, 0.0, -link / 2);
    shank.inertia_about_com = box_inertia(1.5, 0.04, 0.04, link);
    const int shank_body = model.add_body(thigh_body, JointType::revolute, Eigen::Vector3d::UnitY(),
                                          spatial::translation(Eigen::Vector3d(0.0, 0.0, -link)), shank,
                                          prefix + "_shank");
    model.add_point(shank_body, Eigen::Vector3d(0.0, 0.0, -link), prefix + "_foot");
  }
  return model;
}

Model random_tree_model(int n_bodies, unsigned seed) {
  if (n_bodies < 1) throw std::invalid_argument("random_tree_model: expected n_bodies >= 1");
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0), centred(-1.0, 1.0);
  Model model(down_gravity());
  for (int i = 1; i <= n_bodies; ++i) {
    const int parent = std::uniform_int_distribution<int>(0, i - 1)(rng);
    const JointType type = unit(rng) < 0.75 ? JointType::revolute : JointType::prismatic;
    const Eigen::Vector3d axis = Eigen::Vector3d(centred(rng), centred(rng), centred(rng)).normalized();
    Transform<double> placement;
    placement.E = random_rotation(rng);
    placement.r = 0.4 * Eigen::Vector3d(centred(rng), centred(rng), centred(rng));
    Inertia inertia;
    inertia.mass = 0.5 + 1.5 * unit(rng);
    inertia.com = 0.2 * Eigen::Vector3d(centred(rng), centred(rng), centred(rng));
    // Principal moments within a factor two of each other satisfy the triangle inequality.
    const Eigen::Vector3d moments = inertia.mass * 0.01 * (Eigen::Vector3d::Ones() + Eigen::Vector3d(unit(rng), unit(rng), unit(rng)));
    const Eigen::Matrix3d R = random_rotation(rng);
    inertia.inertia_about_com = R * moments.asDiagonal() * R.transpose();
    const std::string name = "body" + std::to_string(i);
    model.add_body(parent, type, axis, placement, inertia, name);
    model.add_point(i, 0.3 * Eigen::Vector3d(centred(rng), centred(rng), centred(rng)), name + "_point");
  }
  return model;
}

std::vector<NamedModel> all_models() {
  std::vector<NamedModel> models;
  models.push_back({"rabbit", rabbit_model()});
  models.push_back({"mabel_linkage", mabel_linkage_model()});
  models.push_back({"planar_chain_7dof", planar_chain_model(4)});
  models.push_back({"quadruped", quadruped_model()});
  models.push_back({"random_tree_8", random_tree_model(8, 1u)});
  models.push_back({"random_tree_36", random_tree_model(36, 2u)});
  return models;
}

Eigen::VectorXd random_configuration(const dynamics::Model& model, std::mt19937& rng, double range) {
  std::uniform_real_distribution<double> joint(-range, range), position(-1.0, 1.0);
  Eigen::VectorXd q(model.nq());
  for (int i = 1; i < model.num_bodies(); ++i) {
    const dynamics::Body& body = model.body(i);
    if (body.joint == JointType::free_flyer) {
      for (int k = 0; k < 3; ++k) q[body.q_index + k] = position(rng);
      std::normal_distribution<double> normal(0.0, 1.0);
      Eigen::Vector4d quat(normal(rng), normal(rng), normal(rng), normal(rng));
      q.segment<4>(body.q_index + 3) = quat.normalized();
    } else {
      for (int k = 0; k < body.nq; ++k) q[body.q_index + k] = joint(rng);
    }
  }
  return q;
}

Eigen::VectorXd random_tangent(const dynamics::Model& model, std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> entry(-scale, scale);
  Eigen::VectorXd v(model.nv());
  for (Eigen::Index k = 0; k < v.size(); ++k) v[k] = entry(rng);
  return v;
}

}  // namespace gait::test
