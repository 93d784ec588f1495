#pragma once
/// What falsify, estimate and sensitivity build on (docs/MONTECARLO.md, "The unit cube"): a
/// requirement's margin on one run, and the flight of chosen points of a campaign's unit cube
/// into an ordinary store that a killed command resumes from.

#include <memory>
#include <string>
#include <vector>

#include "wingman/mc/campaign.h"
#include "wingman/mc/record.h"
#include "wingman/mc/runner.h"
#include "wingman/mc/store.h"

namespace wingman::mc {

/// The requirement a run is judged by when a command names an event class alone
/// (`--event collision`): the class with its default selector, or a metric column.
[[nodiscard]] Requirement EventRequirement(const std::string& name);

/// How far one run is from violating `q`, continuous where the run's rows allow: positive
/// when the run keeps it, zero or negative when it violates it (Violates). Per class: the
/// selected pairs' least separation minus the collision (separation) distance; the selected
/// aircraft's least clearance of the selected obstacles or zones (negative inside); for
/// formation_unreached, a reached shape's seconds to spare in its window, a missed one's
/// final slot error beyond the tolerance (at least 1e-3 m) negated; stalled, envelope_exit,
/// non_finite and failed: +1 or -1. A metric's bound: the bound minus the value (max), the
/// value minus the bound (min); a "never" or missing value, or a run whose status is not ok,
/// is -inf. The margin agrees with Violates in sign (<= 0 exactly when it violates): where the
/// rows cannot resolve a selector (phase, while), the events decide.
[[nodiscard]] double Margin(const Requirement& q, const ScenarioSpec& base, const RunRecord& r);
/// True when the run counts against `q`: an event the requirement selects, a failed run, a
/// metric beyond the bound.
[[nodiscard]] bool Violates(const Requirement& q, const ScenarioSpec& base, const RunRecord& r);

struct PointStoreOptions {
  std::string path;     ///< the store (created, or resumed)
  std::string kind;     ///< falsify, estimate, sensitivity: the store's meta `design`
  std::string options;  ///< what fixes the points (command, seed, budget): meta `design_options`
  int threads{0};       ///< 0: OpenMP's default
  bool progress{true};  ///< a line on stderr at most every 2 s
};

/// Flies points of a campaign's unit cube as run ids of one store (each row's dispersed JSON
/// keeps its point, so `wingman replay` re-flies it). A store made for other points (another
/// campaign, kind or options) is refused; a resumed one reads back what it holds.
class PointFlyer {
 public:
  PointFlyer(const CampaignSpec& c, PointStoreOptions opt);
  ~PointFlyer();
  /// The records of run ids first, first + 1, ... at `points`, in order: those stored are read
  /// back (a stored row at another point is a StoreError), the others flown on every thread
  /// and stored before this returns, in chunks (a kill loses at most the chunk in flight).
  std::vector<RunRecord> Fly(long first, const std::vector<std::vector<double>>& points,
                             const std::string& what);
  [[nodiscard]] long flown() const { return flown_; }
  [[nodiscard]] long reused() const { return reused_; }
  [[nodiscard]] const CampaignSpec& campaign() const { return c_; }
  [[nodiscard]] const RunContext& context() const { return ctx_; }
  [[nodiscard]] const UnitCube& cube() const { return cube_; }
  [[nodiscard]] Store& store() { return *store_; }

 private:
  CampaignSpec c_;
  PointStoreOptions opt_;
  RunContext ctx_;
  UnitCube cube_;
  std::unique_ptr<Store> store_;
  long flown_{0}, reused_{0};
};

}  // namespace wingman::mc
