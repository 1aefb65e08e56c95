#pragma once
/// Test-only robot models (their physical numbers live here, not in libgait) and random states.
/// Every model test loops over all_models(), so a model added here is tested everywhere.
#include <Eigen/Dense>

#include <random>
#include <string>
#include <vector>

#include "gait/dynamics/model.hpp"

namespace gait::test {

/// RABBIT, the five-link planar walker (Westervelt, Grizzle, Koditschek 2003; the numbers of
/// /work/shared/reference/mabel.md "RABBIT"): planar floating base on the torso with the hip at
/// the base origin, femurs and tibias on revolute joints about +y. Bodies "torso",
/// "left_femur", "left_tibia", "right_femur", "right_tibia"; points "left_toe", "right_toe",
/// "hip". q = (x, z, pitch, left hip, left knee, right hip, right knee); all joint angles 0
/// is the straight upright pose, legs along −z.
dynamics::Model rabbit_model();

/// MABEL's linkage with the reconstruction estimates of mabel.md (torso 40.9 kg, thigh and
/// shin 0.5 m, ...), same topology and names as rabbit_model with "thigh"/"shin". The boom and
/// transmissions are not included.
dynamics::Model mabel_linkage_model();

/// A planar base followed by a serial chain of n revolute links about +y (3 + n DoF);
/// planar_chain_model(4) is the 7-DoF tree of the ABA speed target. Point "tip" at the end.
dynamics::Model planar_chain_model(int n_links);

/// Seed 000's 18-DoF quadruped: free-flyer torso (1.2 m × 0.35 m, stated), four legs of
/// ab/ad (about x), hip (about y) and knee (about y) joints, 76 kg in total (stated), about
/// 0.6 m standing height with the knees slightly bent (stated). Masses, inertias and link
/// lengths are estimates (see model_factory.cpp). Legs "front_left", "front_right",
/// "hind_left", "hind_right", bodies "<leg>_hip", "<leg>_thigh", "<leg>_shank", points
/// "<leg>_foot".
dynamics::Model quadruped_model();

/// A random tree of n_bodies revolute/prismatic joints with random axes, placements and
/// physically valid (positive-definite, triangle-inequality) inertias; one point per body.
dynamics::Model random_tree_model(int n_bodies, unsigned seed);

struct NamedModel {
  std::string name;
  dynamics::Model model;
};
/// Every model above (random trees of 8 and 36 bodies).
std::vector<NamedModel> all_models();

/// A random configuration: joint coordinates uniform in [−range, range], free-flyer positions
/// in [−1, 1]³ and uniformly random unit quaternions.
Eigen::VectorXd random_configuration(const dynamics::Model& model, std::mt19937& rng, double range = 1.5);
/// A random vector of size nv with entries uniform in [−scale, scale].
Eigen::VectorXd random_tangent(const dynamics::Model& model, std::mt19937& rng, double scale = 1.0);

}  // namespace gait::test
