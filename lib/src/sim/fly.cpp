// The driver: flights side by side in the lane stages (Simulate, SimulateBatch).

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

namespace {

/// Flies `flights` side by side to their ends, each stage per flight but the two lane stages,
/// which every flight still in the air shares: one PilotStage over their guided leaders, one
/// AircraftStage over all their aircraft (with the APF followers' formation control). A lane
/// steps exactly what it would alone, so each flight's bits are those of flying it alone. `done(k)`
/// receives flight k when it ends; a flight whose stage throws is handed to `failed(k, what)` and
/// leaves the others flying, unless `failed` is empty, when the exception propagates.
class SideBySide {
 public:
  SideBySide(std::span<const std::unique_ptr<Flight>> flights, const PreparedPlant& plant,
             const std::function<void(std::size_t)>& done,
             const std::function<void(std::size_t, const char*)>& failed)
      : flights_(flights),
        done_(done),
        failed_(failed),
        stage_(flights[0]->spec(), plant),
        pilot_(stage_.path()),
        live_(flights.size()) {
    for (std::size_t k = 0; k < live_.size(); ++k) live_[k] = k;
    const RandomStream::BoxMuller box_muller = BoxMullerOf(stage_.path());
    for (const std::unique_ptr<Flight>& f : flights_) f->box_muller = box_muller;
    Bind();
  }

  // Two passes over the flights a step, after the first step's start (sensing, into the pilot
  // stage's lanes): after the pilot stage (every guided leader's heading target at t, which the
  // events of the step read: StartEvent, the leader turning), probe, link, gusts, budget and
  // guidance; then, after the world stage and the aircraft stage, the world metrics' events
  // and the end of the step, and the start of the next one, flight by flight.
  void FlyToTheEnd() {
    pilots_.clear();
    Each([&](Flight& f) { return Start(f); });
    while (!live_.empty()) {
      if (!pilots_.empty()) pilot_.Step(pilots_);
      Each([](Flight& f) {
        if (!f.BeforeGuidance()) return false;
        f.Guidance();
        return true;
      });
      if (live_.empty()) break;
      LaneStages();
      pilots_.clear();
      Each([&](Flight& f) { return f.AfterAircraft() && Start(f); });
    }
  }

 private:
  bool Start(Flight& f) {
    f.Start(&pilots_);
    return true;
  }

  /// Formation control, control and dynamics: the aircraft stage, every aircraft side by side
  /// in SIMD lanes; before it, the world metrics' checks at t, from the positions before the
  /// advance (the flights attend to what they mark in AfterAircraft), for eight alike flights.
  void LaneStages() {
    bool outputs = false;
    for (std::size_t k : live_) outputs = outputs || flights_[k]->tracing_step();
    const Flight& first = *flights_[live_.front()];
    const bool advance = first.advance();
    if (near_on_) {
      near_.Run(stage_, first.time(), first.spec().dt_s, advance);
      for (std::size_t k : live_) flights_[k]->NearComputed();
    }
    stage_.Step(advance, outputs);
  }

  /// The stage's lanes: every live flight's aircraft, aircraft-major (every flight's leader,
  /// then every flight's first follower, ...), so that with eight flights a block holds one
  /// aircraft of each and the leaders' block skips the formation control. A flight that ends
  /// leaves its lanes; the stage puts the memories it keeps back into the loops and takes them
  /// again.
  void Bind() {
    stage_.Sync();
    for (std::size_t k : live_) flights_[k]->SyncNear();  // the world checks' state, back
    next_.clear();
    std::size_t most = 0;
    for (std::size_t k : live_) most = std::max(most, flights_[k]->lanes.size());
    for (std::size_t i = 0; i < most; ++i) {
      for (std::size_t k : live_) {
        if (i < flights_[k]->lanes.size()) next_.push_back(*flights_[k]->lanes[i]);
      }
    }
    lanes_.swap(next_);
    std::size_t at = 0;
    for (std::size_t i = 0; i < most; ++i) {
      for (std::size_t k : live_) {
        if (i < flights_[k]->lanes.size()) flights_[k]->lanes[i] = &lanes_[at++];
      }
    }
    stage_.Bind(lanes_);
    BindNear();
  }

  /// Eight flights alike (aircraft and zones; a flight's pairs are all pairs of its aircraft,
  /// in one order): block i holds aircraft i of flight live[l] in lane l, and the world
  /// metrics' checks run on the blocks (NearStage).
  void BindNear() {
    near_on_ = live_.size() == NearStage::kRuns;
    const Flight& first = *flights_[live_.front()];
    const std::vector<std::pair<int, int>> pairs = first.Pairs();
    near_on_ = near_on_ &&
               NearStage::Fits(first.aircraft(), static_cast<int>(pairs.size()), first.zones());
    for (std::size_t k : live_) {
      const Flight& f = *flights_[k];
      near_on_ = near_on_ && f.aircraft() == first.aircraft() && f.zones() == first.zones();
    }
    if (near_on_) near_.Bind(first.aircraft(), pairs, first.zones());
    for (std::size_t l = 0; l < live_.size(); ++l) {
      flights_[live_[l]]->BindNear(near_on_ ? &near_ : nullptr, static_cast<int>(l));
    }
  }

  /// Runs one part of every live flight's step; drops (and rebinds without) those it ends.
  template <class Part>
  void Each(Part&& part) {
    bool ended = false;
    std::erase_if(live_, [&](std::size_t k) {
      const bool on = FlyPart(k, part);
      ended = ended || !on;
      return !on;
    });
    if (ended && !live_.empty()) Bind();
  }

  /// Flight k's part: false when it ends there (handed to done, or to failed when it threw).
  template <class Part>
  bool FlyPart(std::size_t k, Part& part) {
    auto fly = [&] {
      const bool on = part(*flights_[k]);
      if (!on) done_(k);
      return on;
    };
    if (!failed_) return fly();
    bool on = false;
    try {
      on = fly();
    } catch (const std::exception& e) {
      failed_(k, e.what());
    } catch (...) {
      failed_(k, "unknown exception");
    }
    if (!on) flights_[k]->BindNear(nullptr, 0);  // it leaves the world stage, unsynced
    return on;
  }

  std::span<const std::unique_ptr<Flight>> flights_;
  const std::function<void(std::size_t)>& done_;
  const std::function<void(std::size_t, const char*)>& failed_;
  AircraftStage stage_;
  PilotStage pilot_;
  std::vector<PilotLane> pilots_;
  std::vector<std::size_t> live_;
  std::vector<AircraftLane> lanes_, next_;
  NearStage near_;
  bool near_on_ = false;
};

void Fly(std::span<const std::unique_ptr<Flight>> flights, const PreparedPlant& plant,
         const std::function<void(std::size_t)>& done,
         const std::function<void(std::size_t, const char*)>& failed) {
  if (flights.empty()) return;
  SideBySide(flights, plant, done, failed).FlyToTheEnd();
}

}  // namespace

RunResult Simulate(const ScenarioSpec& spec, const PreparedPlant& plant, const SimOptions& opt,
                   const TraceSink& trace, const CommandSource& commands) {
  CheckArithmetic();
  const std::unique_ptr<Flight> flight[1] = {std::make_unique<Flight>(spec, opt, trace, commands)};
  Fly(flight, plant, [](std::size_t) {}, {});
  return flight[0]->Finish();
}

bool FlyTogether(const ScenarioSpec& a, const ScenarioSpec& b, const PreparedPlant& plant) {
  // The stage's constants include the step, the APF control gains and planarity.
  return std::lround(a.duration_s / a.dt_s) == std::lround(b.duration_s / b.dt_s) &&
         AircraftStage(a, plant, SimdPath::kScalar).Shares(b, plant);
}

void SimulateBatch(std::span<BatchRun> runs, const PreparedPlant& plant) {
  CheckArithmetic();
  for (const BatchRun& r : runs) {
    if (!r.spec) throw std::invalid_argument("SimulateBatch: a run without a scenario");
    if (!FlyTogether(*runs[0].spec, *r.spec, plant)) {
      throw std::invalid_argument("SimulateBatch: run '" + r.spec->name +
                                  "' cannot fly with the batch's first (FlyTogether)");
    }
  }
  const TraceSink no_trace;
  const CommandSource no_commands;
  std::vector<std::unique_ptr<Flight>> flights;
  std::vector<BatchRun*> of;  // per flight
  for (BatchRun& r : runs) {
    r.result.reset();
    r.error.clear();
    try {
      flights.push_back(std::make_unique<Flight>(*r.spec, r.options, no_trace, no_commands,
                                                 static_cast<int>(runs.size())));
      of.push_back(&r);
    } catch (const std::exception& e) {
      r.error = e.what();
    }
  }
  Fly(
      flights, plant, [&](std::size_t k) { of[k]->result = flights[k]->Finish(); },
      [&](std::size_t k, const char* what) { of[k]->error = what; });
}

}  // namespace wingman
