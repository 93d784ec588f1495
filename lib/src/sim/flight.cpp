// A flight's stages in their order (flight.h).

#include "sim/flight.h"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <iomanip>
#include <limits>
#include <sstream>

#include "wingman/avoidance.h"
#include "wingman/math.h"

namespace wingman {
namespace {  // one translation unit with fly.cpp (lib/CMakeLists.txt: UNITY_GROUP flight)

/// Now plus `s` seconds, or the clock's end when that is past it (no budget overflows).
std::chrono::steady_clock::time_point DeadlineAfter(double s) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point now = Clock::now();
  if (!(s < std::chrono::duration<double>(Clock::time_point::max() - now).count())) {
    return Clock::time_point::max();
  }
  return now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

FlightModel::FlightModel(const ScenarioSpec& s, const SimOptions& opt, int batch)
    : aircraft(s.followers + 1),
      dt(s.dt_s),
      steps(std::lround(s.duration_s / dt)),
      guided(s.leader_guidance.mode != LeaderGuidanceMode::kHeading),
      attitude_frame(AttitudeFrame(s)),
      pid_link(s.law == FormationLaw::kPid &&
               (s.disturbances.position_noise_m > 0 || s.disturbances.latency_s > 0 ||
                s.disturbances.dropout_probability > 0)),
      law(s.law),
      zones(static_cast<int>(s.world.no_fly_zones.size())),
      pairs(static_cast<std::size_t>(aircraft) * (aircraft - 1) / 2),
      apf_every(s.law == FormationLaw::kApf ? std::max(1L, std::lround(1.0 / (s.apf.rate_hz * dt)))
                                            : 0),
      link_every(pid_link ? std::max(1L, std::lround(1.0 / (s.apf.rate_hz * dt))) : apf_every),
      exposure_every(link_every > 0 ? link_every
                                    : std::max(1L, std::lround(1.0 / (s.apf.rate_hz * dt)))),
      gust_every(s.disturbances.turbulence_sd_mps > 0
                     ? std::max(1L, std::lround(1.0 / (s.disturbances.turbulence_rate_hz * dt)))
                     : 0),
      latency_ticks(link_every > 0 ? std::lround(s.disturbances.latency_s / (link_every * dt)) : 0),
      link_period_s(link_every > 0 ? link_every * dt : 0.0),
      separation_limit_m(s.metrics.separation_distance_m),
      formation_tolerance_m(s.metrics.formation_tolerance_m),
      formation_hold_s(s.metrics.formation_hold_s),
      probe_from_s(opt.probe ? opt.probe->time_s - 1e-9 : std::numeric_limits<double>::infinity()),
      max_steps(opt.max_steps),
      wall_budget(opt.wall_budget_s > 0),
      route_start_ne_m(s.leader.pos_ned_m.head<2>()),
      known_wind_ne_mps(s.disturbances.wind_mean_ned_mps.head<2>()),
      gust_decay(math::Exp(-gust_every * dt / s.disturbances.turbulence_time_s)),
      gust_sd(s.disturbances.turbulence_sd_mps * std::sqrt(1.0 - gust_decay * gust_decay)),
      batch_size(batch),
      deadline(DeadlineAfter(opt.wall_budget_s * batch)) {}

Flight::Flight(const ScenarioSpec& spec, const SimOptions& options, const TraceSink& sink,
               const CommandSource& source, int batch)
    : opt(options), trace(sink), commands(source), scenario(spec), model(scenario, options, batch) {
  auto init_craft = [&](Craft& c, const AircraftInit& init) {
    AircraftState& x = c.loop.x;
    x.pos_ned_m = init.pos_ned_m;
    x.lat[4] = init.heading_rad;
    x.lon[0] = init.speed_mps.value_or(airframe.trim.speed_mps) - airframe.trim.speed_mps;
    c.targets = HoldCurrent(airframe, x);
    c.loop.f = Condition(airframe, x);
    c.mode = scenario.follower_mode;
  };
  init_craft(crafts[0], scenario.leader);
  for (int k = 1; k < model.aircraft; ++k) init_craft(crafts[k], scenario.follower_init[k - 1]);
  for (int a = 0; a < model.aircraft; ++a) {
    for (int b = a + 1; b < model.aircraft; ++b) {
      metrics.pairs.push_back({a, b, std::numeric_limits<double>::infinity(), 0.0});
    }
  }
  metrics.formations.push_back({shape.name, 0.0, std::nullopt, {}});
  peaks.bank_rad = metrics.peak_bank_rad;
  peaks.load_factor = metrics.peak_load_factor;
  pilot.course_rad = scenario.leader.heading_rad;
  if (model.guided && guidance.bank_rad > 0) {
    leader_autopilot.heading.out_min = -guidance.bank_rad;
    leader_autopilot.heading.out_max = guidance.bank_rad;
  }
  pilot_bank_rad = leader_autopilot.heading.out_max;
  formation_autopilot.heading.out_min = -scenario.formation_pid.bank_limit_rad;
  formation_autopilot.heading.out_max = scenario.formation_pid.bank_limit_rad;
  metrics.obstacle_clearance.resize(scenario.world.obstacles.size());
  metrics.no_fly_clearance.resize(scenario.world.no_fly_zones.size());
  book.pair_unchanged_sq.assign(metrics.pairs.size(), std::numeric_limits<double>::infinity());
  book.collision.Grow(metrics.pairs.size());
  book.separation.Grow(metrics.pairs.size());
  GrowObjects();
  for (int i = 0; i < model.aircraft; ++i) {
    own_lanes[i].loop = &crafts[i].loop;
    own_lanes[i].targets = &crafts[i].targets;
    own_lanes[i].metrics = &step_metrics[i];
    own_lanes[i].autopilot = &scenario.autopilot;
    own_lanes[i].formation_memory = &crafts[i].apf_control;
    own_lanes[i].load_floor = &metrics.peak_load_factor;  // then AircraftMetrics sets it
    // What sensing takes at step 0 (Sense: the ground velocity, no gust yet).
    const AircraftLoop& a = crafts[i].loop;
    kinematics_next[i] = KinematicsFrom(a.x, a.f);
    kinematics_next[i].vel_ned_mps =
        a.f.vel_ned_mps + (dist.wind_mean_ned_mps + crafts[i].gust_ned_mps);
    own_lanes[i].kinematics = &kinematics_next[i];
  }
  // The leader frame's sines and cosines at step 0; the aircraft stage takes them after.
  const Kinematics& l0 = kinematics_next[0];
  LeaderFrameSinCos(l0.psi_rad, l0.theta_rad, l0.phi_rad, AttitudeFrame(scenario), leader_frame);
  own_lanes[0].frame = leader_frame;
  own_lanes[0].frame_attitude = AttitudeFrame(scenario);
  for (AircraftLane& l : own_lanes) lanes.push_back(&l);
}

void Flight::Start(std::vector<PilotLane>* pilots) {
  now.t = now.step * model.dt;
  ApplyDueEntries();
  Sense(pilots);
}

bool Flight::BeforeGuidance() {
  if (Probe()) return false;
  if (!LinkTick()) return false;
  if (now.step == exposure.next_sample_step) {
    SampleExposure();
    exposure.next_sample_step += model.exposure_every;
  }
  Gusts();
  if (OverBudget()) return false;
  return true;
}

bool Flight::AfterAircraft() {
  WorldMetrics();
  AircraftMetrics();
  if (now.tracing) trace(now.t, samples);
  if (!now.advance) return false;
  EnvelopeExit();
  ++now.step;
  return result.status == RunStatus::kOk;
}

// Schedule entries and run-time commands due at or before t.
void Flight::ApplyDueEntries() {
  // Nothing due: the loops below would apply nothing (the same tests, on the times they left).
  if (!(now.entry_due_s <= now.t + 1e-9) && now.pending_due_s > now.t + 1e-9) return;
  while (next_entry < scenario.schedule.size() &&
         scenario.schedule[next_entry].time_s <= now.t + 1e-9) {
    Apply(scenario.schedule[next_entry++], true);
  }
  for (;;) {
    if (!pending && !source_done) {
      pending = commands();
      if (!pending) source_done = true;
    }
    if (!pending || pending->time_s > now.t + 1e-9) break;
    Apply(*pending, false);
    pending.reset();
  }
  // The loop ends with a command pending or the source done.
  constexpr double kNone = std::numeric_limits<double>::infinity();
  now.entry_due_s =
      next_entry < scenario.schedule.size() ? scenario.schedule[next_entry].time_s : kNone;
  now.pending_due_s = pending ? pending->time_s : kNone;
}

void Flight::Apply(const ScheduleEntry& e, bool scheduled) {
  if (opt.observer.applied) opt.observer.applied(now.t, e, scheduled);
  if (e.shape) CloseFormationWindow();  // before the entry changes the leader's targets
  if (e.manoeuvre) {
    for (int i = 0; i < model.aircraft; ++i) {
      // The leader always, autonomous followers too: they fly the manoeuvre on their own.
      if (i == 0 || crafts[i].mode == FollowerMode::kAutonomous) {
        crafts[i].targets =
            ApplyCommand(airframe, crafts[i].loop.x, crafts[i].targets, *e.manoeuvre);
      }
    }
    const bool heading_mode = e.manoeuvre->mode == FlightMode::kHeadingConstantAltitude ||
                              e.manoeuvre->mode == FlightMode::kHeadingVariableAltitude;
    // Track mode: the ordered heading is a ground track (unwrapped, with the turn's direction).
    if (heading_mode) pilot.course_rad = crafts[0].targets.heading_rad;
  }
  if (e.follower_mode) {
    for (int i = 1; i < model.aircraft; ++i) {
      if (crafts[i].mode != *e.follower_mode) {
        crafts[i].mode = *e.follower_mode;
        crafts[i].targets = HoldCurrent(airframe, crafts[i].loop.x);
        crafts[i].formation = {};
        crafts[i].apf_control = {};
        lanes[i]->ResetFormationMemory();  // the aircraft stage's copy
        crafts[i].apf = {};
      }
    }
  }
  if (e.shape) {
    for (int i = 1; i < model.aircraft; ++i) {
      crafts[i].in_slot_since_s = std::numeric_limits<double>::quiet_NaN();
      crafts[i].window_worst_m = -std::numeric_limits<double>::infinity();
      crafts[i].window_avoiding_s = 0.0;
    }
    shape = *e.shape;
    metrics.formations.push_back({shape.name, now.t, std::nullopt, {}});
    peaks.reach_open = true;
    if (scenario.law == FormationLaw::kApf && scenario.apf.slot_assignment) {
      // Law variant: the followers take the new slots that minimise the total squared
      // travel from where they are now (state at t); the shape's list is reordered so that
      // slot k - 1 is follower k's, which every slot error, event and metric then uses.
      std::vector<Kinematics> current(model.aircraft);
      for (int i = 0; i < model.aircraft; ++i)
        current[i] = KinematicsFrom(crafts[i].loop.x, crafts[i].loop.f);
      const std::vector<int> slot_of = AssignShapeSlots(scenario, current, shape);
      FormationShape ordered = shape;
      for (int k = 0; k < scenario.followers; ++k) ordered.slots[k] = shape.slots[slot_of[k]];
      shape = std::move(ordered);
      metrics.formations.back().assignment = slot_of;
    }
    in_slot_since.reset();
  }
  if (e.obstacle) {
    scenario.world.obstacles.push_back(*e.obstacle);
    book.world_grew = true;
  }
}

// Every aircraft's kinematics at t (ground velocity; the aircraft stage wrote them at the step
// before), the leader's data and frame, its pilot.
void Flight::Sense(std::vector<PilotLane>* pilots) {
  // The stage wrote t's into kinematics_next; it writes t + dt's into the other buffer
  // (Guidance points the lanes at it).
  kinematics.swap(kinematics_next);
  leader = LeaderData{leader_kinematics().pos_ned_m, leader_kinematics().psi_rad,
                      leader_kinematics().speed_mps, -leader_kinematics().vel_ned_mps.z(),
                      leader_kinematics().vel_ned_mps};
  // Once for every slot (ApfLeaderRotation, into its place), from the sines and cosines the
  // aircraft stage took in the leader's lane.
  SetLeaderRotationFrom(leader_frame, model.attitude_frame, &leader_rotation);
  if (model.guided) {
    const LeaderView view{leader_kinematics().pos_ned_m.head<2>(),
                          leader_kinematics().vel_ned_mps.head<2>(), leader_kinematics().psi_rad,
                          leader_kinematics().speed_mps};
    // Its heading target comes from the pilot stage, in lanes with the other runs' leaders.
    PilotLane& lane = pilots->emplace_back();
    lane.heading_rad = &crafts[0].targets.heading_rad;
    PilotInputOf(guidance, model.route_start_ne_m, pilot_bank_rad, model.known_wind_ne_mps, view,
                 &pilot, &lane.in);
  }
}

bool Flight::Probe() {
  if (now.t >= model.probe_from_s) {
    const FieldProbe& pr = *opt.probe;
    const Field field = BuildFollowerField(scenario, kinematics, pr.follower, now.t, shape);
    const ApfCommand cmd =
        SolveApf(field, scenario.apf.grid, scenario.apf.solver, scenario.apf.velocity,
                 kinematics[pr.follower].pos_ned_m, kinematics[pr.follower].psi_rad);
    pr.sink(now.t, field, cmd, kinematics[pr.follower].pos_ned_m);
    return true;
  }
  return false;
}

bool Flight::LinkTick() {
  // Link tick; for the APF (Sect. VII.A) the leader builds every follower's field
  // from the shared data and the follower solves it.
  if (model.link_every == 0 || now.step % model.link_every != 0) return true;
  double seen_time_s = 0;
  const std::vector<Kinematics>& seen = ShareData(&seen_time_s);
  if (model.pid_link) {
    for (int i = 1; i < model.aircraft; ++i) PidPacket(seen, seen_time_s, i);
  } else {
    std::optional<InstantFrame> frame;  // worked out for the first follower that needs it
    for (int i = 1; i < model.aircraft; ++i) {
      if (crafts[i].mode == FollowerMode::kFormation) ApfTick(seen, seen_time_s, i, &frame);
    }
  }
  return result.status == RunStatus::kOk;
}

const std::vector<Kinematics>& Flight::ShareData(double* seen_time_s) {
  // The shared data: this tick's positions with link noise, delivered `latency`
  // ticks late.
  std::vector<Kinematics> shared;
  if (static_cast<long>(link.in_flight.size()) > model.latency_ticks) {  // the oldest leaves
    shared = std::move(link.in_flight.front());                          // its storage
    link.in_flight.pop_front();
  }
  shared = kinematics;
  if (dist.position_noise_m > 0) {
    const bool planar = scenario.law == FormationLaw::kApf && scenario.apf.planar;
    DrawNormals(
        &link.noise, !planar, box_muller, &link.draws,
        [&](int i, const Vec3& draw) { shared[i].pos_ned_m += dist.position_noise_m * draw; },
        model.aircraft);
  }
  link.in_flight.push_back(std::move(shared));
  *seen_time_s =
      now.t - static_cast<double>(link.in_flight.size() - 1) * model.link_every * model.dt;
  // Law variant (off at 0): the APF's shared data dead-reckoned by (a fraction
  // of) its age, every state of the instant alike, so that the field stays one
  // consistent instant.
  link.reckoned.clear();  // capacity kept from tick to tick
  if (!model.pid_link && scenario.apf.latency_compensation > 0 && *seen_time_s < now.t) {
    const double age_s = scenario.apf.latency_compensation * (now.t - *seen_time_s);
    for (const Kinematics& k : link.in_flight.front()) {
      link.reckoned.push_back(DeadReckoned(k, age_s, scenario.apf.latency_compensation_turn));
    }
  }
  return link.reckoned.empty() ? link.in_flight.front() : link.reckoned;
}

void Flight::PidPacket(const std::vector<Kinematics>& seen, double seen_time_s, int i) {
  Craft& c = crafts[i];
  if (now.step == 0) c.leader_packet = seen[0];  // what it starts with, in any case
  if (c.mode != FollowerMode::kFormation) return;
  if (dist.dropout_probability > 0 && link.dropout.Uniform() < dist.dropout_probability) {
    c.dropped = true;
    return;  // lost: the follower keeps extrapolating the last packet
  }
  c.dropped = false;
  c.data_time_s = seen_time_s;
  c.leader_packet = seen[0];
}

void Flight::ApfTick(const std::vector<Kinematics>& seen, double seen_time_s, int i,
                     std::optional<InstantFrame>* frame) {
  Craft& c = crafts[i];
  if (!scenario.world.obstacles.empty()) Detect(i);  // on board: whatever the link does
  if (dist.dropout_probability > 0 && link.dropout.Uniform() < dist.dropout_probability) {
    c.dropped = true;
    return;  // this tick's message is lost: the last command stays
  }
  c.dropped = false;
  c.data_time_s = seen_time_s;
  // The whole field is built and solved from one instant's shared data (the
  // follower's own report included), so that with latency the answer is old
  // but consistent.
  if (!*frame) *frame = FrameOf(scenario, seen[0], shape);
  FieldInto(scenario, seen, i, now.t, shape, **frame, &link.tick_field);
  c.apf = SolveApf(link.tick_field, scenario.apf.grid, scenario.apf.solver, scenario.apf.velocity,
                   seen[i].pos_ned_m, seen[i].psi_rad);
  const bool avoided = scenario.apf.predictive.On() && Avoid(seen, i);
  if (peaks.reach_open) {  // the ordered shape's window: the time its follower avoids
    int object = -1;
    if (avoided || WithinRepulsion(i, kinematics[i].pos_ned_m, &object) < 0.0) {
      c.window_avoiding_s += model.apf_every * model.dt;
    }
  }
  StallWatch(seen, i);
}

void Flight::StallWatch(const std::vector<Kinematics>& seen, int i) {
  Craft& c = crafts[i];
  // Local-minimum watch: far from the slot with the attraction cancelled.
  const double e =
      (SlotAt(leader_kinematics(), leader_rotation, shape.slots[i - 1]) - kinematics[i].pos_ned_m)
          .norm();
  // The exact force at the follower's position: the grid's nearest-point
  // answer hops between cells around an equilibrium.
  const bool far = e > scenario.stall.distance_factor * scenario.metrics.formation_tolerance_m;
  const bool stuck = far && AnalyticGradient(link.tick_field,
                                             link.tick_field.rotation.transpose() *
                                                 (seen[i].pos_ned_m - link.tick_field.origin_ned_m))
                                    .norm() < scenario.stall.force_ratio * scenario.apf.k_a * e;
  c.stalled_s = stuck ? c.stalled_s + model.apf_every * model.dt : 0.0;
  if (!scenario.stall.enabled || c.stalled_s < scenario.stall.time_s - 1e-9 ||
      result.status != RunStatus::kOk) {
    return;
  }
  result.status = RunStatus::kStalled;
  Event ev = StartEvent(EventKind::kStall, i, -1, -1, now.t - c.stalled_s, kinematics);
  ev.duration_s = c.stalled_s;
  ev.worst = e;
  ev.worst_time_s = now.t;
  Place(&ev, kinematics[i].pos_ned_m);
  Record(ev);
  std::ostringstream why;
  why << std::setprecision(4) << AircraftLabel(i) << " stalled in a local minimum " << e
      << " m from its slot for " << c.stalled_s << " s at t=" << now.t << " s";
  result.message = why.str();
}

bool Flight::Avoid(const std::vector<Kinematics>& seen, int i) {
  // What follower i knows: every obstacle at t (the world's, as its field's), and with
  // `aircraft` the leader and the other followers as the shared data has them; within the
  // sensing range, or the grid's half extent when the scenario sets none.
  const PredictiveAvoidanceSpec& pa = scenario.apf.predictive;
  link.threats.clear();
  for (const Obstacle& o : scenario.world.obstacles) {
    link.threats.push_back(
        {CentreAt(o, now.t), o.velocity_ned_mps, o.radius_m, pa.buffer_m, 1.0, false});
  }
  if (pa.aircraft) {
    for (int j = 0; j < model.aircraft; ++j) {
      if (j == i) continue;
      // Half the avoidance against a follower that flies the law too, all of it otherwise.
      const bool avoids = j > 0 && crafts[j].mode == FollowerMode::kFormation;
      link.threats.push_back({seen[j].pos_ned_m, seen[j].vel_ned_mps,
                              scenario.metrics.collision_distance_m, pa.aircraft_buffer_m,
                              avoids ? 0.5 : 1.0, j == 0 || avoids});
    }
  }
  const double range = std::isfinite(scenario.world.sensing_range_m)
                           ? scenario.world.sensing_range_m
                           : scenario.apf.grid.half_extent_xy_m;
  // With `turn`, the formation's turn rate: the leader's coordinated turn, g tan(phi) / V.
  const Kinematics& l = seen[0];
  const double omega = pa.turn && l.speed_mps > 0 ? kG0 * math::Tan(l.phi_rad) / l.speed_mps : 0.0;
  return AvoidPredicted(pa, scenario.apf.velocity, scenario.apf.planar, model.apf_every * model.dt,
                        range, {seen[i].pos_ned_m, seen[i].vel_ned_mps, seen[i].psi_rad, omega},
                        seen[0].vel_ned_mps, link.threats, &crafts[i].apf, &link.avoid_scratch)
      .acted;
}

// Follower i's first detection of each obstacle, at a link tick, from the state at t: the
// obstacle's surface within the sensing range (the grid's half extent when the scenario sets
// none, as the predictive variant's); then whether one velocity in its box would avoid it.
void Flight::Detect(int i) {
  const std::size_t obstacles = scenario.world.obstacles.size();
  if (book.first_sensed_s.size() < static_cast<std::size_t>(model.aircraft) * obstacles) {
    // Obstacles join the world as the run goes: re-laid out follower-major for the new count.
    const std::size_t before =
        model.aircraft > 0 ? book.first_sensed_s.size() / static_cast<std::size_t>(model.aircraft)
                           : 0;
    std::vector<double> when(static_cast<std::size_t>(model.aircraft) * obstacles,
                             std::numeric_limits<double>::quiet_NaN());
    std::vector<char> could(when.size(), 0);
    for (int f = 0; f < model.aircraft; ++f) {
      for (std::size_t o = 0; o < before; ++o) {
        when[f * obstacles + o] = book.first_sensed_s[f * before + o];
        could[f * obstacles + o] = book.avoidable_when_sensed[f * before + o];
      }
    }
    book.first_sensed_s = std::move(when);
    book.avoidable_when_sensed = std::move(could);
  }
  const double range = std::isfinite(scenario.world.sensing_range_m)
                           ? scenario.world.sensing_range_m
                           : scenario.apf.grid.half_extent_xy_m;
  const PredictiveAvoidanceSpec& pa = scenario.apf.predictive;
  const double horizon = pa.On() ? pa.horizon_s : std::numeric_limits<double>::infinity();
  const double scale = pa.On() ? pa.cap_scale : scenario.apf.velocity.avoidance_cap_scale;
  const Kinematics& me = kinematics[i];
  for (std::size_t o = 0; o < obstacles; ++o) {
    const std::size_t k = static_cast<std::size_t>(i) * obstacles + o;
    if (!std::isnan(book.first_sensed_s[k])) continue;
    const Obstacle& ob = scenario.world.obstacles[o];
    const Vec3 centre = CentreAt(ob, now.t);
    if ((centre - me.pos_ned_m).norm() - ob.radius_m > range) continue;
    book.first_sensed_s[k] = now.t;
    book.avoidable_when_sensed[k] = AvoidableByTheBox(
        me.pos_ned_m, me.psi_rad, leader_kinematics().vel_ned_mps, centre, ob.velocity_ned_mps,
        ob.radius_m, scenario.apf.velocity.cap_mps * scale, horizon, scenario.apf.planar);
  }
}

void Flight::Gusts() {
  // Turbulence: first-order Gauss-Markov gusts, drawn at their own rate.
  if (model.gust_every > 0 && now.step % model.gust_every == 0) {
    DrawNormals(
        &wind, true, box_muller, &link.draws,
        [&](int i, const Vec3& draw) {
          Craft& c = crafts[i];
          c.gust_ned_mps = model.gust_decay * c.gust_ned_mps + model.gust_sd * draw;
        },
        model.aircraft);
    now.drift_due = true;
  }
}

bool Flight::OverBudget() {
  if ((model.max_steps > 0 && now.step >= model.max_steps) ||
      (model.wall_budget && now.step % 1000 == 0 &&
       std::chrono::steady_clock::now() > model.deadline)) {
    const bool steps_out = model.max_steps > 0 && now.step >= model.max_steps;
    result.status = steps_out ? RunStatus::kStepBudget : RunStatus::kTimeout;
    std::ostringstream why;
    why << std::setprecision(6) << "run exceeded its ";
    if (steps_out) {
      why << "step budget of " << opt.max_steps << " steps";
    } else {
      why << "wall-clock budget of " << opt.wall_budget_s << " s";
      if (model.batch_size > 1) {
        why << " (" << opt.wall_budget_s * model.batch_size << " s in its batch of "
            << model.batch_size << " runs flown side by side)";
      }
    }
    why << " at t=" << now.t << " s";
    result.message = why.str();
    return true;
  }
  return false;
}

void Flight::Guidance() {
  // Every aircraft: its targets from the state at t, its slot error at t. Nothing here reads
  // another aircraft's state (the leader's comes from `leader`), so the update stays
  // synchronous.
  now.tracing = trace && (now.step % std::max(1, opt.trace_every) == 0 || now.step == model.steps);
  now.advance = now.step < model.steps;
  now.all_in_slot = model.aircraft > 1;
  now.any_sat = false;
  now.left_envelope = -1;  // the first aircraft whose new state is outside the envelope
  // The loops' state at t + dt is read only by a traced step's samples and by the schedule
  // entries and commands applied at its start (ApplyDueEntries' tests: a command not yet
  // pulled is pulled only once the pending one is applied), and the stage writes it back only
  // then (AircraftLane::full_state). Any other reader of a loop's state or condition must join
  // this rule: a traced step writes the whole condition at t + dt, while the state may stay at t.
  const long next = now.step + 1;
  const double next_t = next * model.dt + 1e-9;  // ApplyDueEntries' t + 1e-9 at the next step
  const bool full_state =
      (trace && (next % std::max(1, opt.trace_every) == 0 || next == model.steps)) ||
      now.pending_due_s <= next_t || now.entry_due_s <= next_t;
  // The slot errors first, side by side (their square roots overlap).
  crafts[0].slot_error_m = std::numeric_limits<double>::quiet_NaN();
  for (int i = 1; i < model.aircraft; ++i) {
    Craft& c = crafts[i];
    c.slot_error_m = c.mode == FollowerMode::kFormation
                         ? (SlotAt(leader_kinematics(), leader_rotation, shape.slots[i - 1]) -
                            kinematics[i].pos_ned_m)
                               .norm()
                         : std::numeric_limits<double>::quiet_NaN();
  }
  for (int i = 0; i < model.aircraft; ++i) {
    Craft& c = crafts[i];
    AircraftLoop& a = c.loop;
    AircraftLane& al = *lanes[i];
    const bool in_formation = i > 0 && c.mode == FollowerMode::kFormation;
    al.full_state = full_state;
    al.kinematics = &kinematics_next[i];
    if (in_formation) {
      const Vec3& slot = shape.slots[i - 1];
      if (model.law == FormationLaw::kPid) {
        LeaderData seen_leader = leader;
        if (model.pid_link) {
          // The last packet, dead-reckoned by its age at its own velocity: the
          // least a position law needs to fly on a link of one packet per second.
          const Kinematics k = DeadReckoned(c.leader_packet, now.t - c.data_time_s);
          seen_leader = {k.pos_ned_m, k.psi_rad, k.speed_mps, -k.vel_ned_mps.z(), k.vel_ned_mps};
        }
        const Kinematics& me = kinematics[i];  // the loop's position and heading
        const FormationErrors e = PidFormationErrors(seen_leader, slot, me.pos_ned_m, me.psi_rad);
        const FormationPidStep fs = UpdatePidFormation(scenario.formation_pid, c.formation, e,
                                                       seen_leader, me.psi_rad, model.dt);
        c.formation = fs.memory;
        c.targets = fs.targets;
      } else {
        // The APF law's formation control: in the aircraft stage, ahead of the autopilot.
        al.SetFormation(c.apf, leader, kinematics[i].vel_ned_mps.head<2>(), slot.z());
      }
      c.sq_error_sum += c.slot_error_m * c.slot_error_m;
      ++c.error_samples;
      now.all_in_slot = now.all_in_slot && c.slot_error_m <= model.formation_tolerance_m;
    } else if (i > 0) {
      now.all_in_slot = false;
    }
    if (now.tracing) {
      const FlightCondition& f = a.f;
      samples[i] = {a.x.pos_ned_m, f.phi_rad, f.theta_rad, f.psi_rad, f.speed_mps,   f.alpha_rad,
                    f.beta_rad,    {},        {},          {},        c.slot_error_m};
    }
    if (!in_formation || model.law != FormationLaw::kApf) al.SetTargets(c.targets, 0.0);
    al.SetAutopilot(in_formation ? &formation_autopilot
                    : i == 0     ? &leader_autopilot
                                 : &scenario.autopilot);
    if (now.drift_due) al.SetDrift(dist.wind_mean_ned_mps + c.gust_ned_mps);
  }
  now.drift_due = false;  // the lanes keep it (across a rebinding too)
}

void Flight::AircraftMetrics() {
  // Per-aircraft metrics and events of the step.
  const double peak_load = peaks.load_factor;
  for (int i = 0; i < model.aircraft; ++i) {
    Craft& c = crafts[i];
    const AircraftLoop& a = c.loop;
    const AircraftStepMetrics& sm = step_metrics[i];
    if (now.tracing) {
      samples[i].targets = c.targets;  // the formation control's came from the aircraft stage
      samples[i].ap = a.ap;
      samples[i].actuators = a.u;
    }
    if (sm.bank_rad > peaks.bank_rad) {
      peaks.bank_rad = sm.bank_rad;
      metrics.peak_bank_rad = sm.bank_rad;
      metrics.peak_bank_aircraft = i;
      metrics.peak_bank_time_s = now.t;
    }
    if (sm.load_factor > peaks.load_factor) {
      peaks.load_factor = sm.load_factor;
      metrics.peak_load_factor = sm.load_factor;
      metrics.peak_load_factor_aircraft = i;
      metrics.peak_load_factor_time_s = now.t;
    }
    if (sm.saturated) {
      ++c.saturated_steps;
      now.any_sat = true;
      c.last_saturated_s = now.t;
    }
    if (!sm.inside && now.left_envelope < 0) now.left_envelope = i;
  }
  // The aircraft stage's load floor (AircraftLane::load_floor): the run's peak.
  if (peaks.load_factor != peak_load) {
    for (AircraftLane* l : lanes) l->SetLoadFloor(peaks.load_factor);
  }
  if (now.any_sat) ++peaks.saturated_steps;
  if (peaks.reach_open) {
    for (int i = 1; i < model.aircraft; ++i) {
      Craft& c = crafts[i];
      if (c.slot_error_m > c.window_worst_m)
        c.window_worst_m = c.slot_error_m, c.window_worst_s = now.t;
      if (!(c.slot_error_m <= model.formation_tolerance_m)) {
        c.in_slot_since_s = std::numeric_limits<double>::quiet_NaN();
      } else if (std::isnan(c.in_slot_since_s)) {
        c.in_slot_since_s = now.t;
      }
    }
    if (now.all_in_slot) {
      if (!in_slot_since) in_slot_since = now.t;
      if (now.t - *in_slot_since >= model.formation_hold_s - 1e-9) {
        FormationReach& reach = metrics.formations.back();
        reach.reached_after_s = *in_slot_since - reach.commanded_s;
        peaks.reach_open = false;
        if (opt.observer.formation_reached) opt.observer.formation_reached(now.t, reach);
      }
    } else {
      in_slot_since.reset();
    }
  }
}

void Flight::EnvelopeExit() {
  if (now.left_envelope >= 0 && result.status == RunStatus::kOk) {
    // Only a run that ends here pays for its message.
    const int i = now.left_envelope;
    const AircraftState& x = crafts[i].loop.x;
    const EnvelopeLimits& env = scenario.envelope;
    std::ostringstream why;
    why << std::setprecision(4) << AircraftLabel(i);
    result.status = RunStatus::kEnvelope;
    if (!Finite(x)) {
      result.status = RunStatus::kNonFinite;
      why << " state became non-finite at t=" << now.t + model.dt << " s (step " << now.step + 1
          << ")";
    } else if (std::abs(x.lon[0]) > env.speed_deviation_mps) {
      why << " speed deviation " << x.lon[0] << " m/s exceeds " << env.speed_deviation_mps
          << " at t=" << now.t + model.dt << " s";
    } else if (std::abs(x.lon[1]) > env.alpha_deviation_rad) {
      why << " alpha deviation " << ToDeg(x.lon[1]) << " deg exceeds "
          << ToDeg(env.alpha_deviation_rad) << " at t=" << now.t + model.dt << " s";
    } else if (std::abs(x.lat[3]) > env.bank_rad) {
      why << " bank " << ToDeg(x.lat[3]) << " deg exceeds " << ToDeg(env.bank_rad)
          << " at t=" << now.t + model.dt << " s";
    } else {
      why << " pitch deviation " << ToDeg(x.lon[3]) << " deg exceeds "
          << ToDeg(env.pitch_deviation_rad) << " at t=" << now.t + model.dt << " s";
    }
    result.message = why.str();
    Event ev = StartEvent(
        result.status == RunStatus::kNonFinite ? EventKind::kNonFinite : EventKind::kEnvelopeExit,
        i, -1, -1, now.t + model.dt, kinematics_next);
    ev.worst = std::numeric_limits<double>::quiet_NaN();
    ev.worst_time_s = now.t + model.dt;
    Place(&ev, kinematics[i].pos_ned_m);
    Record(ev);
  }
}

RunResult Flight::Finish() {
  SyncNear();
  near = nullptr;
  for (OpenEvents* open : {&book.collision, &book.separation, &book.object}) {
    for (std::size_t k = 0; k < open->on.size(); ++k) {
      if (open->on[k]) CloseEvent(open, k, peaks.last_recorded_s);
    }
  }
  CloseFormationWindow();
  // Clearances aircraft-major, obstacles then zones.
  for (int i = 0; i < model.aircraft; ++i) {
    for (int q = model.zones; q < book.objects; ++q)
      metrics.clearances.push_back(book.clearance[q * model.aircraft + i]);
    for (int q = 0; q < model.zones; ++q)
      metrics.clearances.push_back(book.clearance[q * model.aircraft + i]);
  }
  result.steps = std::min(now.step, model.steps);
  result.end_time_s = result.steps * model.dt;
  for (std::size_t u = 0; u < exposure.steps.size(); ++u) {
    HoldExposure(u, result.steps);
    Exposure e;
    if (u < static_cast<std::size_t>(model.aircraft)) {
      e.a = static_cast<int>(u);
    } else {
      e.a = metrics.pairs[u - model.aircraft].a;
      e.b = metrics.pairs[u - model.aircraft].b;
    }
    e.flown_s = result.steps * model.dt;  // every unit flies the whole run
    for (int k = 0; k < kExposedCount; ++k) e.held_s[k] = exposure.steps[u][k] * model.dt;
    metrics.exposure.push_back(e);
  }
  const double counted = static_cast<double>(std::max(peaks.recorded, 1L));
  metrics.min_separation = metrics.pairs.empty() ? PairSeparation{} : metrics.pairs.front();
  for (const PairSeparation& pr : metrics.pairs) {
    if (pr.min_m < metrics.min_separation.min_m) metrics.min_separation = pr;
    if (pr.min_m < scenario.metrics.collision_distance_m) ++metrics.collisions;
  }
  double sq = 0;
  long samples_n = 0;
  for (int i = 0; i < model.aircraft; ++i) {
    const Craft& c = crafts[i];
    metrics.saturation_fraction_per_aircraft.push_back(c.saturated_steps / counted);
    if (i > 0) {
      metrics.rms_formation_error_per_follower_m.push_back(
          c.error_samples ? std::sqrt(c.sq_error_sum / c.error_samples)
                          : std::numeric_limits<double>::quiet_NaN());
      sq += c.sq_error_sum;
      samples_n += c.error_samples;
    }
  }
  metrics.rms_formation_error_m =
      samples_n ? std::sqrt(sq / samples_n) : std::numeric_limits<double>::quiet_NaN();
  metrics.saturation_fraction = peaks.saturated_steps / counted;
  for (char c : book.touched) metrics.obstacle_collisions += c;
  return std::move(result);
}

}  // namespace
}  // namespace wingman
