#include "wingman/formation.h"

#include <cmath>
#include <limits>

#include "model/plant.h"

namespace wingman {

const std::vector<std::string>& ShapeNames() {
  static const std::vector<std::string> kNames = {
      "wall", "line_astern", "echelon_right", "echelon_left", "vic", "arrow", "box", "diamond"};
  return kNames;
}

bool MakeShape(std::string_view name, int followers, double spacing_m, FormationShape* out) {
  const double s = spacing_m;
  const int n = followers;
  const int right = (n + 1) / 2;  // the first half of the followers flies on the right
  std::vector<Vec3> slots;
  slots.reserve(n);
  for (int i = 0; i < n; ++i) {
    const int k = i + 1;                              // 1-based position along the line
    const int side_rank = i < right ? k : k - right;  // rank within its side
    const double side = i < right ? 1.0 : -1.0;       // +1 right, -1 left
    Vec3 slot = Vec3::Zero();
    if (name == "wall") {
      slot = {0.0, side * side_rank * s, 0.0};
    } else if (name == "line_astern") {
      slot = {-k * s, 0.0, 0.0};
    } else if (name == "echelon_right") {
      slot = {-k * s, k * s, 0.0};
    } else if (name == "echelon_left") {
      slot = {-k * s, -k * s, 0.0};
    } else if (name == "vic") {
      slot = {-side_rank * s, side * side_rank * s, 0.0};
    } else if (name == "arrow") {
      // Tip ahead of the leader, the others in a vic behind it.
      if (i == 0) {
        slot = {1.5 * s, 0.0, 0.0};
      } else {
        const int m = n - 1, r = (m + 1) / 2, j = i - 1;
        const int rank = j < r ? j + 1 : j + 1 - r;
        slot = {-rank * s, (j < r ? 1.0 : -1.0) * rank * s, 0.0};
      }
    } else if (name == "box") {
      // Rows of two behind the leader.
      const int row = i / 2 + 1;
      slot = {-row * s, (i % 2 == 0 ? 0.5 : -0.5) * s, 0.0};
    } else if (name == "diamond") {
      // Right and left wing, a slot behind, then a tail in line astern.
      if (i == 0) {
        slot = {-s, s, 0.0};
      } else if (i == 1) {
        slot = {-s, -s, 0.0};
      } else {
        slot = {-(i)*s, 0.0, 0.0};
      }
    } else {
      return false;
    }
    slots.push_back(slot);
  }
  out->name = std::string(name);
  out->slots = std::move(slots);
  return true;
}

double MinFigureDist(const FormationShape& s) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < s.slots.size(); ++i) {
    best = std::min(best, s.slots[i].norm());  // to the leader
    for (std::size_t j = i + 1; j < s.slots.size(); ++j) {
      best = std::min(best, (s.slots[i] - s.slots[j]).norm());
    }
  }
  return best;
}

Vec3 SlotNed(const LeaderData& leader, const Vec3& slot) {
  const Vec2 ne = RotateToNed(leader.heading_rad, slot.head<2>());
  return {leader.pos_ned_m.x() + ne.x(), leader.pos_ned_m.y() + ne.y(),
          leader.pos_ned_m.z() - slot.z()};
}

FormationErrors PidFormationErrors(const LeaderData& leader, const Vec3& slot,
                                   const Vec3& follower_pos_ned_m, double follower_heading_rad) {
  const Vec3 target = SlotNed(leader, slot);
  const Vec3 d = target - follower_pos_ned_m;
  // eqs 9-10: slot rotated by the leader heading, error resolved in the follower frame.
  const Vec2 fl = RotateToHeading(follower_heading_rad, d.head<2>());
  // eq 8: altitude error = h_L + h_c - h_F.
  return {fl.x(), fl.y(), -d.z()};
}

FormationPidStep UpdatePidFormation(const FormationPidGains& g, const FormationPidMemory& m,
                                    const FormationErrors& e, const LeaderData& leader,
                                    double follower_heading_rad, double dt_s) {
  FormationPidStep out;
  const PidStep lat = laws::UpdatePid(g.lateral, m.lateral, e.lateral_m, dt_s);
  const PidStep fwd = laws::UpdatePid(g.forward, m.forward, e.forward_m, dt_s);
  const PidStep hgt = laws::UpdatePid(g.height, m.height, e.height_m, dt_s);
  out.memory = {lat.memory, fwd.memory, hgt.memory};
  AutopilotTargets& t = out.targets;
  // Heading target kept within half a turn of the follower's own heading.
  t.heading_rad =
      follower_heading_rad + WrapPi(leader.heading_rad + lat.output - follower_heading_rad);
  t.speed_mps = leader.speed_mps + fwd.output;
  t.hold_altitude = false;
  t.vertical_speed_mps =
      Clamp(leader.vertical_speed_mps + hgt.output, g.height.out_min, g.height.out_max);
  t.sideslip_rad = 0.0;
  return out;
}

ApfControlStep UpdateApfControl(const ApfControlGains& g, const ApfControlMemory& m,
                                const ApfCommand& cmd, const LeaderData& leader,
                                const Vec3& follower_pos_ned_m, const Vec3& follower_vel_ned_mps,
                                double follower_heading_rad, double slot_height_m, bool planar,
                                double dt_s) {
  // The law is laws::ApfControl (step_laws.h), which the guidance stage runs in lanes.
  const laws::Pid<double> gains[3] = {laws::ToLane(g.lateral, dt_s), laws::ToLane(g.forward, dt_s),
                                      laws::ToLane(g.height, dt_s)};
  laws::PidMem<double> mem[3] = {laws::ToLane(m.lateral), laws::ToLane(m.forward),
                                 laws::ToLane(m.height)};
  const laws::ApfControlInput<double> in{{follower_vel_ned_mps.x(), follower_vel_ned_mps.y()},
                                         follower_heading_rad,
                                         follower_pos_ned_m.z(),
                                         {leader.vel_ned_mps.x(), leader.vel_ned_mps.y()},
                                         leader.heading_rad,
                                         leader.speed_mps,
                                         leader.vertical_speed_mps,
                                         leader.pos_ned_m.z(),
                                         slot_height_m,
                                         cmd.forward_mps,
                                         cmd.lateral_mps,
                                         cmd.up_mps};
  laws::ApfControlOutput<double> o;
  double sin_psi, cos_psi;
  lane::SinCos(in.follower_psi, &sin_psi, &cos_psi);  // as the aircraft stage's lanes
  laws::ApfControl(gains, planar, dt_s, in, cos_psi, sin_psi, mem, &o);
  ApfControlStep out;
  out.memory = {laws::FromLane(mem[0]), laws::FromLane(mem[1]), laws::FromLane(mem[2])};
  out.bank_offset_rad = o.bank_offset;
  AutopilotTargets& t = out.targets;
  t.heading_rad = o.heading;
  t.speed_mps = o.speed;
  t.hold_altitude = false;
  t.sideslip_rad = 0.0;
  t.vertical_speed_mps = o.vertical_speed;
  return out;
}

double AssignmentCost(const std::vector<Vec3>& from, const std::vector<Vec3>& to,
                      const std::vector<int>& assignment) {
  double sum = 0;
  for (std::size_t k = 0; k < from.size(); ++k) {
    sum += (from[k] - to[static_cast<std::size_t>(assignment[k])]).squaredNorm();
  }
  return sum;
}

std::vector<int> AssignSlots(const std::vector<Vec3>& from, const std::vector<Vec3>& to) {
  const int n = static_cast<int>(from.size());
  std::vector<int> identity(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) identity[static_cast<std::size_t>(k)] = k;
  if (n < 2 || to.size() != from.size()) return identity;
  auto cost = [&](int i, int j) {  // 1-based rows (followers) and columns (slots)
    return (from[static_cast<std::size_t>(i - 1)] - to[static_cast<std::size_t>(j - 1)])
        .squaredNorm();
  };
  // Kuhn-Munkres with potentials u (rows), v (columns); p[j] the row on column j; rows added
  // one at a time along shortest augmenting paths (Jonker-Volgenant form), O(n^3).
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(n + 1, 0.0);
  std::vector<int> p(n + 1, 0), way(n + 1, 0);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(n + 1, inf);
    std::vector<char> used(n + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= n; ++j) {
        if (used[j]) continue;
        const double cur = cost(i0, j) - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      if (j1 == 0) return identity;  // non-finite costs: no augmenting path to trust
      for (int j = 0; j <= n; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> best(static_cast<std::size_t>(n));
  for (int j = 1; j <= n; ++j) best[static_cast<std::size_t>(p[j] - 1)] = j - 1;
  const double c_best = AssignmentCost(from, to, best);
  const double c_identity = AssignmentCost(from, to, identity);
  // Ties (and the rounding of equal sums taken in another order) keep the paper's slots.
  if (!(c_best < c_identity - 1e-9 * c_identity - 1e-9)) return identity;
  return best;
}

}  // namespace wingman
