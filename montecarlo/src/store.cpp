#include "wingman/mc/store.h"

#include <sqlite3.h>
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <limits>

namespace wingman::mc {
namespace {

std::string Err(sqlite3* db, const std::string& what) {
  return what + ": " + (db ? sqlite3_errmsg(db) : "out of memory");
}

/// RAII statement.
class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st_, nullptr) != SQLITE_OK) {
      throw StoreError(Err(db, "preparing '" + sql + "'"));
    }
  }
  ~Statement() { sqlite3_finalize(st_); }
  sqlite3_stmt* get() { return st_; }
  bool Step() {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw StoreError(Err(db_, "executing a statement"));
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* st_{nullptr};
};

std::string Text(sqlite3_stmt* st, int col) {
  const unsigned char* t = sqlite3_column_text(st, col);
  return t ? reinterpret_cast<const char*>(t) : "";
}

double Real(sqlite3_stmt* st, int col) {
  return sqlite3_column_type(st, col) == SQLITE_NULL ? std::numeric_limits<double>::quiet_NaN()
                                                     : sqlite3_column_double(st, col);
}

std::string SelectRuns() {
  std::string sql = "SELECT run_id, status, message, wall_s, dispersed";
  for (const char* c : kMetricColumns) sql += std::string(", ") + c;
  return sql + " FROM runs";
}

RunRecord FromRow(sqlite3_stmt* st) {
  RunRecord r;
  r.run_id = static_cast<long>(sqlite3_column_int64(st, 0));
  r.status = Text(st, 1);
  r.message = Text(st, 2);
  r.wall_s = Real(st, 3);
  r.dispersed_json = Text(st, 4);
  for (std::size_t i = 0; i < kMetricColumns.size(); ++i)
    r.metrics[i] = Real(st, 5 + static_cast<int>(i));
  return r;
}

sqlite3* OpenDb(const std::string& path, int flags) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, flags, nullptr) != SQLITE_OK) {
    const std::string msg = Err(db, "cannot open the store " + path);
    sqlite3_close(db);
    throw StoreError(msg);
  }
  sqlite3_busy_timeout(db, 10000);
  // A bounded page cache (SQLite's default is 2 MB): the runner appends rows in run-id order,
  // touching only the right edge of the table's B-tree, and readers scan it once, so 256 KiB
  // (64 pages; a 256-row batch dirties about 10) keeps the memory of a campaign flat in its
  // number of runs.
  if (sqlite3_exec(db, "PRAGMA cache_size=-256", nullptr, nullptr, nullptr) != SQLITE_OK) {
    const std::string msg = Err(db, "cannot configure the store " + path);
    sqlite3_close(db);
    throw StoreError(msg);
  }
  return db;
}

}  // namespace

Store::Store(Store&& o) noexcept : db_(o.db_), path_(std::move(o.path_)) { o.db_ = nullptr; }

Store::~Store() {
  if (db_) sqlite3_close(db_);
}

void Store::Exec(const std::string& sql) const {
  char* msg = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &msg) != SQLITE_OK) {
    const std::string m = msg ? msg : "unknown error";
    sqlite3_free(msg);
    throw StoreError(path_ + ": " + m + " (in '" + sql.substr(0, 60) + "')");
  }
}

Store Store::Create(const std::string& path, const std::map<std::string, std::string>& meta) {
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) {
    throw StoreError(path + " exists already; wingman never overwrites a store");
  }
  Store s(OpenDb(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE), path);
  s.Exec("PRAGMA journal_mode=WAL");
  s.Exec("PRAGMA synchronous=NORMAL");
  std::string runs =
      "CREATE TABLE runs(run_id INTEGER PRIMARY KEY, status TEXT NOT NULL, message TEXT NOT "
      "NULL, wall_s REAL, dispersed TEXT NOT NULL";
  for (const char* c : kMetricColumns) runs += std::string(", ") + c + " REAL";
  runs += ")";
  s.Exec("BEGIN");
  s.Exec("CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL)");
  s.Exec(runs);
  for (const auto& [k, v] : meta) s.SetMeta(k, v);
  s.Exec("COMMIT");
  return s;
}

Store Store::Open(const std::string& path, bool read_only) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw StoreError(path + ": no such store");
  Store s(OpenDb(path, read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE), path);
  try {
    const auto meta = s.Meta();
    if (!meta.count("format") || meta.at("format").rfind("wingman-campaign", 0) != 0) {
      throw StoreError(path + ": not a wingman campaign store");
    }
  } catch (const StoreError&) {
    throw StoreError(path + ": not a wingman campaign store");
  }
  if (!read_only) s.Exec("PRAGMA synchronous=NORMAL");
  return s;
}

std::map<std::string, std::string> Store::Meta() const {
  std::map<std::string, std::string> out;
  Statement st(db_, "SELECT key, value FROM meta");
  while (st.Step()) out[Text(st.get(), 0)] = Text(st.get(), 1);
  return out;
}

void Store::SetMeta(const std::string& key, const std::string& value) {
  Statement st(db_, "INSERT OR REPLACE INTO meta(key, value) VALUES(?, ?)");
  sqlite3_bind_text(st.get(), 1, key.c_str(), -1, SQLITE_TRANSIENT);
  sqlite3_bind_text(st.get(), 2, value.c_str(), -1, SQLITE_TRANSIENT);
  st.Step();
}

std::map<long, std::string> Store::Statuses() const {
  std::map<long, std::string> out;
  Statement st(db_, "SELECT run_id, status FROM runs ORDER BY run_id");
  while (st.Step()) out[static_cast<long>(sqlite3_column_int64(st.get(), 0))] = Text(st.get(), 1);
  return out;
}

void Store::ForEachStatus(const std::function<void(long, const std::string&)>& f) const {
  Statement st(db_, "SELECT run_id, status FROM runs ORDER BY run_id");
  while (st.Step()) f(static_cast<long>(sqlite3_column_int64(st.get(), 0)), Text(st.get(), 1));
}

bool Store::Has(long run_id) const {
  Statement st(db_, "SELECT 1 FROM runs WHERE run_id = ?");
  sqlite3_bind_int64(st.get(), 1, run_id);
  return st.Step();
}

void Store::Write(const std::vector<RunRecord>& rows) {
  if (rows.empty()) return;
  std::string sql = "INSERT OR REPLACE INTO runs(run_id, status, message, wall_s, dispersed";
  std::string qs = "?, ?, ?, ?, ?";
  for (const char* c : kMetricColumns) {
    sql += std::string(", ") + c;
    qs += ", ?";
  }
  sql += ") VALUES(" + qs + ")";
  Exec("BEGIN IMMEDIATE");
  try {
    Statement st(db_, sql);
    for (const RunRecord& r : rows) {
      sqlite3_reset(st.get());
      sqlite3_bind_int64(st.get(), 1, r.run_id);
      sqlite3_bind_text(st.get(), 2, r.status.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_bind_text(st.get(), 3, r.message.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_bind_double(st.get(), 4, r.wall_s);
      sqlite3_bind_text(st.get(), 5, r.dispersed_json.c_str(), -1, SQLITE_TRANSIENT);
      for (std::size_t i = 0; i < r.metrics.size(); ++i) {
        const int col = 6 + static_cast<int>(i);
        if (std::isnan(r.metrics[i])) {
          sqlite3_bind_null(st.get(), col);
        } else {
          sqlite3_bind_double(st.get(), col, r.metrics[i]);
        }
      }
      st.Step();
    }
  } catch (...) {
    Exec("ROLLBACK");
    throw;
  }
  Exec("COMMIT");
}

void Store::ForEach(const std::function<void(const RunRecord&)>& f) const {
  Statement st(db_, SelectRuns() + " ORDER BY run_id");
  while (st.Step()) f(FromRow(st.get()));
}

std::vector<RunRecord> Store::ReadAll() const {
  std::vector<RunRecord> out;
  ForEach([&](const RunRecord& r) { out.push_back(r); });
  return out;
}

bool Store::Read(long run_id, RunRecord* out) const {
  Statement st(db_, SelectRuns() + " WHERE run_id = ?");
  sqlite3_bind_int64(st.get(), 1, run_id);
  if (!st.Step()) return false;
  *out = FromRow(st.get());
  return true;
}

StoreWriter::StoreWriter(Store& store, int batch, double max_delay_s)
    : store_(store), batch_(batch), max_delay_s_(max_delay_s), thread_([this] { Loop(); }) {}

StoreWriter::~StoreWriter() {
  try {
    Close();
  } catch (...) {  // a destructor must not throw; Close() reports the error to callers
  }
}

void StoreWriter::Push(RunRecord r) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    queue_.push_back(std::move(r));
  }
  cv_.notify_one();
}

void StoreWriter::Close() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closing_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
  if (!error_.empty()) throw StoreError(error_);
}

void StoreWriter::Loop() {
  std::vector<RunRecord> batch;
  for (;;) {
    bool done;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait_for(lock, std::chrono::duration<double>(max_delay_s_),
                   [&] { return closing_ || static_cast<int>(queue_.size()) >= batch_; });
      batch.swap(queue_);
      done = closing_ && batch.empty();
    }
    if (!batch.empty() && error_.empty()) {
      try {
        store_.Write(batch);
        written_ += static_cast<long>(batch.size());
      } catch (const std::exception& e) {
        error_ = e.what();
      }
    }
    batch.clear();
    if (done) return;
  }
}

}  // namespace wingman::mc
