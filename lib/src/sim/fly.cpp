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

using detail::Flight;

/// Flies `flights` side by side to their ends, each stage per flight but the two lane stages,
/// which every flight still in the air shares: one PilotStage over their guided leaders, one
/// AircraftStage over all their aircraft (with the APF followers' formation control). A lane
/// steps exactly what it would alone, so each flight's bits are those of flying it alone. `done(k)`
/// receives flight k when it ends; a flight whose stage throws is handed to `failed(k, what)` and
/// leaves the others flying, unless `failed` is empty, when the exception propagates.
void Fly(std::span<const std::unique_ptr<Flight>> flights, const PreparedPlant& plant,
         const std::function<void(std::size_t)>& done,
         const std::function<void(std::size_t, const char*)>& failed) {
  if (flights.empty()) return;
  const ScenarioSpec& s0 = flights[0]->spec();
  AircraftStage stage(s0, plant);
  PilotStage pilot(stage.path());
  std::vector<PilotLane> pilots;
  std::vector<std::size_t> live(flights.size());
  for (std::size_t k = 0; k < live.size(); ++k) live[k] = k;
  std::vector<AircraftLane> lanes, next;
  NearStage near;
  bool near_on = false;
  const RandomStream::BoxMuller box_muller = BoxMullerOf(stage.path());
  for (const std::unique_ptr<Flight>& f : flights) f->box_muller = box_muller;
  // The stage's lanes: every live flight's aircraft, aircraft-major (every flight's leader,
  // then every flight's first follower, ...), so that with eight flights a block holds one
  // aircraft of each and the leaders' block skips the formation control. A flight that ends
  // leaves its lanes; the stage puts the memories it keeps back into the loops and takes them
  // again.
  auto bind = [&] {
    stage.Sync();
    for (std::size_t k : live) flights[k]->SyncNear();  // the world checks' state, back
    next.clear();
    std::size_t most = 0;
    for (std::size_t k : live) most = std::max(most, flights[k]->lanes.size());
    for (std::size_t i = 0; i < most; ++i) {
      for (std::size_t k : live) {
        if (i < flights[k]->lanes.size()) next.push_back(*flights[k]->lanes[i]);
      }
    }
    lanes.swap(next);
    std::size_t at = 0;
    for (std::size_t i = 0; i < most; ++i) {
      for (std::size_t k : live) {
        if (i < flights[k]->lanes.size()) flights[k]->lanes[i] = &lanes[at++];
      }
    }
    stage.Bind(lanes);
    // Eight flights alike (aircraft and zones; a flight's pairs are all pairs of its aircraft,
    // in one order): block i holds aircraft i of flight live[l] in lane l, and the world
    // metrics' checks run on the blocks (NearStage).
    near_on = live.size() == NearStage::kRuns;
    const Flight& first = *flights[live.front()];
    const std::vector<std::pair<int, int>> pairs = first.Pairs();
    near_on =
        near_on && NearStage::Fits(first.aircraft(), static_cast<int>(pairs.size()), first.zones());
    for (std::size_t k : live) {
      const Flight& f = *flights[k];
      near_on = near_on && f.aircraft() == first.aircraft() && f.zones() == first.zones();
    }
    if (near_on) near.Bind(first.aircraft(), pairs, first.zones());
    for (std::size_t l = 0; l < live.size(); ++l) {
      flights[live[l]]->BindNear(near_on ? &near : nullptr, static_cast<int>(l));
    }
  };
  // Runs one part of every live flight's step; drops (and rebinds without) those it ends.
  auto each = [&](auto&& part) {
    bool ended = false;
    std::erase_if(live, [&](std::size_t k) {
      auto fly = [&] {
        const bool on = part(*flights[k]);
        if (!on) done(k);
        return on;
      };
      bool on = false;
      if (!failed) {
        on = fly();
      } else {
        try {
          on = fly();
        } catch (const std::exception& e) {
          failed(k, e.what());
        } catch (...) {
          failed(k, "unknown exception");
        }
        if (!on) flights[k]->BindNear(nullptr, 0);  // it leaves the world stage, unsynced
      }
      ended = ended || !on;
      return !on;
    });
    if (ended && !live.empty()) bind();
  };
  bind();
  // Two passes over the flights a step, after the first step's start (sensing, into the pilot
  // stage's lanes): after the pilot stage (every guided leader's heading target at t, which the
  // events of the step read: StartEvent, the leader turning), probe, link, gusts, budget and
  // guidance; then, after the world stage and the aircraft stage, the world metrics' events
  // and the end of the step, and the start of the next one, flight by flight.
  auto start = [&](Flight& f) {
    f.Start(&pilots);
    return true;
  };
  pilots.clear();
  each(start);
  while (!live.empty()) {
    if (!pilots.empty()) pilot.Step(pilots);
    each([](Flight& f) {
      if (!f.Before()) return false;
      f.Guidance();
      return true;
    });
    if (live.empty()) break;
    // Formation control, control and dynamics: the aircraft stage, every aircraft side by side
    // in SIMD lanes.
    bool outputs = false;
    for (std::size_t k : live) outputs = outputs || flights[k]->tracing_step();
    const Flight& first = *flights[live.front()];
    const bool advance = first.advance();
    // The world metrics' checks at t, from the positions before the advance (the flights
    // attend to what they mark in After), for eight alike flights at once.
    if (near_on) {
      near.Run(stage, first.time(), first.spec().dt_s, advance);
      for (std::size_t k : live) flights[k]->NearComputed();
    }
    stage.Step(advance, outputs);
    pilots.clear();
    each([&](Flight& f) { return f.After() && start(f); });
  }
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
