// Explicit instantiation for double keeps the compile time of every user of bezier.hpp down;
// other scalars (AutoDiffScalar) are instantiated where they are used.
#include "gait/control/bezier.hpp"

namespace gait::control {
template class Bezier<double>;
template class CorrectionPolynomial<double>;
}  // namespace gait::control
