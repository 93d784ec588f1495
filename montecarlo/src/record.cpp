#include "wingman/mc/record.h"

#include "wingman/mc/campaign.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <variant>

namespace wingman::mc {

namespace {
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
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
  for (const Event& e : m.events) rec.events.push_back(EventRowOf(s.world, m, e));
  for (const PairSeparation& p : m.pairs) {
    rec.pairs.push_back({p.a, p.b, WhoLabel(p.a, p.b), p.min_m, p.time_s});
  }
  for (const AircraftClearance& c : m.clearances) {
    rec.clearances.push_back({c.aircraft, AircraftLabel(c.aircraft), c.zone ? "zone" : "obstacle",
                              object_name(c.zone, c.object), c.min_m, c.time_s, c.inside_s});
  }
  for (const FormationReach& f : m.formations) {
    FormationRow row;
    row.shape = f.shape;
    row.commanded_s = f.commanded_s;
    row.reached_after_s = f.reached_after_s.value_or(kNan);
    for (std::size_t k = 0; k < f.assignment.size(); ++k) {
      row.assignment += (k ? " " : "") + std::to_string(f.assignment[k] + 1);
    }
    rec.formations.push_back(row);
  }
  for (const Exposure& e : m.exposure) rec.exposure.push_back(ExposureRowOf(e));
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
  ForEachTable([&](const auto& table) {
    for (auto& row : c.*table.rows) {
      for (const auto& col : table.columns) {
        std::visit(
            [&](auto member) {
              if constexpr (std::is_same_v<decltype(row.*member), double&>) canon(row.*member);
            },
            col.member);
      }
    }
  });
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
  std::string differ;
  ForEachTable([&](const auto& table) {
    if (!differ.empty()) return;
    RunRecord only_a, only_b;
    only_a.*table.rows = a.*table.rows;
    only_b.*table.rows = b.*table.rows;
    if (Serialize(only_a) != Serialize(only_b)) {
      differ = std::string(table.name) + ": " + std::to_string((a.*table.rows).size()) + " vs " +
               std::to_string((b.*table.rows).size()) + " rows, or their values differ";
    }
  });
  if (!differ.empty()) return report(differ);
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

void PutField(std::string* out, const std::string& v) { PutString(out, v); }
void PutField(std::string* out, int v) { Put(out, v); }
void PutField(std::string* out, double v) { Put(out, v); }
void PutField(std::string* out, bool v) { Put(out, static_cast<std::uint8_t>(v)); }
bool GetField(const std::string& in, std::size_t* at, std::string* v) {
  return GetString(in, at, v);
}
bool GetField(const std::string& in, std::size_t* at, int* v) { return Get(in, at, v); }
bool GetField(const std::string& in, std::size_t* at, double* v) { return Get(in, at, v); }
bool GetField(const std::string& in, std::size_t* at, bool* v) {
  std::uint8_t b = 0;
  if (!Get(in, at, &b)) return false;
  *v = b != 0;
  return true;
}
}  // namespace

std::string Serialize(const RunRecord& r) {
  std::string out;
  const std::int64_t id = r.run_id;
  out.append(reinterpret_cast<const char*>(&id), sizeof id);
  PutString(&out, r.status);
  PutString(&out, r.message);
  PutString(&out, r.dispersed_json);
  out.append(reinterpret_cast<const char*>(&r.wall_s), sizeof r.wall_s);
  out.append(reinterpret_cast<const char*>(r.metrics.data()), sizeof(double) * r.metrics.size());
  ForEachTable([&](const auto& table) {
    Put(&out, static_cast<std::uint64_t>((r.*table.rows).size()));
    for (const auto& row : r.*table.rows) {
      for (const auto& col : table.columns) {
        std::visit([&](auto member) { PutField(&out, row.*member); }, col.member);
      }
    }
  });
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
  bool ok = true;
  ForEachTable([&](const auto& table) {
    std::uint64_t n = 0;
    if (!ok || !Get(in, &at, &n) || n > in.size()) {
      ok = false;
      return;
    }
    auto& rows = r->*table.rows;
    rows.assign(n, {});
    for (auto& row : rows) {
      for (const auto& col : table.columns) {
        std::visit([&](auto member) { ok = ok && GetField(in, &at, &(row.*member)); }, col.member);
      }
    }
  });
  if (!ok) return false;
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
