// Events, their phases and circumstances: a constructed run for each label, each asserting
// the label the simulator derives from the schedule and the state.

#include <gtest/gtest.h>

#include <algorithm>

#include "wingman/config.h"
#include "wingman/leader.h"
#include "wingman/sim.h"

namespace wingman {
namespace {

RunResult Fly(const std::string& yaml) {
  const ScenarioSpec s = ParseScenario(yaml, "events.yaml");
  return Simulate(s, Prepare(s));
}

/// The first event of a kind (and aircraft, when >= 0), or nullptr.
const Event* Find(const RunResult& r, EventKind k, int a = -1) {
  for (const Event& e : r.metrics.events) {
    if (e.kind == k && (a < 0 || e.a == a)) return &e;
  }
  return nullptr;
}

// A zone straight ahead of the leader; one follower 400 m to its right, clear of it.
const char* kLeaderThroughZone = R"(duration_s: 60
followers: 1
initial_shape: {name: custom, slots: [[0, 400, 0]]}
world:
  no_fly_zones: [{name: ahead, north_m: 2500, east_m: 0, radius_m: 300}]
)";

TEST(Events, TheLeadersOwnIncursionIsTheLeadersWithTheLeaderInside) {
  const RunResult r = Fly(kLeaderThroughZone);
  ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
  const Event* e = Find(r, EventKind::kNoFlyEntry);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->a, 0);  // the leader, not a follower
  EXPECT_EQ(e->b, -1);
  EXPECT_EQ(e->object, 0);
  EXPECT_TRUE(e->at_start.leader_inside);
  EXPECT_FALSE(e->at_start.slot_inside);  // no follower in this event
  EXPECT_EQ(e->phase, Phase::kSteady);    // straight and level, formation reached at 5 s
  EXPECT_FALSE(e->at_start.leader_turning);
  // Through the centre at trim speed: 600 m of chord, the worst depth is the radius.
  EXPECT_NEAR(e->duration_s, 600.0 / 82.3111, 0.1);
  EXPECT_NEAR(e->worst, 300.0, 1.0);
  EXPECT_NEAR(e->where_ned_m.x(), 2500.0, 2.0);
  EXPECT_NEAR(e->where_leader_m.norm(), 0.0, 1e-9);        // the leader's own position
  EXPECT_EQ(Find(r, EventKind::kNoFlyEntry, 1), nullptr);  // F1 stayed 400 m off
  // Every aircraft's clearance, the leader's included.
  ASSERT_EQ(r.metrics.clearances.size(), 2u);
  EXPECT_LT(r.metrics.clearances[0].min_m, -299.0);
  EXPECT_NEAR(r.metrics.clearances[0].inside_s, 600.0 / 82.3111, 0.1);
  EXPECT_GT(r.metrics.clearances[1].min_m, 0.0);
  EXPECT_EQ(r.metrics.no_fly_time_inside_s, 0.0);  // the followers' metric stays theirs
}

TEST(Events, AFollowerWhoseSlotIsInsideEntersWithTheLeaderOutside) {
  // PID law (it avoids nothing): F1's slot is 400 m right, the zone is on its track only.
  const RunResult r = Fly(R"(duration_s: 60
followers: 1
initial_shape: {name: custom, slots: [[0, 400, 0]]}
world:
  no_fly_zones: [{north_m: 2500, east_m: 400, radius_m: 150}]
)");
  const Event* e = Find(r, EventKind::kNoFlyEntry);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->a, 1);
  EXPECT_FALSE(e->at_start.leader_inside);
  EXPECT_TRUE(e->at_start.slot_inside);
  EXPECT_FALSE(e->at_start.link_stale);  // the PID law has no APF link
  EXPECT_EQ(e->phase, Phase::kSteady);
  EXPECT_NEAR(e->where_leader_m.y(), 400.0, 5.0);  // where it happened, in the leader frame
}

TEST(Events, AnIncursionDuringTheLeadersTurnIsInPhaseLeaderTurn) {
  // A right turn at the 15 deg bank limit; the zone sits on the arc, 78 deg into the turn
  // (where the leader is at t = 50 s).
  const RunResult r = Fly(R"(duration_s: 80
followers: 1
initial_shape: {name: custom, slots: [[0, -800, 0]]}
autopilot: {heading: {limit_deg: 15}}
world:
  no_fly_zones: [{north_m: 3105, east_m: 2095, radius_m: 200}]
schedule:
  - {time_s: 6, heading_deg: 180, turn: right}
)");
  const Event* e = Find(r, EventKind::kNoFlyEntry, 0);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->phase, Phase::kLeaderTurn);
  EXPECT_TRUE(e->at_start.leader_turning);
}

TEST(Events, FollowersSwappingSlotsCollideInPhaseShapeChange) {
  // PID followers ordered to swap sides cross each other: the paper's law has no avoidance.
  const RunResult r = Fly(R"(duration_s: 60
followers: 2
initial_shape: {name: custom, slots: [[-60, 30, 0], [-60, -30, 0]]}
schedule:
  - {time_s: 10, shape: {name: custom, label: swapped, slots: [[-60, -30, 0], [-60, 30, 0]]}}
)");
  const Event* c = Find(r, EventKind::kCollision);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->a, 1);
  EXPECT_EQ(c->b, 2);
  EXPECT_EQ(c->phase, Phase::kShapeChange);
  EXPECT_GT(c->start_s, 10.0);
  EXPECT_LT(c->worst, 5.0);
  const Event* sep = Find(r, EventKind::kSeparation);
  ASSERT_NE(sep, nullptr);  // the 15 m separation event around it
  EXPECT_LE(sep->start_s, c->start_s);
  EXPECT_GE(sep->start_s + sep->duration_s, c->start_s + c->duration_s);
  EXPECT_EQ(r.metrics.collisions, 1);
}

// The observer (what `wingman live` shows) is told the simulator's own events: each event of
// the metrics once at its end, in the same order and the same bits, a tracked one at its start
// first; the shape reached with its time; every schedule entry applied. The run is the same
// with an observer as without.
TEST(Events, TheObserverIsToldTheSimulatorsOwnEventsAsTheyHappen) {
  const ScenarioSpec s = ParseScenario(R"(duration_s: 60
followers: 2
initial_shape: {name: custom, slots: [[-60, 30, 0], [-60, -30, 0]]}
schedule:
  - {time_s: 10, shape: {name: custom, label: swapped, slots: [[-60, -30, 0], [-60, 30, 0]]}}
)",
                                       "events.yaml");
  std::vector<Event> started, ended;
  std::vector<double> reached;
  int applied = 0;
  SimOptions opt;
  opt.observer.event = [&](const Event& e, bool end) { (end ? ended : started).push_back(e); };
  opt.observer.formation_reached = [&](double, const FormationReach& f) {
    reached.push_back(*f.reached_after_s);
  };
  opt.observer.applied = [&](double t, const ScheduleEntry& e, bool scheduled) {
    EXPECT_TRUE(scheduled);
    EXPECT_DOUBLE_EQ(t, e.time_s);
    ++applied;
  };
  const RunResult r = Simulate(s, Prepare(s), opt);
  const RunResult plain = Simulate(s, Prepare(s));
  ASSERT_EQ(r.metrics.events.size(), plain.metrics.events.size());
  ASSERT_EQ(ended.size(), r.metrics.events.size());
  ASSERT_GE(started.size(), 2u);  // the separation and the collision
  for (std::size_t k = 0; k < ended.size(); ++k) {
    const Event& e = r.metrics.events[k];
    EXPECT_EQ(ended[k].kind, e.kind);
    EXPECT_EQ(ended[k].start_s, e.start_s);
    EXPECT_EQ(ended[k].worst, e.worst);
    EXPECT_EQ(plain.metrics.events[k].worst, e.worst);
  }
  for (const Event& st : started) {
    EXPECT_TRUE(std::any_of(ended.begin(), ended.end(), [&](const Event& e) {
      return e.kind == st.kind && e.a == st.a && e.b == st.b && e.start_s == st.start_s;
    }));
  }
  EXPECT_EQ(applied, 1);
  ASSERT_EQ(r.metrics.formations.size(), 2u);
  std::vector<double> want;
  for (const FormationReach& f : r.metrics.formations) {
    if (f.reached_after_s) want.push_back(*f.reached_after_s);
  }
  EXPECT_FALSE(want.empty());
  EXPECT_EQ(reached, want);
}

// A shape ordered at 10 s and replaced at 20 s: F1's slot does not move and it holds it; F2's
// moves 400 m, too far for 10 s. F2 alone missed the shape, and says why: far off at the end.
TEST(Events, AFollowerThatMissedItsShapeIsAFormationUnreachedEventOfItsOwn) {
  const RunResult r = Fly(R"(duration_s: 60
followers: 2
initial_shape: {name: custom, slots: [[-60, 30, 0], [-60, -30, 0]]}
schedule:
  - {time_s: 10, shape: {name: custom, label: wide, slots: [[-60, 30, 0], [-60, -430, 0]]}}
  - {time_s: 20, shape: {name: custom, label: back, slots: [[-60, 30, 0], [-60, -30, 0]]}}
)");
  ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
  ASSERT_EQ(r.metrics.formations.size(), 3u);
  EXPECT_FALSE(r.metrics.formations[1].reached_after_s);
  ASSERT_TRUE(r.metrics.formations[2].reached_after_s);  // back in 40 s: no event for it
  int unreached = 0;
  for (const Event& e : r.metrics.events) unreached += e.kind == EventKind::kFormationUnreached;
  ASSERT_EQ(unreached, 1);
  const Event* e = Find(r, EventKind::kFormationUnreached);
  EXPECT_EQ(e->a, 2);
  EXPECT_EQ(e->b, -1);
  EXPECT_EQ(e->object, 1);  // formations[1], "wide"
  EXPECT_DOUBLE_EQ(e->start_s, 10.0);
  EXPECT_NEAR(e->duration_s, 10.0, 0.011);  // to the window's last recorded step
  EXPECT_GT(e->final, 100.0);               // still far from its slot
  EXPECT_GE(e->worst, e->final);
  EXPECT_GE(e->worst, 390.0);  // its slot moved 400 m at the order
  EXPECT_NEAR(e->worst_time_s, 10.0, 0.5);
  EXPECT_EQ(e->phase, Phase::kShapeChange);
  // The place is F2's at the window's end, in the leader frame: well left of the leader.
  EXPECT_LT(e->where_leader_m.y(), -60.0);
}

// A window shorter than the hold: every follower is in its slot and none has held it.
TEST(Events, AShapeOrderedTooLateToBeHeldIsUnreachedByEveryFollower) {
  const RunResult r = Fly(R"(duration_s: 60
followers: 2
initial_shape: {name: custom, slots: [[-60, 30, 0], [-60, -30, 0]]}
schedule:
  - {time_s: 57, shape: {name: custom, label: same, slots: [[-60, 30, 0], [-60, -30, 0]]}}
)");
  ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
  std::vector<int> who;
  for (const Event& e : r.metrics.events) {
    if (e.kind != EventKind::kFormationUnreached) continue;
    who.push_back(e.a);
    EXPECT_LT(e.final, 10.0);               // in its slot ...
    EXPECT_NEAR(e.duration_s, 3.0, 0.011);  // ... for 3 s of the 5 s hold
  }
  EXPECT_EQ(who, (std::vector<int>{1, 2}));
}

// Two followers starting 8 m apart: a separation event from the first instant.
const char* kFollowersStartingClose = R"(followers: 2
initial_shape: wall
follower_initial:
  - {north_m: 0, east_m: 50, altitude_m: 3048, heading_deg: 0}
  - {north_m: 0, east_m: 58, altitude_m: 3048, heading_deg: 0}
)";

TEST(Events, FollowersStartingCloseAreInPhaseJoinUp) {
  const RunResult r = Fly(std::string(kFollowersStartingClose) + "duration_s: 30\n");
  const Event* e = Find(r, EventKind::kSeparation);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->start_s, 0.0);
  EXPECT_EQ(e->phase, Phase::kJoinUp);
}

// The leader's pilot orders its heading at t before the events of t open: a route whose first
// leg is east, flown from a northbound start, has the leader turning from its first instant.
TEST(Events, AnEventAtTheFirstInstantSeesTheRoutesFirstHeadingTarget) {
  const RunResult r = Fly(std::string(kFollowersStartingClose) + R"(duration_s: 5
leader_guidance: {mode: route, waypoints: [[0, 8000], [8000, 8000]], bank_deg: 15}
)");
  const Event* e = Find(r, EventKind::kSeparation);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->start_s, 0.0);
  EXPECT_TRUE(e->at_start.leader_turning);  // its target is the leg's course, 90 deg off
}

// An obstacle dropped onto F1 at the first instant joins the world after that instant's pair
// checks: the pair's event, opened then, is in phase JoinUp; F1's contact, checked after, sees it.
TEST(Events, AnObstacleDroppedAtAnInstantJoinsAfterItsPairEvents) {
  const RunResult r = Fly(std::string(kFollowersStartingClose) + R"(duration_s: 2
formation_law: apf
schedule:
  - {time_s: 0, obstacle: {north_m: 0, east_m: 50, altitude_m: 3048, radius_m: 5,
                           repulsive_radius_m: 100}}
)");
  const Event* e = Find(r, EventKind::kSeparation);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->start_s, 0.0);
  EXPECT_EQ(e->phase, Phase::kJoinUp);
  const Event* c = Find(r, EventKind::kObstacleContact, 1);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->start_s, 0.0);
  EXPECT_EQ(c->phase, Phase::kAvoidance);
  EXPECT_EQ(c->phase_object, 0);
}

// An intruder head-on at F1 at 200 m/s: no command of eq 23 gets F1 out of the way in time.
std::string Intruder(const std::string& disturbances) {
  return R"(duration_s: 30
followers: 1
initial_shape: {name: custom, slots: [[0, 60, 0]]}
formation_law: apf
world:
  obstacles:
    - {name: intruder, north_m: 3500, east_m: 60, altitude_m: 3048, radius_m: 15,
       repulsive_radius_m: 60, velocity_ned_mps: [-200, 0, 0]}
)" + disturbances;
}

TEST(Events, AContactWhileTheRepulsionActsIsInPhaseAvoidanceOfThatObstacle) {
  const RunResult r = Fly(Intruder(""));
  const Event* e = Find(r, EventKind::kObstacleContact, 1);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(e->phase, Phase::kAvoidance);
  EXPECT_EQ(e->phase_object, 0);
  EXPECT_GT(e->worst, 0.0);  // a depth
  EXPECT_FALSE(e->at_start.link_dropped);
  EXPECT_FALSE(e->at_start.link_stale);  // an ideal link: data less than a tick old
  EXPECT_LT(e->at_start.link_age_s, 1.0);
  EXPECT_EQ(r.metrics.obstacle_collisions, 1);
}

TEST(Events, ALostLinkMakesTheDataStaleAndDropped) {
  const RunResult r = Fly(Intruder("disturbances: {dropout_probability: 1}\n"));
  const Event* e = Find(r, EventKind::kObstacleContact, 1);
  ASSERT_NE(e, nullptr);
  EXPECT_TRUE(e->at_start.link_dropped);
  EXPECT_TRUE(e->at_start.link_stale);
  EXPECT_NEAR(e->at_start.link_age_s, e->start_s, 1e-9);  // no message since t = 0
}

TEST(Events, LatencyMakesTheDataStaleWithoutADrop) {
  const RunResult r = Fly(Intruder("disturbances: {latency_s: 1}\n"));
  const Event* e = Find(r, EventKind::kObstacleContact, 1);
  ASSERT_NE(e, nullptr);
  EXPECT_TRUE(e->at_start.link_stale);
  EXPECT_FALSE(e->at_start.link_dropped);
  EXPECT_GE(e->at_start.link_age_s, 1.0);
}

TEST(Events, AnActuatorClippedInTheLastSecondMarksTheEventSaturated) {
  // The leader is ordered to full speed 0.5 s before it enters the zone: the throttle clips.
  std::string yaml = kLeaderThroughZone;
  const RunResult calm = Fly(yaml);
  const Event* c = Find(calm, EventKind::kNoFlyEntry, 0);
  ASSERT_NE(c, nullptr);
  EXPECT_FALSE(c->at_start.saturated);
  yaml += "schedule: [{time_s: " + std::to_string(c->start_s - 0.5) + ", speed_mps: 100}]\n";
  const RunResult pushed = Fly(yaml);
  const Event* p = Find(pushed, EventKind::kNoFlyEntry, 0);
  ASSERT_NE(p, nullptr);
  EXPECT_TRUE(p->at_start.saturated);
}

// The stall event: ApfGuidance.AFollowerHeldOffItsSlotIsReportedStalledInALocalMinimum.
TEST(Events, EnvelopeAndNonFiniteEndTheRunWithAnEvent) {
  const RunResult bank = Fly(R"(duration_s: 30
followers: 1
envelope: {bank_deg: 10}
schedule: [{time_s: 2, heading_deg: 90}]
)");
  ASSERT_EQ(bank.status, RunStatus::kEnvelope) << bank.message;
  const Event* b = Find(bank, EventKind::kEnvelopeExit);
  ASSERT_NE(b, nullptr);
  EXPECT_NEAR(b->start_s, bank.end_time_s, 1e-9);

  ScenarioSpec nan = ParseScenario("duration_s: 5\nfollowers: 1\n", "nan.yaml");
  PreparedPlant plant = Prepare(nan);
  plant.discrete.phi_lat(0, 0) = std::numeric_limits<double>::quiet_NaN();
  const RunResult bad = Simulate(nan, plant);
  ASSERT_EQ(bad.status, RunStatus::kNonFinite);
  ASSERT_NE(Find(bad, EventKind::kNonFinite, 0), nullptr);
}

TEST(PidLink, LinkEffectsActOnThePidLawAsOnTheApfLaw) {
  // One follower, the leader turns at 10 s. With every message lost the follower flies on the
  // leader's state at t = 0; with 1 s of latency it dead-reckons a one-second-old packet.
  const std::string base = R"(duration_s: 60
followers: 1
initial_shape: {name: custom, slots: [[0, 60, 0]]}
schedule: [{time_s: 10, heading_deg: 90}]
)";
  auto rms = [&](const std::string& extra) {
    const RunResult r = Fly(base + extra);
    EXPECT_EQ(r.status, RunStatus::kOk) << r.message;
    return r.metrics.rms_formation_error_m;
  };
  const double ideal = rms("");
  const double late = rms("disturbances: {latency_s: 1}\n");
  const double lost = rms("disturbances: {dropout_probability: 1}\n");
  EXPECT_GT(late, ideal);            // the link costs something ...
  EXPECT_LT(late, 3 * ideal + 5.0);  // ... but dead reckoning keeps the formation
  EXPECT_GT(lost, 10 * late);        // a follower that hears nothing is left behind
}

TEST(LeaderPilot, TheWindCorrectionMakesTheTrackGood) {
  // 10 m/s from the west across a northbound track at 80 m/s: crab left... into the wind.
  const Vec2 wind(0.0, 10.0);  // blowing toward the east
  const double psi = WindCorrectedHeading(0.0, wind, 80.0);
  EXPECT_NEAR(psi, -std::asin(10.0 / 80.0), 1e-12);
  const Vec2 ground = 80.0 * Vec2(std::cos(psi), std::sin(psi)) + wind;
  EXPECT_NEAR(std::atan2(ground.y(), ground.x()), 0.0, 1e-12);
}

TEST(LeaderPilot, ARouteIsFlownWithTurnAnticipationAndTheTrackHeldInTheWind) {
  // North 12 km, then east: the turn starts R tan(45 deg) = R before the corner, and with a
  // crosswind the leader flies the leg (captured within a minute, then held).
  const std::string yaml = R"(duration_s: 200
followers: 1
initial_shape: {name: custom, slots: [[-100, 0, 0]]}
leader_guidance: {mode: route, waypoints: [[12000, 0], [12000, 8000]], bank_deg: 15}
disturbances: {wind_mean_ned_mps: [0, 8, 0]}
)";
  const ScenarioSpec s = ParseScenario(yaml, "route.yaml");
  double worst_cross_track_first_leg = 0, turn_start_north = -1;
  (void)Simulate(
      s, Prepare(s), SimOptions{1, std::nullopt}, [&](double, const std::vector<TraceSample>& v) {
        const Vec3& p = v[0].pos_ned_m;
        if (p.x() > 6000 && p.x() < 9000) {  // captured, before the turn
          worst_cross_track_first_leg = std::max(worst_cross_track_first_leg, std::abs(p.y()));
        }
        if (turn_start_north < 0 && p.x() > 6000 && std::abs(v[0].phi_rad) > Deg(5)) {
          turn_start_north = p.x();
        }
      });
  EXPECT_LT(worst_cross_track_first_leg, 5.0);  // the crab holds the track against 8 m/s
  const double radius = 82.3111 * 82.3111 / (kG0 * std::tan(Deg(15)));
  EXPECT_NEAR(turn_start_north, 12000.0 - radius, 150.0);  // rolled in at the lead point
}

TEST(LeaderPilot, ARouteRefusesScheduledHeadings) {
  try {
    (void)ParseScenario(R"(duration_s: 60
followers: 1
leader_guidance: {mode: route, waypoints: [[5000, 0]]}
schedule: [{time_s: 5, heading_deg: 90}]
)",
                        "r.yaml");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "schedule[0].heading_deg");
    EXPECT_NE(std::string(e.what()).find("route"), std::string::npos);
  }
}

}  // namespace
}  // namespace wingman
