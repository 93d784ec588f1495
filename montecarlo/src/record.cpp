#include "wingman/mc/record.h"

#include "wingman/mc/campaign.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace wingman::mc {

namespace {
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
}

std::string WhoLabel(int a, int b) {
  return b < 0 ? AircraftLabel(a) : AircraftLabel(a) + "-" + AircraftLabel(b);
}

RunRecord MakeRecord(long run_id, const ScenarioSpec& s, const RunResult& r, double wall_s,
                     const std::string& dispersed_json) {
  RunRecord rec;
  rec.run_id = run_id;
  rec.status = RunStatusName(r.status);
  rec.message = r.message;
  rec.wall_s = wall_s;
  rec.dispersed_json = dispersed_json;
  const Metrics& m = r.metrics;
  // Time to each commanded formation after the initial one (reached at once at t = 0).
  int commanded = 0, reached = 0;
  double max_t = 0, sum_t = 0;
  for (std::size_t i = 1; i < m.formations.size(); ++i) {
    ++commanded;
    if (m.formations[i].reached_after_s) {
      ++reached;
      max_t = std::max(max_t, *m.formations[i].reached_after_s);
      sum_t += *m.formations[i].reached_after_s;
    }
  }
  double obstacle_min = kNan, nfz_min = kNan;
  for (const ObjectClearance& c : m.obstacle_clearance) {
    obstacle_min = std::isnan(obstacle_min) ? c.min_m : std::min(obstacle_min, c.min_m);
  }
  for (const ObjectClearance& c : m.no_fly_clearance) {
    nfz_min = std::isnan(nfz_min) ? c.min_m : std::min(nfz_min, c.min_m);
  }
  const bool any_inside = std::isfinite(m.no_fly_deepest.min_m);
  rec.metrics = {r.end_time_s,
                 static_cast<double>(r.steps),
                 m.pairs.empty() ? kNan : m.min_separation.min_m,
                 static_cast<double>(m.collisions),
                 m.rms_formation_error_m,
                 ToDeg(m.peak_bank_rad),
                 m.peak_load_factor,
                 m.saturation_fraction,
                 static_cast<double>(commanded),
                 static_cast<double>(reached),
                 commanded > 0 && reached == commanded ? max_t : kNan,
                 reached > 0 ? sum_t / reached : kNan,
                 obstacle_min,
                 static_cast<double>(m.obstacle_collisions),
                 nfz_min,
                 m.no_fly_clearance.empty() ? kNan : m.no_fly_time_inside_s,
                 m.no_fly_clearance.empty() ? kNan : (any_inside ? -m.no_fly_deepest.min_m : 0.0),
                 r.status == RunStatus::kStalled ? 1.0 : 0.0,
                 r.status == RunStatus::kEnvelope ? 1.0 : 0.0,
                 r.status == RunStatus::kNonFinite ? 1.0 : 0.0};
  auto object_name = [&](bool zone, int i) { return ObjectName(s.world, zone, i); };
  for (const Event& e : m.events) {
    EventRow row;
    row.kind = EventKindName(e.kind);
    row.a = e.a;
    row.b = e.b;
    row.object = object_name(e.kind == EventKind::kNoFlyEntry, e.object);
    row.start_s = e.start_s;
    row.duration_s = e.duration_s;
    row.worst = e.worst;
    row.worst_time_s = e.worst_time_s;
    for (int k = 0; k < 3; ++k) {
      row.where_ned_m[k] = e.where_ned_m[k];
      row.where_leader_m[k] = e.where_leader_m[k];
    }
    row.phase = PhaseName(e.phase);
    row.phase_object = object_name(e.phase_zone, e.phase_object);
    row.leader_inside = e.at_start.leader_inside;
    row.slot_inside = e.at_start.slot_inside;
    row.link_stale = e.at_start.link_stale;
    row.link_dropped = e.at_start.link_dropped;
    row.saturated = e.at_start.saturated;
    row.leader_turning = e.at_start.leader_turning;
    row.link_age_s = e.at_start.link_age_s;
    rec.events.push_back(row);
  }
  for (const PairSeparation& p : m.pairs) rec.pairs.push_back({p.a, p.b, p.min_m, p.time_s});
  for (const AircraftClearance& c : m.clearances) {
    rec.clearances.push_back(
        {c.aircraft, c.zone, object_name(c.zone, c.object), c.min_m, c.time_s, c.inside_s});
  }
  return rec;
}

RunRecord FailedRecord(long run_id, const std::string& status, const std::string& message,
                       double wall_s, const std::string& dispersed_json) {
  RunRecord rec;
  rec.run_id = run_id;
  rec.status = status;
  rec.message = message;
  rec.wall_s = wall_s;
  rec.dispersed_json = dispersed_json;
  rec.metrics.fill(kNan);
  return rec;
}

std::string Checksum(const RunRecord& r) {
  // What SQLite gives back: NULL for any NaN, and a REAL that is an integer may come back
  // from its integer form, without the sign of a zero.
  RunRecord c = r;
  auto canon = [](double& v) {
    if (std::isnan(v)) v = kNan;
    if (v == 0.0) v = 0.0;
  };
  canon(c.wall_s);
  for (double& v : c.metrics) canon(v);
  for (EventRow& e : c.events) {
    for (double* v : {&e.start_s, &e.duration_s, &e.worst, &e.worst_time_s, &e.link_age_s}) {
      canon(*v);
    }
    for (double& v : e.where_ned_m) canon(v);
    for (double& v : e.where_leader_m) canon(v);
  }
  for (PairRow& p : c.pairs) canon(p.min_m), canon(p.time_s);
  for (ClearanceRow& k : c.clearances) canon(k.min_m), canon(k.time_s), canon(k.inside_s);
  return Fnv1a64(Serialize(c));
}

bool SameBits(const RunRecord& a, const RunRecord& b, std::string* diff) {
  auto report = [&](const std::string& what) {
    if (diff) *diff = what;
    return false;
  };
  if (a.run_id != b.run_id) return report("run_id");
  if (a.status != b.status) return report("status: " + a.status + " vs " + b.status);
  if (a.message != b.message) return report("message");
  if (a.dispersed_json != b.dispersed_json) return report("dispersed values");
  for (std::size_t i = 0; i < a.metrics.size(); ++i) {
    const bool an = std::isnan(a.metrics[i]), bn = std::isnan(b.metrics[i]);
    if (an != bn || (!an && std::memcmp(&a.metrics[i], &b.metrics[i], sizeof(double)) != 0)) {
      return report(std::string(kMetricColumns[i]) + ": " + std::to_string(a.metrics[i]) + " vs " +
                    std::to_string(b.metrics[i]));
    }
  }
  // The rows compare through their exact serialisation (doubles bit for bit).
  auto rows = [](const RunRecord& r, int table) {
    RunRecord only;
    if (table == 0) only.events = r.events;
    if (table == 1) only.pairs = r.pairs;
    if (table == 2) only.clearances = r.clearances;
    return Serialize(only);
  };
  const char* tables[] = {"events", "pairs", "clearances"};
  for (int t = 0; t < 3; ++t) {
    if (rows(a, t) != rows(b, t)) {
      const std::size_t na = t == 0   ? a.events.size()
                             : t == 1 ? a.pairs.size()
                                      : a.clearances.size();
      const std::size_t nb = t == 0   ? b.events.size()
                             : t == 1 ? b.pairs.size()
                                      : b.clearances.size();
      return report(std::string(tables[t]) + ": " + std::to_string(na) + " vs " +
                    std::to_string(nb) + " rows, or their values differ");
    }
  }
  return true;
}

namespace {
void PutString(std::string* out, const std::string& s) {
  const std::uint64_t n = s.size();
  out->append(reinterpret_cast<const char*>(&n), sizeof n);
  out->append(s);
}
bool GetString(const std::string& in, std::size_t* at, std::string* s) {
  std::uint64_t n;
  if (*at + sizeof n > in.size()) return false;
  std::memcpy(&n, in.data() + *at, sizeof n);
  *at += sizeof n;
  if (*at + n > in.size()) return false;
  s->assign(in, *at, n);
  *at += n;
  return true;
}
}  // namespace

template <typename T>
void Put(std::string* out, const T& v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename T>
bool Get(const std::string& in, std::size_t* at, T* v) {
  if (*at + sizeof(T) > in.size()) return false;
  std::memcpy(v, in.data() + *at, sizeof(T));
  *at += sizeof(T);
  return true;
}

std::string Serialize(const RunRecord& r) {
  std::string out;
  const std::int64_t id = r.run_id;
  out.append(reinterpret_cast<const char*>(&id), sizeof id);
  PutString(&out, r.status);
  PutString(&out, r.message);
  PutString(&out, r.dispersed_json);
  out.append(reinterpret_cast<const char*>(&r.wall_s), sizeof r.wall_s);
  out.append(reinterpret_cast<const char*>(r.metrics.data()), sizeof(double) * r.metrics.size());
  Put(&out, static_cast<std::uint64_t>(r.events.size()));
  for (const EventRow& e : r.events) {
    PutString(&out, e.kind);
    Put(&out, e.a);
    Put(&out, e.b);
    PutString(&out, e.object);
    for (double v : {e.start_s, e.duration_s, e.worst, e.worst_time_s, e.link_age_s}) Put(&out, v);
    Put(&out, e.where_ned_m);
    Put(&out, e.where_leader_m);
    PutString(&out, e.phase);
    PutString(&out, e.phase_object);
    const std::uint8_t flags = e.leader_inside | e.slot_inside << 1 | e.link_stale << 2 |
                               e.link_dropped << 3 | e.saturated << 4 | e.leader_turning << 5;
    Put(&out, flags);
  }
  Put(&out, static_cast<std::uint64_t>(r.pairs.size()));
  for (const PairRow& p : r.pairs) {
    Put(&out, p.a);
    Put(&out, p.b);
    Put(&out, p.min_m);
    Put(&out, p.time_s);
  }
  Put(&out, static_cast<std::uint64_t>(r.clearances.size()));
  for (const ClearanceRow& c : r.clearances) {
    Put(&out, c.aircraft);
    Put(&out, static_cast<std::uint8_t>(c.zone));
    PutString(&out, c.object);
    Put(&out, c.min_m);
    Put(&out, c.time_s);
    Put(&out, c.inside_s);
  }
  return out;
}

bool Deserialize(const std::string& in, RunRecord* r) {
  std::size_t at = 0;
  std::int64_t id;
  if (in.size() < sizeof id) return false;
  std::memcpy(&id, in.data(), sizeof id);
  at += sizeof id;
  r->run_id = static_cast<long>(id);
  if (!GetString(in, &at, &r->status) || !GetString(in, &at, &r->message) ||
      !GetString(in, &at, &r->dispersed_json)) {
    return false;
  }
  if (!Get(in, &at, &r->wall_s) || !Get(in, &at, &r->metrics)) return false;
  // Counts are bounded by what the buffer can hold, so a corrupt count cannot allocate.
  std::uint64_t n = 0;
  if (!Get(in, &at, &n) || n > in.size()) return false;
  r->events.assign(n, EventRow{});
  for (EventRow& e : r->events) {
    std::uint8_t flags = 0;
    if (!GetString(in, &at, &e.kind) || !Get(in, &at, &e.a) || !Get(in, &at, &e.b) ||
        !GetString(in, &at, &e.object) || !Get(in, &at, &e.start_s) ||
        !Get(in, &at, &e.duration_s) || !Get(in, &at, &e.worst) || !Get(in, &at, &e.worst_time_s) ||
        !Get(in, &at, &e.link_age_s) || !Get(in, &at, &e.where_ned_m) ||
        !Get(in, &at, &e.where_leader_m) || !GetString(in, &at, &e.phase) ||
        !GetString(in, &at, &e.phase_object) || !Get(in, &at, &flags)) {
      return false;
    }
    e.leader_inside = flags & 1;
    e.slot_inside = flags & 2;
    e.link_stale = flags & 4;
    e.link_dropped = flags & 8;
    e.saturated = flags & 16;
    e.leader_turning = flags & 32;
  }
  if (!Get(in, &at, &n) || n > in.size()) return false;
  r->pairs.assign(n, PairRow{});
  for (PairRow& p : r->pairs) {
    if (!Get(in, &at, &p.a) || !Get(in, &at, &p.b) || !Get(in, &at, &p.min_m) ||
        !Get(in, &at, &p.time_s)) {
      return false;
    }
  }
  if (!Get(in, &at, &n) || n > in.size()) return false;
  r->clearances.assign(n, ClearanceRow{});
  for (ClearanceRow& c : r->clearances) {
    std::uint8_t zone = 0;
    if (!Get(in, &at, &c.aircraft) || !Get(in, &at, &zone) || !GetString(in, &at, &c.object) ||
        !Get(in, &at, &c.min_m) || !Get(in, &at, &c.time_s) || !Get(in, &at, &c.inside_s)) {
      return false;
    }
    c.zone = zone != 0;
  }
  return at == in.size();
}

std::string SerializeBatch(const std::vector<RunRecord>& records) {
  std::string out;
  for (const RunRecord& r : records) {
    const std::string one = Serialize(r);
    std::uint64_t n = one.size();
    for (int i = 0; i < 8; ++i, n >>= 8) out.push_back(static_cast<char>(n & 0xff));
    out += one;
  }
  return out;
}

bool DeserializeBatch(const std::string& in, std::vector<RunRecord>* out) {
  out->clear();
  for (std::size_t at = 0; at < in.size();) {
    if (in.size() - at < 8) return false;
    std::uint64_t n = 0;
    for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(in[at + i]);
    at += 8;
    if (n > in.size() - at) return false;
    RunRecord r;
    if (!Deserialize(in.substr(at, n), &r)) return false;
    out->push_back(std::move(r));
    at += n;
  }
  return true;
}

}  // namespace wingman::mc
