// The names of the result's enums and of the aircraft.

#include "wingman/sim.h"

namespace wingman {

std::string AircraftLabel(int i) { return i == 0 ? "leader" : "F" + std::to_string(i); }

const char* RunStatusName(RunStatus s) {
  switch (s) {
    case RunStatus::kOk:
      return "ok";
    case RunStatus::kNonFinite:
      return "non_finite";
    case RunStatus::kEnvelope:
      return "envelope";
    case RunStatus::kStalled:
      return "stalled";
    case RunStatus::kStepBudget:
      return "step_budget";
    case RunStatus::kTimeout:
      return "timeout";
  }
  return "unknown";
}

const char* EventKindName(EventKind k) {
  switch (k) {
    case EventKind::kCollision:
      return "collision";
    case EventKind::kSeparation:
      return "separation";
    case EventKind::kNoFlyEntry:
      return "nfz_entry";
    case EventKind::kObstacleContact:
      return "obstacle_contact";
    case EventKind::kStall:
      return "stall";
    case EventKind::kEnvelopeExit:
      return "envelope_exit";
    case EventKind::kNonFinite:
      return "non_finite";
    case EventKind::kFormationUnreached:
      return "formation_unreached";
  }
  return "unknown";
}

const char* PhaseName(Phase p) {
  switch (p) {
    case Phase::kAvoidance:
      return "avoidance";
    case Phase::kShapeChange:
      return "shape_change";
    case Phase::kJoinUp:
      return "join_up";
    case Phase::kLeaderTurn:
      return "leader_turn";
    case Phase::kSteady:
      return "steady";
  }
  return "unknown";
}

const char* ExposedName(Exposed k) {
  switch (k) {
    case Exposed::kLeaderInside:
      return "leader_inside";
    case Exposed::kSlotInside:
      return "slot_inside";
    case Exposed::kLinkStale:
      return "link_stale";
    case Exposed::kLinkDropped:
      return "link_dropped";
    case Exposed::kSaturated:
      return "saturated";
    case Exposed::kLeaderTurning:
      return "leader_turning";
    case Exposed::kAvoidance:
      return PhaseName(Phase::kAvoidance);
    case Exposed::kShapeChange:
      return PhaseName(Phase::kShapeChange);
    case Exposed::kJoinUp:
      return PhaseName(Phase::kJoinUp);
    case Exposed::kLeaderTurn:
      return PhaseName(Phase::kLeaderTurn);
    case Exposed::kSteady:
      return PhaseName(Phase::kSteady);
  }
  return "unknown";
}

}  // namespace wingman
