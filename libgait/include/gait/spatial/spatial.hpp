#pragma once
/// Spatial vector algebra in Featherstone's conventions (Rigid Body Dynamics Algorithms, 2008;
/// seed 000 §2.2). Motion and force 6-vectors are ordered [angular; linear]; a motion vector
/// (ω, v) holds the angular velocity and the velocity of the body-fixed point at the frame
/// origin, a force vector (n, f) the moment about the frame origin and the force.
///
/// Everything is templated on the scalar S (double, Eigen::AutoDiffScalar, ...). Nothing here
/// allocates for a fixed-size scalar.
#include <Eigen/Dense>

#include <type_traits>

namespace gait::spatial {

template <class S> using Vec3 = Eigen::Matrix<S, 3, 1>;
template <class S> using Mat3 = Eigen::Matrix<S, 3, 3>;
template <class S> using Vec6 = Eigen::Matrix<S, 6, 1>;
template <class S> using Mat6 = Eigen::Matrix<S, 6, 6>;

/// Skew-symmetric cross-product matrix: skew(p) w = p × w.
template <class S>
Mat3<S> skew(const Vec3<S>& p) {
  Mat3<S> m;
  m << S(0), -p.z(), p.y(),  //
      p.z(), S(0), -p.x(),   //
      -p.y(), p.x(), S(0);
  return m;
}

/// a × b for 3-vectors (or 3-vector blocks). Each product is materialised as a scalar before
/// the difference: with Eigen::AutoDiffScalar, a product involving a constant (an empty
/// derivative vector) and one of two variables have derivative expressions of different sizes,
/// which Eigen's `.cross()` subtracts as expressions and cannot reconcile (a debug assertion);
/// two materialised scalars it makes coherent. Arithmetic scalars take Eigen's cross product (the
/// materialised form made ABA 60 % slower).
template <class A, class B>
Vec3<typename A::Scalar> cross(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  using S = typename A::Scalar;
  if constexpr (std::is_arithmetic_v<S>) {
    return a.cross(b);
  } else {
    const Vec3<S> x = a, y = b;
    Vec3<S> out;
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3, k = (i + 2) % 3;
      const S first = x[j] * y[k];
      const S second = x[k] * y[j];
      out[i] = S(first - second);
    }
    return out;
  }
}

/// Motion cross product v× = [ω̂ 0; v̂ ω̂] for v = (ω, v): (v×) m is the rate of change of the
/// motion vector m moving with velocity v.
template <class S>
Mat6<S> crm(const Vec6<S>& v) {
  const Vec3<S> w = v.template head<3>(), lin = v.template tail<3>();
  Mat6<S> m = Mat6<S>::Zero();
  m.template topLeftCorner<3, 3>() = skew<S>(w);
  m.template bottomLeftCorner<3, 3>() = skew<S>(lin);
  m.template bottomRightCorner<3, 3>() = skew<S>(w);
  return m;
}

/// Force cross product v×* = −(v×)ᵀ = [ω̂ v̂; 0 ω̂].
template <class S>
Mat6<S> crf(const Vec6<S>& v) {
  const Vec3<S> w = v.template head<3>(), lin = v.template tail<3>();
  Mat6<S> m = Mat6<S>::Zero();
  m.template topLeftCorner<3, 3>() = skew<S>(w);
  m.template topRightCorner<3, 3>() = skew<S>(lin);
  m.template bottomRightCorner<3, 3>() = skew<S>(w);
  return m;
}

/// v × m for motion vectors, without forming the 6×6 matrix.
template <class S>
Vec6<S> cross_motion(const Vec6<S>& v, const Vec6<S>& m) {
  const Vec3<S> w = v.template head<3>(), lin = v.template tail<3>();
  const Vec3<S> mw = m.template head<3>(), ml = m.template tail<3>();
  Vec6<S> out;
  out.template head<3>() = cross(w, mw);
  out.template tail<3>() = cross(w, ml) + cross(lin, mw);
  return out;
}

/// v ×* f for a motion vector v and a force vector f, without forming the 6×6 matrix.
template <class S>
Vec6<S> cross_force(const Vec6<S>& v, const Vec6<S>& f) {
  const Vec3<S> w = v.template head<3>(), lin = v.template tail<3>();
  const Vec3<S> fn = f.template head<3>(), ff = f.template tail<3>();
  Vec6<S> out;
  out.template head<3>() = cross(w, fn) + cross(lin, ff);
  out.template tail<3>() = cross(w, ff);
  return out;
}

/// What a caller knows about a transform's rotation E, so that inertia transforms can skip
/// work: a rotation about one coordinate axis touches only two rows and columns.
enum class RotationStructure { general, about_x, about_y, about_z, identity };

/// A Plücker coordinate transform from frame A to frame B, X = plx(E, r) = [E 0; −E r̂ E]:
/// E (3×3, orthonormal) maps A-coordinates of a 3-vector to B-coordinates, r is the origin of B
/// expressed in A coordinates. It maps motion vectors: v_B = X v_A; forces map with
/// X* = X⁻ᵀ = [E −E r̂; 0 E].
template <class S>
struct Transform {
  Mat3<S> E = Mat3<S>::Identity();
  Vec3<S> r = Vec3<S>::Zero();

  static Transform identity() { return Transform{}; }

  /// X v for a motion vector v (6).
  Vec6<S> apply_motion(const Vec6<S>& v) const {
    Vec6<S> out;
    out.template head<3>().noalias() = E * v.template head<3>();
    out.template tail<3>().noalias() = E * (v.template tail<3>() - cross(r, v.template head<3>()));
    return out;
  }
  /// X* f for a force vector f (6).
  Vec6<S> apply_force(const Vec6<S>& f) const {
    Vec6<S> out;
    out.template head<3>().noalias() = E * (f.template head<3>() - cross(r, f.template tail<3>()));
    out.template tail<3>().noalias() = E * f.template tail<3>();
    return out;
  }
  /// X⁻¹ v: a motion vector from B back to A.
  Vec6<S> inverse_apply_motion(const Vec6<S>& v) const {
    Vec6<S> out;
    out.template head<3>().noalias() = E.transpose() * v.template head<3>();
    out.template tail<3>().noalias() = E.transpose() * v.template tail<3>();
    out.template tail<3>() += cross(r, Vec3<S>(out.template head<3>()));
    return out;
  }
  /// Xᵀ f = (X*)⁻¹ f: a force vector from B back to A.
  Vec6<S> inverse_apply_force(const Vec6<S>& f) const {
    Vec6<S> out;
    out.template tail<3>().noalias() = E.transpose() * f.template tail<3>();
    out.template head<3>().noalias() = E.transpose() * f.template head<3>();
    out.template head<3>() += cross(r, Vec3<S>(out.template tail<3>()));
    return out;
  }
  /// Xᵀ I X: a spatial inertia (or articulated inertia, any symmetric 6×6 force-from-motion map)
  /// expressed in B, brought back to A. Uses the block structure instead of two 6×6 products;
  /// `structure` (a promise about E, not checked) lets it skip the zeros of E.
  Mat6<S> inverse_apply_inertia(const Mat6<S>& I, RotationStructure structure = RotationStructure::general) const;
  /// X* I X⁻¹: a spatial inertia expressed in A, expressed in B.
  Mat6<S> apply_inertia(const Mat6<S>& I) const { return inverse().inverse_apply_inertia(I); }

  /// X⁻¹ = plx(Eᵀ, −E r).
  Transform inverse() const { return Transform{E.transpose(), Vec3<S>(-(E * r))}; }
  /// Composition: (X_BC * X_AB) maps A to C, i.e. the right operand applies first.
  Transform operator*(const Transform& rhs) const {
    return Transform{Mat3<S>(E * rhs.E), Vec3<S>(rhs.r + rhs.E.transpose() * r)};
  }
  Mat6<S> motion_matrix() const {
    Mat6<S> x = Mat6<S>::Zero();
    x.template topLeftCorner<3, 3>() = E;
    x.template bottomRightCorner<3, 3>() = E;
    x.template bottomLeftCorner<3, 3>() = -E * skew<S>(r);
    return x;
  }
  Mat6<S> force_matrix() const {
    Mat6<S> x = Mat6<S>::Zero();
    x.template topLeftCorner<3, 3>() = E;
    x.template bottomRightCorner<3, 3>() = E;
    x.template topRightCorner<3, 3>() = -E * skew<S>(r);
    return x;
  }
  /// The same transform in another scalar type.
  template <class T>
  Transform<T> cast() const {
    return Transform<T>{E.template cast<T>(), r.template cast<T>()};
  }
};

namespace detail {
/// r̂ M: every column of M crossed with r on the left.
template <class S>
Mat3<S> cross_columns(const Vec3<S>& r, const Mat3<S>& M) {
  Mat3<S> out;
  for (int j = 0; j < 3; ++j) out.col(j) = cross(r, Vec3<S>(M.col(j)));
  return out;
}
/// Eᵀ M E for 3×3 matrices, as two small products Eigen unrolls.
template <class S>
Mat3<S> rotate_block(const Mat3<S>& E, const Mat3<S>& M) {
  Mat3<S> ME;
  ME.noalias() = M.lazyProduct(E);
  Mat3<S> out;
  out.noalias() = E.transpose().lazyProduct(ME);
  return out;
}
/// Eᵀ M E for E a rotation about coordinate axis k: with (a, b) the next two axes in cyclic
/// order, c = E_aa = E_bb and s = E_ab = −E_ba, only rows and columns a, b mix.
template <int k, class S>
Mat3<S> rotate_block_about_axis(const Mat3<S>& E, const Mat3<S>& M) {
  constexpr int a = (k + 1) % 3, b = (k + 2) % 3;
  const S c = E(a, a), s = E(a, b);
  Mat3<S> N;  // N = Eᵀ M
  for (int j = 0; j < 3; ++j) {
    N(k, j) = M(k, j);
    N(a, j) = c * M(a, j) - s * M(b, j);
    N(b, j) = s * M(a, j) + c * M(b, j);
  }
  Mat3<S> out;  // out = N E
  for (int i = 0; i < 3; ++i) {
    out(i, k) = N(i, k);
    out(i, a) = c * N(i, a) - s * N(i, b);
    out(i, b) = s * N(i, a) + c * N(i, b);
  }
  return out;
}
template <class S>
Mat3<S> rotate_block(const Mat3<S>& E, const Mat3<S>& M, RotationStructure structure) {
  switch (structure) {
    case RotationStructure::identity: return M;
    case RotationStructure::about_x: return rotate_block_about_axis<0, S>(E, M);
    case RotationStructure::about_y: return rotate_block_about_axis<1, S>(E, M);
    case RotationStructure::about_z: return rotate_block_about_axis<2, S>(E, M);
    case RotationStructure::general: break;
  }
  return rotate_block<S>(E, M);
}
}  // namespace detail

template <class S>
Mat6<S> Transform<S>::inverse_apply_inertia(const Mat6<S>& I, RotationStructure structure) const {
  // Xᵀ I X with X = diag(E, E) T, T = [1 0; −r̂ 1]: rotate the blocks of I = [A B; Bᵀ C], then
  // shift: Tᵀ [A B; Bᵀ C] T = [A − B r̂ + r̂ Bᵀ − r̂ C r̂, B + r̂ C; (B + r̂ C)ᵀ, C].
  const Mat3<S> A = detail::rotate_block<S>(E, I.template topLeftCorner<3, 3>(), structure);
  const Mat3<S> B = detail::rotate_block<S>(E, I.template topRightCorner<3, 3>(), structure);
  const Mat3<S> C = detail::rotate_block<S>(E, I.template bottomRightCorner<3, 3>(), structure);
  // TL = A + r̂ Bᵀ − (B + r̂ C) r̂: every product with r̂ is a cross product of a row or column.
  const Mat3<S> top_right = B + detail::cross_columns<S>(r, C);
  Mat6<S> out;
  for (int i = 0; i < 3; ++i) {
    const Vec3<S> k = cross(r, Vec3<S>(B.row(i).transpose()));  // column i of r̂ Bᵀ
    for (int j = 0; j < 3; ++j) out(j, i) = A(j, i) + k[j];
  }
  for (int i = 0; i < 3; ++i) {
    const Vec3<S> y = cross(r, Vec3<S>(top_right.row(i).transpose()));  // −(row i of top_right r̂)
    for (int j = 0; j < 3; ++j) out(i, j) += y[j];
  }
  out.template topRightCorner<3, 3>() = top_right;
  out.template bottomLeftCorner<3, 3>() = top_right.transpose();
  out.template bottomRightCorner<3, 3>() = C;
  return out;
}

template <class S>
Transform<S> rotation_x(const S& angle) {
  using std::cos;
  using std::sin;
  const S c = cos(angle), s = sin(angle);
  Transform<S> x;
  // E is the coordinate transform into the rotated frame: the transpose of the rotation matrix.
  x.E << S(1), S(0), S(0), S(0), c, s, S(0), -s, c;
  return x;
}
template <class S>
Transform<S> rotation_y(const S& angle) {
  using std::cos;
  using std::sin;
  const S c = cos(angle), s = sin(angle);
  Transform<S> x;
  x.E << c, S(0), -s, S(0), S(1), S(0), s, S(0), c;
  return x;
}
template <class S>
Transform<S> rotation_z(const S& angle) {
  using std::cos;
  using std::sin;
  const S c = cos(angle), s = sin(angle);
  Transform<S> x;
  x.E << c, s, S(0), -s, c, S(0), S(0), S(0), S(1);
  return x;
}
/// Frame B is frame A moved by the rotation R (B's axes are R's columns in A coordinates).
template <class S>
Transform<S> rotation(const Mat3<S>& R) {
  return Transform<S>{R.transpose(), Vec3<S>::Zero()};
}
/// Frame B is frame A translated by r (A coordinates), axes parallel.
template <class S>
Transform<S> translation(const Vec3<S>& r) {
  return Transform<S>{Mat3<S>::Identity(), r};
}
inline Transform<double> rotation_x(double a) { return rotation_x<double>(a); }
inline Transform<double> rotation_y(double a) { return rotation_y<double>(a); }
inline Transform<double> rotation_z(double a) { return rotation_z<double>(a); }
inline Transform<double> translation(const Eigen::Vector3d& r) { return translation<double>(r); }

/// Rigid-body inertia: mass (kg), centre of mass (m, body frame) and the 3×3 rotational inertia
/// about the centre of mass (kg·m², body axes). matrix() is the 6×6 spatial inertia about the
/// body frame origin, seed 000 eq. 3:
///   I = [Ī + m ĉ ĉᵀ, m ĉ; m ĉᵀ, m 1].
struct Inertia {
  double mass = 0.0;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia_about_com = Eigen::Matrix3d::Zero();

  Eigen::Matrix<double, 6, 6> matrix() const;
};

}  // namespace gait::spatial
