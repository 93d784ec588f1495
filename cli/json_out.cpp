#include "json_out.h"

#include "record_json.h"

#include <cmath>
#include <iomanip>

namespace wingman::cli {

nlohmann::json JsonNumber(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

namespace {

std::string Label(int i) { return AircraftLabel(i); }

nlohmann::json Number(double v) { return JsonNumber(v); }

nlohmann::json Matrix(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json Eigenvalues(const Eigen::VectorXcd& v) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back({v[i].real(), v[i].imag()});
  return out;
}

nlohmann::json ModeJson(const Mode& m) {
  return {{"name", m.name},
          {"eigenvalue", {m.eigenvalue.real(), m.eigenvalue.imag()}},
          {"natural_frequency_rps", m.natural_frequency_rps},
          {"damping", m.damping},
          {"oscillatory", m.oscillatory},
          {m.eigenvalue.real() > 0 ? "time_to_double_s" : "time_constant_s", m.time_constant_s},
          {"dominant_state", m.dominant_state}};
}

const char* ClassName(AircraftClass c) {
  switch (c) {
    case AircraftClass::kI:
      return "I";
    case AircraftClass::kII:
      return "II";
    case AircraftClass::kIII:
      return "III";
    case AircraftClass::kIV:
      return "IV";
  }
  return "?";
}

}  // namespace

nlohmann::json ToJson(const ScenarioSpec& s, const RunResult& r) {
  const Metrics& m = r.metrics;
  nlohmann::json pairs = nlohmann::json::array();
  for (const PairSeparation& p : m.pairs) {
    pairs.push_back(
        {{"a", Label(p.a)}, {"b", Label(p.b)}, {"min_m", Number(p.min_m)}, {"time_s", p.time_s}});
  }
  nlohmann::json forms = nlohmann::json::array();
  for (const FormationReach& f : m.formations) {
    forms.push_back({{"shape", f.shape},
                     {"commanded_s", f.commanded_s},
                     {"reached_after_s", f.reached_after_s ? nlohmann::json(*f.reached_after_s)
                                                           : nlohmann::json(nullptr)}});
    if (!f.assignment.empty()) {  // apf.slot_assignment: follower -> slot index (0-based)
      nlohmann::json slots = nlohmann::json::object();
      for (std::size_t k = 0; k < f.assignment.size(); ++k) {
        slots[Label(static_cast<int>(k) + 1)] = f.assignment[k];
      }
      forms.back()["assignment"] = slots;
    }
  }
  nlohmann::json rms = nlohmann::json::object(), sat = nlohmann::json::object();
  for (std::size_t i = 0; i < m.rms_formation_error_per_follower_m.size(); ++i) {
    rms[Label(static_cast<int>(i) + 1)] = Number(m.rms_formation_error_per_follower_m[i]);
  }
  for (std::size_t i = 0; i < m.saturation_fraction_per_aircraft.size(); ++i) {
    sat[Label(static_cast<int>(i))] = m.saturation_fraction_per_aircraft[i];
  }
  auto clearances = [](const std::vector<ObjectClearance>& v) {
    nlohmann::json out = nlohmann::json::array();
    for (const ObjectClearance& c : v) {
      out.push_back(
          {{"min_m", Number(c.min_m)}, {"aircraft", Label(c.aircraft)}, {"time_s", c.time_s}});
    }
    return out;
  };
  const bool inside = std::isfinite(m.no_fly_deepest.min_m);
  nlohmann::json events = nlohmann::json::array(), all_clearances = nlohmann::json::array();
  for (const Event& e : m.events) {
    events.push_back(RowJson<mc::EventRow>(mc::EventRowOf(s.world, m, e), mc::kEventColumns));
  }
  nlohmann::json exposure = nlohmann::json::array();
  for (const Exposure& e : m.exposure) {
    exposure.push_back(RowJson<mc::ExposureRow>(mc::ExposureRowOf(e), mc::kExposureColumns));
  }
  for (const AircraftClearance& c : m.clearances) {
    all_clearances.push_back({{"aircraft", Label(c.aircraft)},
                              {"object", ObjectName(s.world, c.zone, c.object)},
                              {"kind", c.zone ? "zone" : "obstacle"},
                              {"min_m", Number(c.min_m)},
                              {"time_s", c.time_s},
                              {"inside_s", c.inside_s}});
  }
  return {{"scenario", s.name},
          {"formation_law", s.law == FormationLaw::kPid ? "pid" : "apf"},
          {"guidance", s.law == FormationLaw::kPid                 ? "pid"
                       : s.apf.solver == GradientSolver::kStencil  ? "stencil"
                       : s.apf.solver == GradientSolver::kFullGrid ? "full_grid"
                                                                   : "analytic"},
          {"status", RunStatusName(r.status)},
          {"message", r.message},
          {"end_time_s", r.end_time_s},
          {"steps", r.steps},
          {"metrics",
           {{"min_separation",
             {{"a", Label(m.min_separation.a)},
              {"b", Label(m.min_separation.b)},
              {"min_m", Number(m.min_separation.min_m)},
              {"time_s", m.min_separation.time_s}}},
            {"collision_distance_m", s.metrics.collision_distance_m},
            {"collisions", m.collisions},
            {"pairs", pairs},
            {"formation_tolerance_m", s.metrics.formation_tolerance_m},
            {"formation_hold_s", s.metrics.formation_hold_s},
            {"formations", forms},
            {"rms_formation_error_m", Number(m.rms_formation_error_m)},
            {"rms_formation_error_per_follower_m", rms},
            {"peak_bank_deg", ToDeg(m.peak_bank_rad)},
            {"peak_bank_aircraft", Label(m.peak_bank_aircraft)},
            {"peak_bank_time_s", m.peak_bank_time_s},
            {"peak_load_factor", m.peak_load_factor},
            {"peak_load_factor_aircraft", Label(m.peak_load_factor_aircraft)},
            {"peak_load_factor_time_s", m.peak_load_factor_time_s},
            {"saturation_fraction", m.saturation_fraction},
            {"saturation_fraction_per_aircraft", sat},
            {"obstacle_clearance", clearances(m.obstacle_clearance)},
            {"obstacle_collisions", m.obstacle_collisions},
            {"no_fly_clearance", clearances(m.no_fly_clearance)},
            {"no_fly_time_inside_s", m.no_fly_time_inside_s},
            {"no_fly_max_depth_m", inside ? -m.no_fly_deepest.min_m : 0.0},
            {"no_fly_max_depth_aircraft",
             inside ? nlohmann::json(Label(m.no_fly_deepest.aircraft)) : nlohmann::json(nullptr)},
            {"no_fly_max_depth_time_s",
             inside ? nlohmann::json(m.no_fly_deepest.time_s) : nlohmann::json(nullptr)},
            {"events", events},
            {"clearances", all_clearances},
            {"exposure", exposure}}}};
}

void PrintText(std::ostream& out, const ScenarioSpec& s, const RunResult& r, double wall_s) {
  const Metrics& m = r.metrics;
  out << std::fixed << std::setprecision(2);
  out << "scenario " << s.name << " ("
      << (s.law == FormationLaw::kPid                 ? "PID formation law"
          : s.apf.solver == GradientSolver::kStencil  ? "APF, stencil grid"
          : s.apf.solver == GradientSolver::kFullGrid ? "APF, full grid"
                                                      : "APF, analytic gradient")
      << "): " << RunStatusName(r.status) << ", " << r.end_time_s << " s simulated (" << r.steps
      << " steps of " << s.dt_s << " s) in " << std::setprecision(3) << wall_s << " s wall\n"
      << std::setprecision(2);
  if (!r.message.empty()) out << "  " << r.message << "\n";
  out << "min separation  " << m.min_separation.min_m << " m, " << Label(m.min_separation.a) << "-"
      << Label(m.min_separation.b) << " at t = " << m.min_separation.time_s << " s; "
      << m.collisions << " pair(s) closer than " << s.metrics.collision_distance_m << " m\n";
  out << "formations      (all followers within " << s.metrics.formation_tolerance_m
      << " m of their slots for " << s.metrics.formation_hold_s << " s)\n";
  for (const FormationReach& f : m.formations) {
    out << "  " << std::left << std::setw(14) << f.shape << std::right << " commanded at "
        << std::setw(7) << f.commanded_s << " s: ";
    if (f.reached_after_s) {
      out << "reached after " << *f.reached_after_s << " s";
    } else {
      out << "not reached";
    }
    if (!f.assignment.empty()) {
      out << "; slots";
      for (std::size_t k = 0; k < f.assignment.size(); ++k) {
        out << " " << Label(static_cast<int>(k) + 1) << ":" << f.assignment[k];
      }
    }
    out << "\n";
  }
  out << "rms slot error  " << m.rms_formation_error_m << " m (";
  for (std::size_t i = 0; i < m.rms_formation_error_per_follower_m.size(); ++i) {
    out << (i ? ", " : "") << Label(static_cast<int>(i) + 1) << " "
        << m.rms_formation_error_per_follower_m[i];
  }
  out << ")\n";
  out << "peak bank       " << ToDeg(m.peak_bank_rad) << " deg (" << Label(m.peak_bank_aircraft)
      << ", t = " << m.peak_bank_time_s << " s); peak load factor " << m.peak_load_factor << " g ("
      << Label(m.peak_load_factor_aircraft) << ", t = " << m.peak_load_factor_time_s << " s)\n";
  out << "saturation      " << 100.0 * m.saturation_fraction
      << " % of steps with an actuator at its limit\n";
  for (std::size_t i = 0; i < m.obstacle_clearance.size(); ++i) {
    const ObjectClearance& c = m.obstacle_clearance[i];
    out << "obstacle " << i << "      clearance " << c.min_m << " m (" << Label(c.aircraft)
        << ", t = " << c.time_s << " s)\n";
  }
  if (!m.obstacle_clearance.empty()) {
    out << "                " << m.obstacle_collisions << " aircraft-obstacle contact(s)\n";
  }
  for (std::size_t i = 0; i < m.no_fly_clearance.size(); ++i) {
    const ObjectClearance& c = m.no_fly_clearance[i];
    out << "no-fly zone " << i << "   clearance " << c.min_m << " m (" << Label(c.aircraft)
        << ", t = " << c.time_s << " s)\n";
  }
  if (!m.no_fly_clearance.empty()) {
    out << "                " << m.no_fly_time_inside_s << " s with an aircraft inside";
    if (std::isfinite(m.no_fly_deepest.min_m)) {
      out << ", deepest " << -m.no_fly_deepest.min_m << " m (" << Label(m.no_fly_deepest.aircraft)
          << ", t = " << m.no_fly_deepest.time_s << " s)";
    }
    out << "\n";
  }
  for (const AircraftClearance& c : m.clearances) {
    if (c.aircraft != 0) continue;  // the leader's own, apart from the followers' above
    out << "leader          " << (c.zone ? "zone " : "obstacle ")
        << ObjectName(s.world, c.zone, c.object) << " clearance " << c.min_m
        << " m (t = " << c.time_s << " s), " << c.inside_s << " s inside\n";
  }
  out << "events          " << m.events.size();
  for (const Event& e : m.events) {
    out << "\n                " << EventKindName(e.kind) << " " << Label(e.a)
        << (e.b >= 0 ? "-" + Label(e.b) : std::string()) << " at t = " << e.start_s << " s for "
        << e.duration_s << " s, worst " << e.worst << ", " << PhaseName(e.phase)
        << (e.at_start.leader_inside ? ", leader inside" : "")
        << (e.at_start.slot_inside ? ", slot inside" : "")
        << (e.at_start.link_dropped ? ", link dropped" : "")
        << (e.at_start.saturated ? ", saturated" : "");
  }
  out << "\npairs           ";
  for (std::size_t i = 0; i < m.pairs.size(); ++i) {
    const PairSeparation& p = m.pairs[i];
    out << (i ? (i % 5 == 0 ? "\n                " : "  ") : "") << Label(p.a) << "-" << Label(p.b)
        << " " << p.min_m;
  }
  out << " (m)\n";
}

nlohmann::json ToJson(const AirframeParams& p, const InnerLoopGains& g, const ModalAnalysis& a,
                      AircraftClass cls) {
  nlohmann::json designs = nlohmann::json::array();
  for (const LqrDesign* d : {&g.elevator, &g.throttle, &g.lateral}) {
    designs.push_back({{"name", d->name},
                       {"states", d->states},
                       {"A", Matrix(d->a)},
                       {"B", Matrix(d->b)},
                       {"Q", Matrix(d->q)},
                       {"R", Matrix(d->r)},
                       {"K", Matrix(d->k)}});
  }
  nlohmann::json open = nlohmann::json::array(), closed = nlohmann::json::array(),
                 checks = nlohmann::json::array();
  for (const Mode& m : a.open_modes) open.push_back(ModeJson(m));
  for (const Mode& m : a.closed_modes) closed.push_back(ModeJson(m));
  for (const LevelCheck& c : a.checks) {
    checks.push_back({{"mode", c.mode},
                      {"quantity", c.quantity},
                      {"value", Number(c.value)},  // null: unbounded (a stable spiral)
                      {"level1_limit", c.limit},
                      {"pass", c.pass}});
  }
  return {{"source", p.source},
          {"trim",
           {{"speed_mps", p.trim.speed_mps},
            {"altitude_m", p.trim.altitude_m},
            {"alpha_deg", ToDeg(p.trim.alpha_rad)},
            {"theta_deg", ToDeg(p.trim.theta_rad)},
            {"elevator_deg", ToDeg(p.trim.elevator_rad)},
            {"thrust_kgf", p.trim.thrust_kgf},
            {"throttle", p.throttle_trim}}},
          {"longitudinal",
           {{"states", "V,alpha,q,theta"},
            {"inputs", "elevator,throttle"},
            {"A", Matrix(p.a_lon)},
            {"B", Matrix(p.b_lon)},
            {"open_loop_eigenvalues", Eigenvalues(a.open_lon)},
            {"closed_loop_states", "V,alpha,q,theta,int_theta,int_V"},
            {"closed_loop_A", Matrix(a.closed_lon_a)},
            {"closed_loop_eigenvalues", Eigenvalues(a.closed_lon)}}},
          {"lateral",
           {{"states", "beta,p,r,phi,psi"},
            {"inputs", "aileron,rudder"},
            {"A", Matrix(p.a_lat)},
            {"B", Matrix(p.b_lat)},
            {"open_loop_eigenvalues", Eigenvalues(a.open_lat)},
            {"closed_loop_states", "beta,p,r,phi,psi,int_beta,int_phi"},
            {"closed_loop_A", Matrix(a.closed_lat_a)},
            {"closed_loop_eigenvalues", Eigenvalues(a.closed_lat)}}},
          {"lqr", designs},
          {"open_loop_modes", open},
          {"closed_loop_modes", closed},
          {"mil_f_8785c",
           {{"class", ClassName(cls)},
            {"category", "A"},
            {"level", 1},
            {"n_per_alpha_g_per_rad", a.n_per_alpha},
            {"checks", checks},
            {"all_level1", a.level1}}}};
}

void PrintText(std::ostream& out, const AirframeParams& p, const InnerLoopGains& g,
               const ModalAnalysis& a, AircraftClass cls) {
  out << "airframe: " << p.source << "\n";
  out << std::fixed << std::setprecision(3);
  auto modes = [&](const char* title, const std::vector<Mode>& ms) {
    out << title << "\n";
    for (const Mode& m : ms) {
      out << "  " << std::left << std::setw(13) << m.name << std::right
          << " lambda = " << std::setw(8) << m.eigenvalue.real()
          << (m.eigenvalue.imag() >= 0 ? " + " : " - ") << std::abs(m.eigenvalue.imag()) << "i  wn "
          << m.natural_frequency_rps << " rad/s  zeta " << m.damping << "  (" << m.dominant_state
          << ")\n";
    }
  };
  modes("open-loop modes", a.open_modes);
  modes("closed-loop modes (LQR inner loops)", a.closed_modes);
  out << "LQR gains\n";
  for (const LqrDesign* d : {&g.elevator, &g.throttle, &g.lateral}) {
    out << "  " << d->name << " [" << d->states << "]\n";
    for (Eigen::Index i = 0; i < d->k.rows(); ++i) {
      out << "   ";
      for (Eigen::Index j = 0; j < d->k.cols(); ++j) out << " " << std::setw(9) << d->k(i, j);
      out << "\n";
    }
  }
  out << "MIL-F-8785C Level 1, Class " << ClassName(cls) << ", Category A\n";
  for (const LevelCheck& c : a.checks) {
    out << "  " << (c.pass ? "pass" : "FAIL") << "  " << std::left << std::setw(13) << c.mode
        << std::setw(24) << c.quantity << std::right << std::setw(9)
        << (std::isinf(c.value) ? std::string("stable") : std::to_string(c.value).substr(0, 7))
        << "  limit " << c.limit << "\n";
  }
  out << (a.level1 ? "all Level 1 limits met\n" : "some Level 1 limits NOT met\n");
}

}  // namespace wingman::cli
