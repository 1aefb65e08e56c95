// The C99 header export: constant tables and a Bernstein evaluator for embedded controllers.
#include <cctype>
#include <charconv>
#include <cmath>
#include <map>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/io/export.hpp"

namespace gait::io {

namespace {

/// Letters, digits and '_' kept, everything else '_'; a leading digit gets a '_' in front.
std::string c_identifier(const std::string& name, bool upper) {
  std::string id;
  for (unsigned char c : name) {
    const bool keep = std::isalnum(c) || c == '_';
    const char kept = upper ? static_cast<char>(std::toupper(c)) : static_cast<char>(std::tolower(c));
    id += keep && c < 128 ? kept : '_';
  }
  if (id.empty() || std::isdigit(static_cast<unsigned char>(id.front()))) id = "_" + id;
  return id;
}

/// Text inside a C comment: no "*/", ASCII only.
std::string comment_text(const std::string& text) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c == '*' && i + 1 < text.size() && text[i + 1] == '/') {
      out += "* ";
      continue;
    }
    out += (c >= 32 && c < 127) ? static_cast<char>(c) : (c == '\n' ? ' ' : '?');
  }
  return out;
}

/// C string literal for a name.
std::string c_string(const std::string& text) {
  std::string out = "\"";
  for (unsigned char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    if (c >= 32 && c < 127) {
      out += static_cast<char>(c);
    } else {
      char octal[8];
      std::snprintf(octal, sizeof octal, "\\%03o", c);
      out += octal;
    }
  }
  return out + "\"";
}

class HeaderWriter {
 public:
  std::ostringstream out;

  /// Registers an identifier; two names mapping to one identifier are a DataError.
  const std::string& claim(const std::string& identifier, const std::string& what) {
    const auto [it, inserted] = claimed_.emplace(identifier, what);
    if (!inserted)
      throw DataError("C header export: " + what + " and " + it->second + " both become the C name '" + identifier +
                      "'; rename one of them");
    return it->first;
  }

  std::string literal(double value, const std::string& what) const {
    if (!std::isfinite(value)) throw DataError("C header export: " + what + " is not finite");
    char buffer[64];
    const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
    std::string text(buffer, result.ptr);
    if (text.find_first_of(".en") == std::string::npos) text += ".0";
    return text;
  }

  void define(const std::string& name, long long value, const std::string& what, const std::string& note = "") {
    out << "#define " << claim(name, what) << " " << value;
    if (!note.empty()) out << " /* " << comment_text(note) << " */";
    out << "\n";
  }

  void scalar(const std::string& name, double value, const std::string& what, const std::string& unit) {
    out << "static const double " << claim(name, what) << " = " << literal(value, what) << ";";
    if (!unit.empty()) out << " /* " << comment_text(unit) << " */";
    out << "\n";
  }

  void array(const std::string& name, const std::string& size, const Eigen::VectorXd& values, const std::string& what) {
    out << "static const double " << claim(name, what) << "[" << size << "] = {";
    for (Eigen::Index i = 0; i < values.size(); ++i) out << (i ? ", " : "") << literal(values[i], what);
    out << "};\n";
  }

  void matrix(const std::string& name, const std::string& rows, const std::string& cols, const Eigen::MatrixXd& m,
              const std::string& what) {
    out << "static const double " << claim(name, what) << "[" << rows << "][" << cols << "] = {\n";
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      out << "    {";
      for (Eigen::Index j = 0; j < m.cols(); ++j) out << (j ? ", " : "") << literal(m(i, j), what);
      out << "}" << (i + 1 < m.rows() ? "," : "") << "\n";
    }
    out << "};\n";
  }

  /// #defines GAIT_<PREFIX>_<NAME> i for every name, with its unit as a comment.
  void indices(const std::string& prefix, const std::vector<std::string>& names, const std::vector<std::string>& units,
               const std::string& what) {
    for (std::size_t i = 0; i < names.size(); ++i)
      define(prefix + "_" + c_identifier(names[i], true), static_cast<long long>(i), what + " '" + names[i] + "'",
             i < units.size() ? units[i] : "");
  }

 private:
  std::map<std::string, std::string> claimed_;
};

constexpr const char* kEvaluators = R"(#ifndef GAIT_DOMAIN_T_DEFINED
#define GAIT_DOMAIN_T_DEFINED
/* One domain's virtual constraints, for code that loops over domains. */
typedef struct gait_domain {
    const char *name;
    int num_outputs;
    int degree;                       /* Bezier degree M: M + 1 coefficients per output */
    const double *alpha;              /* row-major [num_outputs][degree + 1] */
    double theta_plus;                /* phase at s = 0 */
    double theta_minus;               /* phase at s = 1 */
    const double *phase_coefficients; /* [GAIT_NUM_COORDINATES] */
    double phase_offset;
} gait_domain_t;

/* s^k by repeated multiplication (no libm needed). */
static inline double gait_power(double x, int k) {
    double p = 1.0;
    while (k-- > 0) p *= x;
    return p;
}

/* Bezier polynomial in Bernstein form: sum_k a[k] C(M,k) s^k (1-s)^(M-k), M = degree. */
static inline double gait_bezier(const double *a, int degree, double s) {
    double value = 0.0, binomial = 1.0;
    int k;
    for (k = 0; k <= degree; ++k) {
        if (k > 0) binomial = binomial * (double)(degree - k + 1) / (double)k;
        value += a[k] * binomial * gait_power(s, k) * gait_power(1.0 - s, degree - k);
    }
    return value;
}

/* d/ds of gait_bezier: M sum_k (a[k+1] - a[k]) C(M-1,k) s^k (1-s)^(M-1-k). */
static inline double gait_bezier_derivative(const double *a, int degree, double s) {
    double value = 0.0, binomial = 1.0;
    int k;
    if (degree < 1) return 0.0;
    for (k = 0; k < degree; ++k) {
        if (k > 0) binomial = binomial * (double)(degree - k) / (double)k;
        value += (a[k + 1] - a[k]) * binomial * gait_power(s, k) * gait_power(1.0 - s, degree - 1 - k);
    }
    return (double)degree * value;
}

/* Phase variable theta = c . q + theta_0, q ordered as the GAIT_COORDINATE_* indices. */
static inline double gait_phase(const gait_domain_t *d, const double *q) {
    double theta = d->phase_offset;
    int j;
    for (j = 0; j < GAIT_NUM_COORDINATES; ++j) theta += d->phase_coefficients[j] * q[j];
    return theta;
}

/* s = (theta - theta_plus) / (theta_minus - theta_plus); not clamped to [0, 1]. */
static inline double gait_normalized_phase(const gait_domain_t *d, double theta) {
    return (theta - d->theta_plus) / (d->theta_minus - d->theta_plus);
}

/* h_d,i(s): the desired value of output i at s. */
static inline double gait_desired_output(const gait_domain_t *d, int output, double s) {
    return gait_bezier(d->alpha + output * (d->degree + 1), d->degree, s);
}
#endif /* GAIT_DOMAIN_T_DEFINED */
)";

}  // namespace

std::string gait_c_header(const GaitTable& table, const CHeaderOptions& options) {
  validate(table, "gait table");
  // C has no zero-length arrays.
  if (table.layout.coordinate_names.empty()) throw DataError("C header export: the gait table has no coordinates");
  for (const auto& domain : table.domains)
    if (domain.output_names.empty())
      throw DataError("C header export: domain '" + domain.name + "' has no outputs");
  HeaderWriter h;
  std::ostringstream& out = h.out;
  std::string stem = c_identifier(options.guard.empty() ? "table" : options.guard, true);
  if (stem.rfind("GAIT_", 0) == 0 && stem.size() > 5) stem = stem.substr(5);  // no GAIT_GAIT_...
  const std::string guard = "GAIT_" + stem + "_H";
  out << "/* Generated by gait " << comment_text(table.identity.toolkit_version)
      << " (gait export --format c-header); do not edit.\n"
      << " * Source: " << comment_text(options.source_label) << "\n"
      << " * Robot: " << comment_text(table.identity.robot_name) << "; problem: "
      << comment_text(table.identity.problem_name) << "; created " << comment_text(table.identity.created) << "\n"
      << " *\n"
      << " * Virtual constraints of each domain: y = H q - h_d(s), with\n"
      << " *   h_d,i(s) = sum_k alpha[i][k] C(M,k) s^k (1-s)^(M-k)      (Bezier degree M),\n"
      << " *   s = (theta - theta_plus) / (theta_minus - theta_plus),\n"
      << " *   theta = sum_j phase_coefficients[j] q[j] + phase_offset,\n"
      << " * q ordered as the GAIT_COORDINATE_* indices. SI units and radians. Arrays are\n"
      << " * row-major: alpha[output][coefficient]. C99; one generated header per translation unit.\n"
      << " */\n"
      << "#ifndef " << h.claim(guard, "include guard") << "\n#define " << guard << "\n\n";

  const Layout& layout = table.layout;
  h.define("GAIT_NUM_COORDINATES", layout.coordinate_count(), "coordinate count");
  h.indices("GAIT_COORDINATE", layout.coordinate_names, layout.coordinate_units, "coordinate");
  h.define("GAIT_NUM_INPUTS", static_cast<long long>(layout.input_names.size()), "input count");
  h.indices("GAIT_INPUT", layout.input_names, layout.input_units, "input");
  h.define("GAIT_NUM_DOMAINS", static_cast<long long>(table.domains.size()), "domain count");
  for (std::size_t d = 0; d < table.domains.size(); ++d)
    h.define("GAIT_DOMAIN_" + c_identifier(table.domains[d].name, true), static_cast<long long>(d),
             "domain '" + table.domains[d].name + "'");

  for (const auto& domain : table.domains) {
    const std::string lower = "gait_" + c_identifier(domain.name, false);
    const std::string upper = "GAIT_" + c_identifier(domain.name, true);
    const std::string what = "domain '" + domain.name + "'";
    out << "\n/* Domain \"" << comment_text(domain.name) << "\": " << domain.output_names.size()
        << " outputs, Bezier degree " << domain.degree() << ", phase in " << comment_text(domain.phase.unit) << " */\n";
    h.define(upper + "_NUM_OUTPUTS", static_cast<long long>(domain.output_names.size()), what + " output count");
    h.define(upper + "_DEGREE", domain.degree(), what + " degree");
    h.indices(upper + "_OUTPUT", domain.output_names, domain.output_units, what + " output");
    h.matrix(lower + "_alpha", upper + "_NUM_OUTPUTS", upper + "_DEGREE + 1", domain.alpha, what + " alpha");
    Eigen::VectorXd range(2);
    range << domain.theta_plus, domain.theta_minus;
    out << "/* {theta_plus, theta_minus} */\n";
    h.array(lower + "_theta_range", "2", range, what + " theta range");
    h.array(lower + "_phase_coefficients", "GAIT_NUM_COORDINATES", domain.phase.coefficients,
            what + " phase coefficients");
    h.scalar(lower + "_phase_offset", domain.phase.offset, what + " phase offset", domain.phase.unit);
    if (domain.subphases.empty()) continue;
    h.define(upper + "_NUM_SUBPHASES", static_cast<long long>(domain.subphases.size()), what + " subphase count");
    Eigen::VectorXd ends(static_cast<Eigen::Index>(domain.subphases.size()));
    for (std::size_t k = 0; k < domain.subphases.size(); ++k) {
      ends[static_cast<Eigen::Index>(k)] = domain.subphases[k].theta_end;
      h.define(upper + "_SUBPHASE_" + c_identifier(domain.subphases[k].name, true), static_cast<long long>(k),
               what + " subphase '" + domain.subphases[k].name + "'");
    }
    out << "/* subphase k is active from theta_range[0] (k = 0) or subphase_theta_end[k-1] to subphase_theta_end[k] */\n";
    h.array(lower + "_subphase_theta_end", upper + "_NUM_SUBPHASES", ends, what + " subphase switch values");
    for (const auto& sub : domain.subphases)
      for (Eigen::Index i = 0; i < sub.parameters.size(); ++i) {
        const std::string& name = sub.parameters.names[static_cast<std::size_t>(i)];
        h.scalar(lower + "_" + c_identifier(sub.name, false) + "_" + c_identifier(name, false), sub.parameters.values[i],
                 what + " subphase '" + sub.name + "' parameter '" + name + "'",
                 sub.parameters.units[static_cast<std::size_t>(i)]);
      }
  }

  if (!table.parameters.empty()) {
    out << "\n/* Parameters */\n";
    for (Eigen::Index i = 0; i < table.parameters.size(); ++i) {
      const std::string& name = table.parameters.names[static_cast<std::size_t>(i)];
      h.scalar("gait_param_" + c_identifier(name, false), table.parameters.values[i], "parameter '" + name + "'",
               table.parameters.units[static_cast<std::size_t>(i)]);
    }
  }
  if (!table.event_parameters.empty()) {
    out << "\n/* Nominal event parameters beta of the outer loop */\n";
    h.define("GAIT_NUM_EVENT_PARAMETERS", table.event_parameters.size(), "event parameter count");
    h.indices("GAIT_EVENT_PARAMETER", table.event_parameters.names, table.event_parameters.units, "event parameter");
    h.array("gait_event_parameters", "GAIT_NUM_EVENT_PARAMETERS", table.event_parameters.values, "event parameters");
  }
  if (!table.limits.empty()) {
    out << "\n/* Limits: gait_limit_lower[i] <= value <= gait_limit_upper[i] */\n";
    h.define("GAIT_NUM_LIMITS", table.limits.size(), "limit count");
    h.indices("GAIT_LIMIT", table.limits.names, table.limits.units, "limit");
    h.array("gait_limit_lower", "GAIT_NUM_LIMITS", table.limits.lower, "lower limits");
    h.array("gait_limit_upper", "GAIT_NUM_LIMITS", table.limits.upper, "upper limits");
  }
  if (table.fixed_point && table.fixed_point->state.size() != 0) {
    const FixedPoint& fp = *table.fixed_point;
    out << "\n/* Fixed point on the Poincare section \"" << comment_text(fp.section) << "\" */\n";
    h.define("GAIT_FIXED_POINT_NUM_STATES", fp.state.size(), "fixed point size");
    h.indices("GAIT_FIXED_POINT", fp.state_names, fp.state_units, "fixed-point state");
    h.array("gait_fixed_point", "GAIT_FIXED_POINT_NUM_STATES", fp.state, "fixed point");
  }
  if (table.lqr && table.lqr->gain.size() != 0) {
    const LqrDesign& lqr = *table.lqr;
    out << "\n/* Outer-loop LQR: beta[k] = K dx[k], dx = deviation from the fixed point on the section;\n"
        << " * rows follow the event parameters, columns the GAIT_LQR_STATE_* indices. */\n";
    h.define("GAIT_HAS_LQR", 1, "LQR flag");
    h.define("GAIT_LQR_NUM_STATES", static_cast<long long>(lqr.state_names.size()), "LQR state count");
    h.define("GAIT_LQR_NUM_PARAMETERS", static_cast<long long>(lqr.parameter_names.size()), "LQR parameter count");
    h.indices("GAIT_LQR_STATE", lqr.state_names, {}, "LQR state");
    h.matrix("gait_lqr_gain", "GAIT_LQR_NUM_PARAMETERS", "GAIT_LQR_NUM_STATES", lqr.gain, "LQR gain");
  }
  if (!table.metrics.empty()) {
    out << "\n/* Summary metrics */\n";
    for (Eigen::Index i = 0; i < table.metrics.size(); ++i) {
      const std::string& name = table.metrics.names[static_cast<std::size_t>(i)];
      h.scalar("gait_metric_" + c_identifier(name, false), table.metrics.values[i], "metric '" + name + "'",
               table.metrics.units[static_cast<std::size_t>(i)]);
    }
  }

  out << "\n" << kEvaluators << "\n";
  out << "static const gait_domain_t " << h.claim("gait_domains", "domain table") << "[GAIT_NUM_DOMAINS] = {\n";
  for (std::size_t d = 0; d < table.domains.size(); ++d) {
    const Domain& domain = table.domains[d];
    const std::string lower = "gait_" + c_identifier(domain.name, false);
    const std::string what = "domain '" + domain.name + "'";
    out << "    {" << c_string(domain.name) << ", " << domain.output_names.size() << ", " << domain.degree() << ", &"
        << lower << "_alpha[0][0], " << h.literal(domain.theta_plus, what + " theta_plus") << ", "
        << h.literal(domain.theta_minus, what + " theta_minus") << ", " << lower << "_phase_coefficients, "
        << h.literal(domain.phase.offset, what + " phase offset") << "}" << (d + 1 < table.domains.size() ? "," : "")
        << "\n";
  }
  out << "};\n\n#endif /* " << guard << " */\n";
  return out.str();
}

}  // namespace gait::io
