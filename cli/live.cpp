// wingman live: the scenario flown at the wall clock's pace with a page to watch and fly it.
//
// Threads: the simulator runs in the calling thread (Simulate with a trace sink called every
// step and a command source); cpp-httplib serves the page, the event stream and the command
// posts from its own threads. Everything they share is in `Shared`, behind one mutex: the
// queue of accepted commands, the recorded session, the events, the latest frame (the SSE
// event the simulator thread builds once, shared by every stream) and the pacing controls.
// The simulator's own state (live metrics, the shape flown, the last samples) is touched by
// the simulator thread only.
//
// Load: every event stream holds one server thread for its life (cpp-httplib writes a
// response from the thread that read the request), so the pool has a thread for each of at
// most `--max-streams` streams plus spare ones for the page, the posts and the refusals; a
// stream beyond the cap gets 503 at once. A client that stops reading blocks only its own
// thread, never the mutex: its writes fail once its socket buffer stays full for the write
// timeout, and its stream ends. The simulator never waits on a client.
//
// Determinism: a command posted to /command is handed to the simulator when it next asks,
// at the start of a step, stamped with that step's time `k * dt_s` written in shortest
// round-trip form; the simulator applies it at that step (its time is not later than the
// step's). The recorded line is exactly what was parsed, so `wingman sim CONFIG --commands
// FILE` of the recording applies the same entries at the same steps: the same bits.

#include "live.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <deque>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

#include "json_out.h"
#include "live_page.h"
#include "wingman/config.h"
#include "wingman/sim.h"

// After Eigen: glibc's <resolv.h>, which httplib includes, defines `_res` as a macro, and
// Eigen's headers use `_res` as a parameter name.
#include <httplib.h>

namespace wingman::cli {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr int kExitRunFailed = 1;
constexpr int kExitBadInput = 2;
constexpr auto kFramePeriod = std::chrono::milliseconds(33);      // about 30 frames per second
constexpr auto kWriterMinPeriod = std::chrono::milliseconds(25);  // at most 40 writes a second
constexpr auto kFieldPeriod = std::chrono::milliseconds(500);     // the heat map at 2 Hz
constexpr int kHeatCells = 61;                                    // heat map cells per side
// The server under load (docs/LIVE.md, "Load").
// Server threads: two per admitted page (its stream; its page load and posts, whose
// connection a browser keeps alive and idle for seconds) and spare ones (refusals and more).
constexpr int kThreadsPerStream = 2;
constexpr int kSpareThreads = 16;
constexpr auto kWriteTimeout = std::chrono::seconds(2);  // a full socket buffer this long: drop
constexpr int kSendBufferBytes = 256 * 1024;  // per connection (Linux doubles it): ~3 s of stream
constexpr int kRetryAfterS = 5;               // a refused stream's Retry-After

// SIGINT/SIGTERM: the handler only counts (a lock-free atomic is async-signal-safe).
std::atomic<int> g_interrupts{0};
extern "C" void OnInterrupt(int) {
  if (g_interrupts.fetch_add(1) >= 1) std::_Exit(130);  // a second Ctrl-C: quit now
}

std::string Shortest(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string Trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

/// A command accepted by POST /command and not yet handed to the simulator.
struct Queued {
  std::string text;            ///< without braces; with time_s only when `at_s`
  std::optional<double> at_s;  ///< the time the poster asked for (kept verbatim)
};

/// One line of the page's event log.
struct LogLine {
  double t_s;
  std::string kind, text;
  bool warn{false};  ///< shown as a warning: an event of the simulator's starting, a failure
};

/// What the simulator thread and the server threads share; every member behind `mu`.
struct Shared {
  std::mutex mu;
  std::condition_variable sim_cv;    ///< wakes the simulator: controls, clients, interrupts
  std::condition_variable frame_cv;  ///< wakes the stream writers: a new frame or log line
  // Commands.
  std::deque<Queued> now_queue;       ///< "as soon as possible", in arrival order
  std::deque<Queued> timed;           ///< with their own time_s, sorted by it (stable)
  long next_poll_step{0};             ///< the step at which the simulator asks next
  std::vector<std::string> recorded;  ///< the session: every line applied, in order
  std::vector<LogLine> events;
  bool accepting{true};
  // Pacing.
  bool paused{false};
  double time_scale{1.0};
  std::optional<double> step_until_s;  ///< while paused: run (unpaced) to this time
  long control_version{0};
  int field_follower{1};
  int clients{0};  ///< the event streams open (at most --max-streams)
  // Output: the SSE events themselves, built once by the simulator thread; a stream copies
  // the pointer under the mutex and writes the bytes after releasing it.
  std::shared_ptr<const std::string> frame;  ///< the latest frame's `frame` event
  long frame_seq{0};
  std::shared_ptr<const std::string> field;  ///< the latest heat map's `field` event
  long field_seq{0};
  bool closing{false};  ///< the stream writers finish their streams
};

json Ned(const Vec3& p) { return {{"north_m", p.x()}, {"east_m", p.y()}, {"altitude_m", -p.z()}}; }

const char* RepulsorKindName(RepulsorKind k) {
  switch (k) {
    case RepulsorKind::kLeader:
      return "leader";
    case RepulsorKind::kFollower:
      return "follower";
    case RepulsorKind::kObstacle:
      return "obstacle";
    case RepulsorKind::kNoFlyZone:
      return "no_fly";
  }
  return "unknown";
}

/// What an entry does, in words: "heading_constant_altitude -90 deg, shape vic".
std::string Describe(const ScheduleEntry& e) {
  std::string out;
  auto add = [&](const std::string& x) { out += (out.empty() ? "" : ", ") + x; };
  if (e.manoeuvre) {
    const ManoeuvreCommand& c = *e.manoeuvre;
    std::string m(FlightModeName(c.mode));
    switch (c.mode) {
      case FlightMode::kHeadingConstantAltitude:
      case FlightMode::kHeadingVariableAltitude:
        m += " " + Shortest(ToDeg(c.heading_rad)) + " deg";
        break;
      case FlightMode::kSpeedConstantAltitude:
      case FlightMode::kSpeedVariableAltitude:
        m += " " + Shortest(c.speed_mps) + " m/s";
        break;
      case FlightMode::kReachAltitude:
        m += " " + Shortest(c.altitude_m) + " m";
        break;
      default:
        break;
    }
    add(m);
  }
  if (e.shape) add("shape " + e.shape->name);
  if (e.obstacle) {
    const Obstacle& o = *e.obstacle;
    add("obstacle of " + Shortest(o.radius_m) + " m at north " +
        Shortest(std::round(o.centre_ned_m.x())) + " m, east " +
        Shortest(std::round(o.centre_ned_m.y())) + " m");
  }
  if (e.follower_mode) {
    add(*e.follower_mode == FollowerMode::kFormation ? "followers in formation"
                                                     : "followers autonomous");
  }
  return out;
}

/// The distances the page shows (now, least so far, who and when), from the samples of every
/// step (simulator thread only). Display only: the events, their thresholds and when a shape
/// is reached are the simulator's own (SimObserver, Session::Observe).
class LiveMetrics {
 public:
  /// `s` is the session's copy of the scenario: obstacles dropped at run time join its world.
  explicit LiveMetrics(const ScenarioSpec& s) : s_(s), n_(s.followers + 1) {
    for (int a = 0; a < n_; ++a) {
      for (int b = a + 1; b < n_; ++b) pairs_.push_back({a, b, kInf, 0.0, kInf});
    }
    obstacles_.assign(s_.world.obstacles.size(), Clear{});
    zones_.assign(s_.world.no_fly_zones.size(), Clear{});
    max_slot_error_m_.assign(static_cast<std::size_t>(n_), 0.0);
  }
  /// An obstacle dropped at run time (after the world grew).
  void ObstacleAdded() { obstacles_.emplace_back(); }

  void Step(double t, const std::vector<TraceSample>& x) {
    const int n = static_cast<int>(x.size());
    for (Pair& p : pairs_) {
      p.now_m = (x[p.a].pos_ned_m - x[p.b].pos_ned_m).norm();
      if (p.now_m < p.min_m) {
        p.min_m = p.now_m;
        p.time_s = t;
      }
    }
    for (int i = 1; i < n; ++i) {
      for (std::size_t o = 0; o < obstacles_.size(); ++o) {
        Note(&obstacles_[o], Clearance(s_.world.obstacles[o], t, x[i].pos_ned_m), i, t);
      }
      for (std::size_t z = 0; z < zones_.size(); ++z) {
        Note(&zones_[z], Clearance(s_.world.no_fly_zones[z], x[i].pos_ned_m), i, t);
      }
      const double e = x[i].slot_error_m;
      if (std::isfinite(e)) max_slot_error_m_[i] = std::max(max_slot_error_m_[i], e);
    }
  }

  json Metrics(const std::vector<TraceSample>& x) const {
    json pairs = json::array();
    for (const Pair& p : pairs_) {
      pairs.push_back({{"a", AircraftLabel(p.a)},
                       {"b", AircraftLabel(p.b)},
                       {"now_m", JsonNumber(p.now_m)},
                       {"min_m", JsonNumber(p.min_m)},
                       {"min_time_s", p.time_s}});
    }
    json slots = json::array();
    for (std::size_t i = 1; i < x.size(); ++i) {
      slots.push_back({{"aircraft", AircraftLabel(static_cast<int>(i))},
                       {"now_m", JsonNumber(x[i].slot_error_m)},
                       {"max_m", max_slot_error_m_[i]}});
    }
    json clear = json::array();
    auto add = [&](const char* kind, const std::vector<Clear>& v) {
      for (std::size_t k = 0; k < v.size(); ++k) {
        clear.push_back({{"kind", kind},
                         {"index", k + 1},
                         {"now_m", JsonNumber(v[k].now_m)},
                         {"min_m", JsonNumber(v[k].min_m)},
                         {"aircraft", v[k].aircraft > 0 ? AircraftLabel(v[k].aircraft) : ""},
                         {"min_time_s", v[k].time_s}});
      }
    };
    add("obstacle", obstacles_);
    add("no_fly", zones_);
    return {{"pairs", pairs}, {"slot_errors", slots}, {"clearances", clear}};
  }

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  struct Pair {
    int a, b;
    double min_m, time_s, now_m;
  };
  struct Clear {
    double now_m{kInf}, min_m{kInf};
    int aircraft{0};
    double time_s{0};
  };
  // `now_m` is the least over the followers at this instant (follower 1 comes first).
  static void Note(Clear* c, double d, int i, double t) {
    c->now_m = i == 1 ? d : std::min(c->now_m, d);
    if (d < c->min_m) {
      c->min_m = d;
      c->aircraft = i;
      c->time_s = t;
    }
  }

  const ScenarioSpec& s_;
  int n_;
  std::vector<Pair> pairs_;
  std::vector<Clear> obstacles_, zones_;
  std::vector<double> max_slot_error_m_;
};

/// The log line of a simulator event at its start or end (SimObserver::event), in the page's
/// kinds: collision, separation, obstacle, no_fly, formation, stall, envelope.
LogLine EventText(const ScenarioSpec& world, const wingman::Event& e, bool ended) {
  const std::string who = AircraftLabel(e.a);
  const std::string pair = e.b >= 0 ? who + " and " + AircraftLabel(e.b) : who;
  const double at = ended ? e.start_s + e.duration_s : e.start_s;
  auto object = [&](bool zone) { return ObjectName(world.world, zone, e.object); };
  switch (e.kind) {
    case EventKind::kCollision:
    case EventKind::kSeparation: {
      const bool hit = e.kind == EventKind::kCollision;
      const double limit =
          hit ? world.metrics.collision_distance_m : world.metrics.separation_distance_m;
      return {at, hit ? "collision" : "separation",
              ended ? pair + " apart again (least " + Shortest(e.worst) + " m)"
                    : pair + " closer than " + Shortest(limit) + " m"};
    }
    case EventKind::kNoFlyEntry:
      return {
          at, "no_fly",
          ended ? who + " left no-fly zone " + object(true) + " (depth " + Shortest(e.worst) + " m)"
                : who + " entered no-fly zone " + object(true)};
    case EventKind::kObstacleContact:
      return {at, "obstacle",
              ended ? who + " clear of obstacle " + object(false) + " (depth " + Shortest(e.worst) +
                          " m)"
                    : who + " touched obstacle " + object(false)};
    case EventKind::kFormationUnreached:
      return {at, "formation",
              who + " did not hold its slot (final error " + Shortest(e.final) + " m)"};
    case EventKind::kStall:
      return {at, "stall", who + " stalled in a local minimum"};
    default:
      return {at, "envelope", who + " " + EventKindName(e.kind)};
  }
}

LogLine EventLine(const ScenarioSpec& world, const wingman::Event& e, bool ended) {
  LogLine line = EventText(world, e, ended);
  line.warn = !ended || e.kind == EventKind::kFormationUnreached || e.kind == EventKind::kStall ||
              e.kind == EventKind::kEnvelopeExit || e.kind == EventKind::kNonFinite;
  return line;
}

Kinematics FromSample(const TraceSample& x) {
  Kinematics k;
  k.pos_ned_m = x.pos_ned_m;
  k.speed_mps = x.speed_mps;
  k.psi_rad = x.psi_rad;
  k.theta_rad = x.theta_rad;
  k.phi_rad = x.phi_rad;
  return k;
}

/// The scenario's fixed part, sent once to every page as the stream's `hello` event.
json Hello(const ScenarioSpec& s, const std::string& config) {
  json zones = json::array(), obstacles = json::array(), shapes = json::array();
  for (const NoFlyZone& z : s.world.no_fly_zones) {
    zones.push_back({{"north_m", z.centre_ne_m.x()},
                     {"east_m", z.centre_ne_m.y()},
                     {"radius_m", z.radius_m},
                     {"repulsive_radius_m", z.repulsive_radius_m},
                     {"floor_m", JsonNumber(z.floor_m)},
                     {"ceiling_m", JsonNumber(z.ceiling_m)}});
  }
  for (const Obstacle& o : s.world.obstacles) {
    obstacles.push_back({{"radius_m", o.radius_m}, {"repulsive_radius_m", o.repulsive_radius_m}});
  }
  for (const std::string& n : ShapeNames()) shapes.push_back(n);
  json aircraft = json::array();
  for (int i = 0; i <= s.followers; ++i) aircraft.push_back(AircraftLabel(i));
  const double v0 = s.airframe.trim.speed_mps, dv = s.autopilot.speed_limit_mps;
  return {{"config", config},
          {"name", s.name},
          {"duration_s", s.duration_s},
          {"dt_s", s.dt_s},
          {"aircraft", aircraft},
          {"law", s.law == FormationLaw::kApf ? "apf" : "pid"},
          {"three_d", !(s.law == FormationLaw::kApf && s.apf.planar)},
          {"shapes", shapes},
          {"no_fly_zones", zones},
          {"obstacles", obstacles},
          {"grid_half_extent_m", s.apf.grid.half_extent_xy_m},
          {"speed_range_mps", {std::max(1.0, v0 - dv), v0 + dv}},
          {"vertical_speed_limit_mps", s.autopilot.altitude.out_max},
          {"trim_speed_mps", v0}};
}

/// Accepts one posted command line: the `--commands` syntax, with `time_s` optional (absent:
/// now). Returns the error message for a 400, or nothing when queued. Caller holds `sh.mu`.
std::optional<std::string> Accept(const ScenarioSpec& spec, Shared& sh, const std::string& body) {
  const std::string text = Trim(body);
  if (text.empty())
    return "command:1: expected one command line (the --commands syntax), got nothing";
  if (text.find_first_of("\r\n") != std::string::npos) {
    return "command: expected one command line, got several lines";
  }
  if (!sh.accepting) return "command: the run has ended; no more commands";
  std::string inner = text;
  if (inner.front() == '{' && inner.back() == '}') inner = Trim(inner.substr(1, inner.size() - 2));
  try {
    const ScheduleEntry e = ParseCommand(spec, text, "command", 1);
    // A time of its own: kept verbatim, so it must not be due at a step already polled
    // (the replay would apply it at another step).
    const double polled = static_cast<double>(sh.next_poll_step - 1) * spec.dt_s;
    if (sh.next_poll_step > 0 && e.time_s <= polled + 1e-9) {
      return "command:1: time_s: expected a time after the session's clock (t = " +
             Shortest(polled) + " s), got " + Shortest(e.time_s) +
             "; leave time_s out to apply the command now";
    }
    auto at = std::upper_bound(sh.timed.begin(), sh.timed.end(), e.time_s,
                               [](double t, const Queued& q) { return t < *q.at_s; });
    sh.timed.insert(at, Queued{inner, e.time_s});
    return std::nullopt;
  } catch (const ConfigError& ce) {
    if (ce.key() != "time_s" || ce.message().rfind("missing", 0) != 0)
      return std::string(ce.what());
  }
  try {
    (void)ParseCommand(spec, "time_s: 0, " + inner, "command", 1);  // the rest must be valid
  } catch (const ConfigError& ce) {
    return std::string(ce.what());
  }
  sh.now_queue.push_back(Queued{inner, std::nullopt});
  return std::nullopt;
}

void InstallSignals() {
  struct sigaction sa {};
  sa.sa_handler = OnInterrupt;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool Interrupted() { return g_interrupts.load() > 0; }

/// The session: the simulator side (source and sink) and the frames it publishes.
class Session {
 public:
  Session(const ScenarioSpec& s, Shared& sh, const LiveArgs& a)
      : s_(s),
        sh_(sh),
        args_(a),
        world_(s),
        metrics_(world_),
        shape_(s.initial_shape),
        mode_(s.follower_mode) {}

  /// What the simulator tells the session as it flies (on its thread): its events, the shapes
  /// reached and the entries applied, logged at the next step's publication.
  void Observe(SimObserver* o) {
    o->event = [this](const wingman::Event& e, bool ended) {
      pending_.push_back(EventLine(world_, e, ended));
    };
    o->formation_reached = [this](double t, const FormationReach& r) {
      pending_.push_back(
          {t, "formation",
           r.shape + " reached " + Shortest(*r.reached_after_s) + " s after it was commanded"});
    };
    o->applied = [this](double t, const ScheduleEntry& e, bool scheduled) {
      if (!e.manoeuvre && !e.shape && !e.follower_mode && !e.obstacle) return;  // "ask again"
      if (e.follower_mode) mode_ = *e.follower_mode;
      if (e.shape) shape_ = *e.shape;
      if (e.obstacle) {  // as Simulate does: appended to the world
        world_.world.obstacles.push_back(*e.obstacle);
        metrics_.ObstacleAdded();
      }
      if (scheduled) {
        pending_.push_back({t, "schedule", Describe(e) + " (" + e.origin + ")"});
      } else {
        pending_.push_back({t, "command", applied_lines_.front()});
        applied_lines_.pop_front();
      }
    };
  }

  /// The command source: the next due command stamped with this step's time, or an empty
  /// entry at the next step ("nothing yet, ask again then"); nullopt once interrupted.
  std::optional<ScheduleEntry> Poll() {
    std::unique_lock lk(sh_.mu);
    if (Interrupted() || !sh_.accepting) {
      sh_.accepting = false;
      return std::nullopt;
    }
    const long k = sh_.next_poll_step;
    const double t = static_cast<double>(k) * s_.dt_s;  // exactly Simulate's `step * dt`
    std::optional<Queued> q;
    if (!sh_.timed.empty() && *sh_.timed.front().at_s <= t + 1e-9) {
      q = std::move(sh_.timed.front());
      sh_.timed.pop_front();
    } else if (!sh_.now_queue.empty()) {
      q = std::move(sh_.now_queue.front());
      sh_.now_queue.pop_front();
    }
    if (!q) {
      sh_.next_poll_step = k + 1;
      ScheduleEntry later;  // nothing in it: applied as a no-op at the next step
      later.time_s = static_cast<double>(k + 1) * s_.dt_s;
      return later;
    }
    const std::string line = q->at_s ? q->text : "time_s: " + Shortest(t) + ", " + q->text;
    const int n = static_cast<int>(sh_.recorded.size()) + 1;
    // Parsed from the recorded text itself, so the replay parses the very same entry.
    ScheduleEntry e = ParseCommand(s_, line, "session", n);
    sh_.recorded.push_back(line);
    applied_lines_.push_back(line);
    sh_.frame_cv.notify_all();
    return e;
  }

  void Sink(double t, const std::vector<TraceSample>& x) {
    // What the simulator told the session since the last step (Observe), in its order.
    std::vector<LogLine> events;
    events.swap(pending_);
    metrics_.Step(t, x);
    last_ = x;
    last_t_ = t;
    const auto now = Clock::now();
    const bool publish = first_ || now >= next_frame_ || !events.empty();
    const bool field = first_ || now >= next_field_;
    std::unique_lock lk(sh_.mu);
    if (!events.empty()) {
      sh_.events.insert(sh_.events.end(), events.begin(), events.end());
      sh_.frame_cv.notify_all();
    }
    if (publish) Publish(lk, now, field, Status(lk));
    first_ = false;
    Pace(lk, t);
  }

  /// The last frame, after the run: the final metrics are Simulate's.
  void Finish(const RunResult& r) {
    std::unique_lock lk(sh_.mu);
    sh_.accepting = false;
    sh_.events.push_back({r.end_time_s, "end",
                          std::string("run ended: ") + RunStatusName(r.status) +
                              (r.message.empty() ? "" : " (" + r.message + ")")});
    result_ = ToJson(s_, r);
    Publish(lk, Clock::now(), true, Interrupted() ? "interrupted" : "ended");
  }

 private:
  std::string Status(std::unique_lock<std::mutex>&) const {
    if (Interrupted()) return "finishing";
    if (sh_.clients == 0 && !args_.no_wait && waiting_) return "waiting";
    if (sh_.paused) return sh_.step_until_s ? "stepping" : "paused";
    return "running";
  }

  void Publish(std::unique_lock<std::mutex>& lk, Clock::time_point now, bool field,
               const std::string& status) {
    const double scale = sh_.time_scale;
    const int follower = sh_.field_follower;
    const bool paused = sh_.paused;
    lk.unlock();  // the frame is built from the simulator thread's own state
    auto frame = std::make_shared<const std::string>(
        "event: frame\ndata: " +
        Frame(status, scale, paused, follower)
            .dump(-1, ' ', false, json::error_handler_t::replace) +
        "\n\n");
    std::shared_ptr<const std::string> heat;
    if (field) {
      heat = std::make_shared<const std::string>(
          "event: field\ndata: " +
          Heat(follower).dump(-1, ' ', false, json::error_handler_t::replace) + "\n\n");
    }
    lk.lock();
    sh_.frame = std::move(frame);
    ++sh_.frame_seq;
    if (heat) {
      sh_.field = std::move(heat);
      ++sh_.field_seq;
      next_field_ = now + kFieldPeriod;
    }
    // On a schedule, not "a period after the last": the sink runs at step boundaries, and
    // waiting a full period from a late one would lose frames.
    next_frame_ =
        next_frame_ + kFramePeriod > now ? next_frame_ + kFramePeriod : now + kFramePeriod;
    sh_.frame_cv.notify_all();
  }

  json Frame(const std::string& status, double scale, bool paused, int follower) const {
    if (last_.empty()) return {{"t_s", 0}, {"status", status}, {"aircraft", json::array()}};
    const Kinematics leader = FromSample(last_[0]);
    json aircraft = json::array();
    for (std::size_t i = 0; i < last_.size(); ++i) {
      const TraceSample& a = last_[i];
      json slot = nullptr;
      if (i > 0 && std::isfinite(a.slot_error_m)) {
        slot = Ned(SlotPositionNed(s_, leader, shape_.slots[i - 1]));
      }
      aircraft.push_back(
          {{"label", AircraftLabel(static_cast<int>(i))},
           {"north_m", a.pos_ned_m.x()},
           {"east_m", a.pos_ned_m.y()},
           {"altitude_m", -a.pos_ned_m.z()},
           {"bank_deg", ToDeg(a.phi_rad)},
           {"pitch_deg", ToDeg(a.theta_rad)},
           {"heading_deg", ToDeg(a.psi_rad)},
           {"speed_mps", a.speed_mps},
           {"cmd",
            {{"heading_deg", ToDeg(a.targets.heading_rad)},
             {"altitude_m", a.targets.hold_altitude ? json(a.targets.altitude_m) : json(nullptr)},
             {"vertical_speed_mps",
              a.targets.hold_altitude ? json(nullptr) : json(a.targets.vertical_speed_mps)},
             {"speed_mps", a.targets.speed_mps}}},
           {"slot_error_m", JsonNumber(a.slot_error_m)},
           {"slot", slot}});
    }
    json obstacles = json::array();
    for (const Obstacle& o : world_.world.obstacles) {
      json j = Ned(CentreAt(o, last_t_));
      j["radius_m"] = o.radius_m;
      j["repulsive_radius_m"] = o.repulsive_radius_m;
      obstacles.push_back(j);
    }
    // The repulsive radii the chosen follower perceives (eqs 20-21), from its field.
    json repulsors = json::array();
    if (s_.law == FormationLaw::kApf && follower >= 1 && follower <= s_.followers) {
      const Field f = BuildFollowerField(world_, Kins(), follower, last_t_, shape_);
      for (const Repulsor& r : f.repulsors) {
        json j = Ned(r.centre_ned_m);
        j["kind"] = RepulsorKindName(r.kind);
        j["r0_m"] = r.r0_m;
        repulsors.push_back(j);
      }
    }
    const double wall = std::chrono::duration<double>(Clock::now() - start_).count();
    json f = {{"t_s", last_t_},
              {"status", status},
              {"paused", paused},
              {"time_scale", scale},
              {"wall_s", wall},
              {"lag_s", lag_s_},
              {"shape", shape_.name},
              {"follower_mode", mode_ == FollowerMode::kFormation ? "formation" : "autonomous"},
              {"aircraft", aircraft},
              {"obstacles", obstacles},
              {"field_follower", follower},
              {"repulsors", repulsors},
              {"metrics", metrics_.Metrics(last_)}};
    if (!result_.is_null()) f["result"] = result_;
    return f;
  }

  std::vector<Kinematics> Kins() const {
    std::vector<Kinematics> k;
    for (const TraceSample& x : last_) k.push_back(FromSample(x));
    return k;
  }

  /// The chosen follower's potential on a coarse leader-centred grid (the slice through the
  /// follower in 3D): what the leader's field generator builds for it now.
  json Heat(int follower) const {
    if (last_.empty() || s_.law != FormationLaw::kApf || follower < 1 || follower > s_.followers)
      return nullptr;
    const std::vector<Kinematics> k = Kins();
    const Field f = BuildFollowerField(world_, k, follower, last_t_, shape_);
    const Vec3 me = f.rotation.transpose() * (k[follower].pos_ned_m - f.origin_ned_m);
    const double h = s_.apf.grid.half_extent_xy_m;
    const double step = 2 * h / (kHeatCells - 1);
    json values = json::array();
    for (int j = 0; j < kHeatCells; ++j) {    // y (right), rows
      for (int i = 0; i < kHeatCells; ++i) {  // x (forward), columns
        const Vec3 p(-h + i * step, -h + j * step, f.planar ? 0.0 : me.z());
        const double v = PotentialAt(f, p).Total();
        values.push_back(std::isfinite(v) ? json(std::round(v * 1e3) / 1e3) : json(nullptr));
      }
    }
    return {{"t_s", last_t_},
            {"follower", AircraftLabel(follower)},
            {"origin", Ned(f.origin_ned_m)},
            {"x_axis_ne", {f.rotation(0, 0), f.rotation(1, 0)}},
            {"y_axis_ne", {f.rotation(0, 1), f.rotation(1, 1)}},
            {"half_extent_m", h},
            {"cells", kHeatCells},
            {"values", values},
            {"goal", Ned(f.goal_ned_m)}};
  }

  /// Holds the simulator to the wall clock: waits for the first page (unless --no-wait), while
  /// paused, and until the wall time of this step. Caller holds `sh_.mu`.
  void Pace(std::unique_lock<std::mutex>& lk, double t) {
    auto anchor = [&] {
      anchor_t_ = t;
      anchor_wall_ = Clock::now();
      version_ = sh_.control_version;
    };
    if (waiting_) {
      while (!args_.no_wait && sh_.clients == 0 && !Interrupted()) {
        sh_.sim_cv.wait_for(lk, std::chrono::milliseconds(100));
      }
      waiting_ = false;
      start_ = Clock::now();
      anchor();
      Publish(lk, Clock::now(), true, Status(lk));
    }
    for (;;) {
      if (Interrupted()) return;  // the rest is flown unpaced
      if (sh_.paused) {
        if (sh_.step_until_s) {
          if (t < *sh_.step_until_s - 1e-9) return;  // stepping: as fast as it goes
          sh_.step_until_s.reset();
          Publish(lk, Clock::now(), true, Status(lk));
        }
        const long v = sh_.control_version;
        sh_.sim_cv.wait_for(lk, std::chrono::milliseconds(100));
        if (sh_.control_version != v) Publish(lk, Clock::now(), true, Status(lk));
        anchor();
        continue;
      }
      if (sh_.control_version != version_) anchor();
      const auto target =
          anchor_wall_ + std::chrono::duration_cast<Clock::duration>(
                             std::chrono::duration<double>((t - anchor_t_) / sh_.time_scale));
      const auto now = Clock::now();
      lag_s_ = std::chrono::duration<double>(now - target).count();
      if (now >= target) return;
      sh_.sim_cv.wait_until(lk, std::min(target, now + std::chrono::milliseconds(100)));
    }
  }

  const ScenarioSpec& s_;
  Shared& sh_;
  const LiveArgs& args_;
  ScenarioSpec world_;  ///< the scenario with the obstacles dropped so far (what Simulate flies)
  LiveMetrics metrics_;
  FormationShape shape_;  ///< the shape ordered last, as the simulator applied it
  FollowerMode mode_;
  std::deque<std::string> applied_lines_;  ///< the commands handed over, not yet applied
  std::vector<LogLine> pending_;           ///< told by the simulator since the last step
  std::vector<TraceSample> last_;
  double last_t_{0};
  bool first_{true};
  bool waiting_{true};
  Clock::time_point next_frame_{}, next_field_{}, start_{Clock::now()}, anchor_wall_{};
  double anchor_t_{0}, lag_s_{0};
  long version_{0};
  json result_;
};

/// What a stream has sent so far.
struct StreamCursor {
  bool hello{false};
  long frame{0}, field{0};
  std::size_t events{0}, commands{0};
  Clock::time_point last_write{Clock::now()};
};

/// What is new for a stream since its cursor, taken under the mutex: the frame and the field
/// as pointers to the events the simulator built, so that the bytes are formatted after.
struct StreamNews {
  std::vector<std::string> commands;
  std::size_t first_command{0};
  std::vector<LogLine> events;
  std::shared_ptr<const std::string> frame, field;
  bool done{false};  ///< the server is closing: the last chunk
};

/// Waits up to 250 ms for something new and takes it, moving the cursor past it.
StreamNews TakeNews(Shared& sh, StreamCursor& cur) {
  StreamNews news;
  std::unique_lock lk(sh.mu);
  sh.frame_cv.wait_for(lk, std::chrono::milliseconds(250), [&] {
    return sh.closing || sh.frame_seq != cur.frame || sh.field_seq != cur.field ||
           sh.events.size() != cur.events || sh.recorded.size() != cur.commands;
  });
  news.first_command = cur.commands;
  news.commands.assign(sh.recorded.begin() + static_cast<std::ptrdiff_t>(cur.commands),
                       sh.recorded.end());
  cur.commands = sh.recorded.size();
  news.events.assign(sh.events.begin() + static_cast<std::ptrdiff_t>(cur.events), sh.events.end());
  cur.events = sh.events.size();
  if (sh.field_seq != cur.field && sh.field) {
    news.field = sh.field;
    cur.field = sh.field_seq;
  }
  if (sh.frame_seq != cur.frame && sh.frame) {
    news.frame = sh.frame;
    cur.frame = sh.frame_seq;
  }
  news.done = sh.closing;
  return news;
}

/// The SSE events of `news`: commands, log lines, the field, the frame.
std::string EventStreamText(const StreamNews& news) {
  std::string out;
  for (std::size_t i = 0; i < news.commands.size(); ++i) {
    out += "event: command\ndata: " +
           json({{"n", news.first_command + i + 1}, {"line", news.commands[i]}}).dump() + "\n\n";
  }
  for (const LogLine& e : news.events) {
    out += "event: event\ndata: " +
           json({{"t_s", e.t_s}, {"kind", e.kind}, {"text", e.text}, {"warn", e.warn}})
               .dump(-1, ' ', false, json::error_handler_t::replace) +
           "\n\n";
  }
  if (news.field) out += *news.field;
  if (news.frame) out += *news.frame;
  return out;
}

/// One chunk of a stream: `hello` first, then what is new (or a keep-alive every 2 s). False
/// when the write fails: the stream ends.
bool WriteStreamChunk(Shared& sh, const std::string& hello, StreamCursor& cur,
                      httplib::DataSink& sink) {
  std::string out;
  if (!cur.hello) {
    out += "event: hello\ndata: " + hello + "\n\n";
    cur.hello = true;
  }
  const StreamNews news = TakeNews(sh, cur);
  out += EventStreamText(news);
  const auto now = Clock::now();
  if (out.empty() && now - cur.last_write > std::chrono::seconds(2)) {
    out = ": keep-alive\n\n";  // a dead page shows up as a failed write
  }
  // A client that stopped reading blocks here, in its own thread and without the
  // mutex, until the write timeout fails the write and ends its stream.
  if (!out.empty()) {
    if (!sink.write(out.data(), out.size())) return false;
    cur.last_write = now;
  }
  if (news.done) {
    sink.done();
    return true;
  }
  // A cap on the rate whatever the simulator does (it publishes every kFramePeriod).
  std::this_thread::sleep_until(now + kWriterMinPeriod);
  return true;
}

/// Server-Sent Events: `hello` once, then `frame` (the latest, at most ~30 per second),
/// `field` (the heat map), `event` and `command` (every log line, each once, in order).
/// At most `max_streams` at once: one more gets 503 with Retry-After at once.
void ServeEvents(Shared& sh, int max_streams, const std::string& hello, httplib::Response& res) {
  bool admitted = false;
  {
    std::lock_guard lk(sh.mu);
    if (sh.clients < max_streams) {
      ++sh.clients;  // before the provider is set: the releaser below gives the place back
      admitted = true;
    }
  }
  if (!admitted) {
    res.status = 503;
    res.set_header("Retry-After", std::to_string(kRetryAfterS));
    res.set_header("Cache-Control", "no-store");
    res.set_header("Connection", "close");
    res.set_content("wingman live: " + std::to_string(max_streams) +
                        " event streams are open, the most this server serves (--max-streams); "
                        "try again later\n",
                    "text/plain; charset=utf-8");
    return;
  }
  sh.sim_cv.notify_all();
  auto cur = std::make_shared<StreamCursor>();
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Accel-Buffering", "no");
  res.set_chunked_content_provider(
      "text/event-stream",
      [&sh, hello, cur](std::size_t, httplib::DataSink& sink) {
        return WriteStreamChunk(sh, hello, *cur, sink);
      },
      [&sh](bool) {
        std::lock_guard lk(sh.mu);
        --sh.clients;
      });
}

std::optional<std::string> Control(const ScenarioSpec& spec, Shared& sh, const std::string& body) {
  std::istringstream in(Trim(body));
  std::string word;
  in >> word;
  auto number = [&](const char* what, double lo, double hi) -> std::optional<double> {
    double v = 0;
    if (!(in >> v) || !(v >= lo && v <= hi)) return std::nullopt;
    (void)what;
    return v;
  };
  std::lock_guard lk(sh.mu);
  if (word == "pause") {
    sh.paused = true;
  } else if (word == "resume") {
    sh.paused = false;
    sh.step_until_s.reset();
  } else if (word == "step") {
    double s = 1.0;
    if (!in.eof()) {
      const auto v = number("step", spec.dt_s, spec.duration_s);
      if (!v) return "control: step: expected a duration in [dt_s, duration_s] s";
      s = *v;
    }
    sh.paused = true;
    // From the step the simulator is at (it asked for the next one already).
    sh.step_until_s = static_cast<double>(std::max(0L, sh.next_poll_step - 1)) * spec.dt_s + s;
  } else if (word == "scale") {
    const auto v = number("scale", 0.01, 1000);
    if (!v) return "control: scale: expected a time scale in [0.01, 1000]";
    sh.time_scale = *v;
  } else if (word == "field") {
    const auto v = number("field", 1, spec.followers);
    if (!v || *v != std::floor(*v)) {
      return "control: field: expected a follower number in [1, " + std::to_string(spec.followers) +
             "]";
    }
    sh.field_follower = static_cast<int>(*v);
  } else {
    return "control: expected pause, resume, step [S], scale X or field K, got '" + word + "'";
  }
  ++sh.control_version;
  sh.sim_cv.notify_all();
  return std::nullopt;
}

/// cpp-httplib's server with a longer listen queue: it listens with a backlog of 5, and a
/// burst of clients beyond it waits for the kernel's SYN retry (a second) to be answered.
class LiveServer : public httplib::Server {
 public:
  /// After a bind: listen() again on the listening socket sets its backlog (Linux).
  void SetBacklog(int n) { ::listen(svr_sock_, n); }
};

bool Loopback(const std::string& host) {
  return host == "127.0.0.1" || host == "localhost" || host == "::1";
}

/// The server's threads, payload limit, write timeout and socket options.
void ConfigureServer(LiveServer& svr, int max_streams) {
  // A thread for every admitted stream, and for the rest (a stream holds its thread for its
  // life; a connection waiting for a thread would wait for a stream to end).
  svr.new_task_queue = [n = kThreadsPerStream * max_streams + kSpareThreads] {
    return new httplib::ThreadPool(static_cast<std::size_t>(n));
  };
  svr.set_payload_max_length(16 * 1024);
  // A client whose socket buffer stays full this long is dropped (its write fails); the
  // buffer is bounded so that one that never reads is found within seconds, not minutes.
  svr.set_write_timeout(kWriteTimeout);
  svr.set_socket_options([](socket_t sock) {
    // SO_REUSEADDR (a restart binds at once past TIME_WAIT), not cpp-httplib's default
    // SO_REUSEPORT, with which a second `wingman live` on the same port started without a
    // word and the kernel split the connections between the two.
    const int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    const int bytes = kSendBufferBytes;  // set on the listening socket, inherited by accept
    setsockopt(sock, SOL_SOCKET, SO_SNDBUF, &bytes, sizeof bytes);
  });
}

/// The page, its event stream and its posts. A page on another site must not drive this one
/// (DNS rebinding, cross-site posts): with a loopback address only loopback Host names (at
/// `port`, known once bound) are served, and posts from another origin are refused.
void Route(LiveServer& svr, const ScenarioSpec& spec, Shared& sh, const LiveArgs& a,
           const std::string& hello, const int& port) {
  const bool loopback = Loopback(a.host);
  svr.set_pre_routing_handler(
      [&port, loopback](const httplib::Request& req, httplib::Response& res) {
        const std::string host = req.get_header_value("Host");
        const std::string p = ":" + std::to_string(port);
        if (loopback && host != "127.0.0.1" + p && host != "localhost" + p && host != "[::1]" + p) {
          res.status = 403;
          res.set_content("wingman live: unexpected Host header\n", "text/plain");
          return httplib::Server::HandlerResponse::Handled;
        }
        if (req.method == "POST" && req.has_header("Origin") &&
            req.get_header_value("Origin") != "http://" + host) {
          res.status = 403;
          res.set_content("wingman live: cross-origin posts are refused\n", "text/plain");
          return httplib::Server::HandlerResponse::Handled;
        }
        return httplib::Server::HandlerResponse::Unhandled;
      });
  svr.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_header("Content-Security-Policy",
                   "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
                   "connect-src 'self'; img-src data: blob:");
    res.set_content(std::string(kLivePage), "text/html; charset=utf-8");
  });
  svr.Get("/events", [&sh, &hello, max_streams = a.max_streams](const httplib::Request&,
                                                                httplib::Response& res) {
    ServeEvents(sh, max_streams, hello, res);
  });
  svr.Post("/command", [&spec, &sh](const httplib::Request& req, httplib::Response& res) {
    std::optional<std::string> err;
    {
      std::lock_guard lk(sh.mu);
      err = Accept(spec, sh, req.body);
    }
    res.status = err ? 400 : 200;
    res.set_content(err ? *err + "\n" : "ok\n", "text/plain; charset=utf-8");
  });
  svr.Post("/control", [&spec, &sh](const httplib::Request& req, httplib::Response& res) {
    const std::optional<std::string> err = Control(spec, sh, req.body);
    res.status = err ? 400 : 200;
    res.set_content(err ? *err + "\n" : "ok\n", "text/plain; charset=utf-8");
  });
}

/// The port bound (an ephemeral one for --port 0), or -1.
int Bind(LiveServer& svr, const LiveArgs& a) {
  if (a.port == 0) return svr.bind_to_any_port(a.host);
  return svr.bind_to_port(a.host, a.port) ? a.port : -1;
}

/// The server's thread. However the session ends (an exception included), the streams close
/// and the thread is joined: a joinable std::thread at exit would abort the program.
class ServerThread {
 public:
  ServerThread(LiveServer& server, Shared& shared)
      : svr_(server), sh_(shared), thread_([&server] { server.listen_after_bind(); }) {}
  ~ServerThread() {
    {
      std::lock_guard lk(sh_.mu);
      sh_.closing = true;
    }
    sh_.frame_cv.notify_all();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the streams' last chunk
    svr_.stop();
    if (thread_.joinable()) thread_.join();
  }

 private:
  LiveServer& svr_;
  Shared& sh_;
  std::thread thread_;
};

/// After the flight: the session written to --record, the result, and what was recorded.
void ReportSession(const LiveArgs& a, const ScenarioSpec& spec, const RunResult& r, Shared& sh,
                   std::ofstream& record) {
  std::vector<std::string> lines;
  {
    std::lock_guard lk(sh.mu);
    lines = sh.recorded;
  }
  if (record.is_open()) {
    for (const std::string& l : lines) record << l << "\n";
    record.close();
    if (!record) std::cerr << "wingman live: writing " << a.record << " failed\n";
  }
  if (a.json) {
    std::cout << ToJson(spec, r).dump(2, ' ', false, json::error_handler_t::replace) << "\n";
  } else {
    PrintText(std::cout, spec, r, 0.0);
  }
  std::cerr << "wingman live: " << lines.size() << " command" << (lines.size() == 1 ? "" : "s")
            << " recorded";
  if (!a.record.empty()) {
    std::cerr << " in " << a.record << "; replay: wingman sim " << a.config << " --commands "
              << a.record;
  }
  std::cerr << "\n" << std::flush;
}

}  // namespace

int RunLive(const LiveArgs& a) {
  const ScenarioSpec spec = LoadScenarioFile(a.config);
  const PreparedPlant plant = Prepare(spec);
  std::ofstream record;
  if (!a.record.empty()) {
    record.open(a.record, std::ios::trunc);  // opened now: a bad path is known before flying
    if (!record) {
      std::cerr << "wingman live: --record: cannot write " << a.record << "\n";
      return kExitBadInput;
    }
  }
  Shared sh;
  sh.time_scale = a.time_scale;
  sh.paused = a.paused;
  const std::string hello =
      Hello(spec, a.config).dump(-1, ' ', false, json::error_handler_t::replace);

  LiveServer svr;
  ConfigureServer(svr, a.max_streams);
  int port = 0;
  Route(svr, spec, sh, a, hello, port);
  port = Bind(svr, a);
  if (port <= 0) {
    std::cerr << "wingman live: cannot listen on " << a.host << ":" << a.port
              << " (in use? try --port 0)\n";
    return kExitBadInput;
  }
  svr.SetBacklog(SOMAXCONN);  // a burst of pages connects at once
  const ServerThread server(svr, sh);
  InstallSignals();
  const std::string shown = a.host.find(':') != std::string::npos ? "[" + a.host + "]" : a.host;
  std::cerr << "wingman live: " << spec.name << " (" << spec.duration_s << " s) at " << a.time_scale
            << "x; open http://" << shown << ":" << port << "/\n"
            << (a.no_wait ? "" : "wingman live: the clock starts when the page connects\n")
            << std::flush;

  Session session(spec, sh, a);
  SimOptions opt;
  opt.trace_every = 1;  // the sink paces and publishes; it sees every step
  session.Observe(&opt.observer);
  const RunResult r = Simulate(
      spec, plant, opt, [&](double t, const std::vector<TraceSample>& x) { session.Sink(t, x); },
      [&] { return session.Poll(); });
  session.Finish(r);
  ReportSession(a, spec, r, sh, record);
  if (a.stay) {
    std::cerr << "wingman live: serving the final state; Ctrl-C to stop\n" << std::flush;
    while (!Interrupted()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  } else {
    // The pages get the final frame before the streams close.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  return r.status == RunStatus::kOk ? 0 : kExitRunFailed;  // `server` shuts the server down
}

}  // namespace wingman::cli
