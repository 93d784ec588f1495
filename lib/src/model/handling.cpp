#include "wingman/handling.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

namespace wingman {
namespace {

Mode MakeMode(const std::string& name, std::complex<double> l, const std::string& dominant) {
  Mode m;
  m.name = name;
  m.eigenvalue = l;
  m.dominant_state = dominant;
  m.natural_frequency_rps = std::abs(l);
  m.oscillatory = std::abs(l.imag()) > 1e-9;
  if (m.natural_frequency_rps > 1e-9) m.damping = -l.real() / m.natural_frequency_rps;
  if (l.real() < 0) {
    m.time_constant_s = -1.0 / l.real();
  } else if (l.real() > 0) {
    m.time_constant_s = math::Log(2.0) / l.real();  // time to double
  }
  return m;
}

struct Modal {
  Eigen::VectorXcd values;
  Eigen::MatrixXd participation;  ///< |left_i(k) * right_i(k)|, column i per eigenvalue
};

Modal Decompose(const Eigen::MatrixXd& a) {
  Eigen::EigenSolver<Eigen::MatrixXd> es(a);
  const Eigen::MatrixXcd right = es.eigenvectors();
  const Eigen::MatrixXcd left = right.inverse();  // rows are left eigenvectors
  Modal m;
  m.values = es.eigenvalues();
  m.participation.resize(a.rows(), a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    double total = 0;
    for (Eigen::Index k = 0; k < a.rows(); ++k) {
      m.participation(k, i) = std::abs(left(i, k) * right(k, i));
      total += m.participation(k, i);
    }
    if (total > 0) m.participation.col(i) /= total;
  }
  return m;
}

/// Picks, among unused eigenvalues with Im >= 0, the one with the largest participation in
/// `states`, preferring oscillatory (kOscillatory) or real (kReal) roots when there are any;
/// marks it used. Returns -1 when none is left.
enum class Prefer { kAny, kOscillatory, kReal };
int Pick(const Modal& m, const std::vector<int>& states, std::set<int>* used, Prefer prefer) {
  auto best_of = [&](bool filter) {
    int best = -1;
    double best_p = -1;
    for (Eigen::Index i = 0; i < m.values.size(); ++i) {
      if (used->count(static_cast<int>(i)) || m.values[i].imag() < -1e-12) continue;
      const bool osc = std::abs(m.values[i].imag()) > 1e-6;
      if (filter && prefer == Prefer::kOscillatory && !osc) continue;
      if (filter && prefer == Prefer::kReal && osc) continue;
      double p = 0;
      for (int s : states) {  // the open loop has no integrator states: skip those
        if (s < m.participation.rows()) p += m.participation(s, i);
      }
      if (p > best_p) {
        best_p = p;
        best = static_cast<int>(i);
      }
    }
    return best;
  };
  int best = prefer == Prefer::kAny ? -1 : best_of(true);
  if (best < 0) best = best_of(false);
  if (best >= 0) used->insert(best);
  return best;
}

std::string Dominant(const Modal& m, int i, const std::vector<std::string>& names) {
  Eigen::Index k;
  m.participation.col(i).maxCoeff(&k);
  return names[k];
}

std::string Fmt(double v) {
  std::ostringstream o;
  o.precision(3);
  o << v;
  return o.str();
}

const std::vector<std::string> kLonNames = {"V", "alpha", "q", "theta", "int_theta", "int_V"};
const std::vector<std::string> kLatNames = {"beta", "p", "r", "phi", "psi", "int_beta", "int_phi"};

/// The closed-loop longitudinal matrix: [V, alpha, q, theta, int(theta), int(V)].
Eigen::MatrixXd ClosedLongitudinal(const AirframeParams& p, const InnerLoopGains& g) {
  Eigen::MatrixXd cl = Eigen::MatrixXd::Zero(6, 6);
  cl.topLeftCorner(4, 4) = p.a_lon;
  const Eigen::Vector4d be = p.b_lon.col(0), bt = p.b_lon.col(1);
  const Eigen::RowVector4d ke = g.k_elevator;
  const Eigen::RowVector2d kt = g.k_throttle;
  for (int r = 0; r < 4; ++r) {
    cl(r, 1) -= be[r] * ke[0];
    cl(r, 2) -= be[r] * ke[1];
    cl(r, 3) -= be[r] * ke[2];
    cl(r, 4) -= be[r] * ke[3];
    cl(r, 0) -= bt[r] * kt[0];
    cl(r, 5) -= bt[r] * kt[1];
  }
  cl(4, 3) = 1.0;
  cl(5, 0) = 1.0;
  return cl;
}

/// The closed-loop lateral matrix: [beta, p, r, phi, psi, int(beta), int(phi)].
Eigen::MatrixXd ClosedLateral(const AirframeParams& p, const InnerLoopGains& g) {
  Eigen::MatrixXd ll = Eigen::MatrixXd::Zero(7, 7);
  ll.topLeftCorner(5, 5) = p.a_lat;
  const int z_to_x[6] = {0, 1, 2, 3, 5, 6};  // LQR state index -> closed-loop state index
  for (int r = 0; r < 5; ++r) {
    for (int j = 0; j < 6; ++j) {
      ll(r, z_to_x[j]) -= p.b_lat(r, 0) * g.k_lateral(0, j) + p.b_lat(r, 1) * g.k_lateral(1, j);
    }
  }
  ll(5, 0) = 1.0;
  ll(6, 3) = 1.0;
  return ll;
}

/// The modes of a longitudinal and a lateral decomposition, by name, then the others.
void NameModes(const Modal& lon, const Modal& lat, std::vector<Mode>* modes) {
  std::set<int> ul, ua;
  auto add = [&](const Modal& m, int i, const std::string& name,
                 const std::vector<std::string>& names) {
    if (i >= 0) modes->push_back(MakeMode(name, m.values[i], Dominant(m, i, names)));
  };
  // Heading (psi) is a pure integrator: named first so that it is never taken for spiral.
  add(lat, Pick(lat, {4}, &ua, Prefer::kReal), "heading", kLatNames);
  add(lon, Pick(lon, {1, 2, 3}, &ul, Prefer::kOscillatory), "short_period", kLonNames);
  add(lon, Pick(lon, {0}, &ul, Prefer::kAny), "phugoid", kLonNames);
  add(lat, Pick(lat, {0, 2}, &ua, Prefer::kOscillatory), "dutch_roll", kLatNames);
  add(lat, Pick(lat, {1}, &ua, Prefer::kReal), "roll", kLatNames);
  add(lat, Pick(lat, {3, 6}, &ua, Prefer::kReal), "spiral", kLatNames);
  for (Eigen::Index i = 0; i < lon.values.size(); ++i) {
    if (!ul.count(static_cast<int>(i)) && lon.values[i].imag() >= 0) {
      add(lon, static_cast<int>(i), "other", kLonNames);
    }
  }
  for (Eigen::Index i = 0; i < lat.values.size(); ++i) {
    if (!ua.count(static_cast<int>(i)) && lat.values[i].imag() >= 0) {
      add(lat, static_cast<int>(i), "other", kLatNames);
    }
  }
}

/// MIL-F-8785C Level 1, Category A (3.2.2.1.1-2, 3.2.1.2, 3.3.1.1-3), on out->closed_modes.
void CheckLevel1(const AirframeParams& p, AircraftClass cls, ModalAnalysis* analysis) {
  ModalAnalysis& out = *analysis;
  out.n_per_alpha = -p.trim.speed_mps * p.a_lon(1, 1) / kG0;
  const bool small = cls == AircraftClass::kI || cls == AircraftClass::kIV;
  auto find = [&](const std::string& name) -> const Mode* {
    for (const Mode& m : out.closed_modes) {
      if (m.name == name) return &m;
    }
    return nullptr;
  };
  auto check = [&](const std::string& mode, const std::string& q, double v, double lo, double hi) {
    std::string lim = lo > -1e300 && hi < 1e300 ? "[" + Fmt(lo) + ", " + Fmt(hi) + "]"
                      : lo > -1e300             ? ">= " + Fmt(lo)
                                                : "<= " + Fmt(hi);
    out.checks.push_back({mode, q, v, lim, v >= lo && v <= hi});
  };
  constexpr double kNone = std::numeric_limits<double>::infinity();
  if (const Mode* sp = find("short_period")) {
    const double zeta = sp->oscillatory ? sp->damping : 1.0;
    const double wn = sp->natural_frequency_rps;
    check("short_period", "damping", zeta, 0.35, 1.30);
    check("short_period", "natural_frequency_rps", wn, 1.0, kNone);
    check("short_period", "cap_per_g_s2", wn * wn / out.n_per_alpha, 0.28, 3.6);
  }
  if (const Mode* ph = find("phugoid")) {
    check("phugoid", "damping",
          ph->oscillatory ? ph->damping : (ph->eigenvalue.real() < 0 ? 1 : -1), 0.04, kNone);
  }
  if (const Mode* dr = find("dutch_roll")) {
    const double zeta = dr->oscillatory ? dr->damping : 1.0;
    check("dutch_roll", "damping", zeta, 0.19, kNone);
    check("dutch_roll", "damping_x_frequency_rps", zeta * dr->natural_frequency_rps, 0.35, kNone);
    check("dutch_roll", "natural_frequency_rps", dr->natural_frequency_rps, small ? 1.0 : 0.4,
          kNone);
  }
  if (const Mode* r = find("roll")) {
    // An oscillatory roll-spiral pair is judged by the time constant of its envelope.
    check("roll", "time_constant_s",
          r->eigenvalue.real() < 0 ? r->time_constant_s : std::numeric_limits<double>::infinity(),
          -kNone, small ? 1.0 : 1.4);
  }
  if (const Mode* s = find("spiral")) {
    // A stable spiral passes; an unstable one must take at least this long to double.
    const double t2 =
        s->eigenvalue.real() > 0 ? s->time_constant_s : std::numeric_limits<double>::infinity();
    check("spiral", "time_to_double_s", t2, small ? 12.0 : 20.0, kNone);
  }
  out.level1 = !out.checks.empty();
  for (const LevelCheck& c : out.checks) out.level1 = out.level1 && c.pass;
}

}  // namespace

ModalAnalysis AnalyseModes(const AirframeParams& p, const InnerLoopGains& g, AircraftClass cls) {
  ModalAnalysis out;
  out.closed_lon_a = ClosedLongitudinal(p, g);
  out.closed_lat_a = ClosedLateral(p, g);
  const Modal olon = Decompose(p.a_lon), olat = Decompose(p.a_lat);
  const Modal clon = Decompose(out.closed_lon_a), clat = Decompose(out.closed_lat_a);
  out.open_lon = olon.values;
  out.open_lat = olat.values;
  out.closed_lon = clon.values;
  out.closed_lat = clat.values;
  NameModes(olon, olat, &out.open_modes);
  NameModes(clon, clat, &out.closed_modes);
  CheckLevel1(p, cls, &out);
  return out;
}

}  // namespace wingman
