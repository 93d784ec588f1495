#pragma once
/// The campaign store: one SQLite file per campaign (WAL), holding the exact campaign and
/// scenario texts, their hash, the seed, the generator, the code version and host, and one
/// row per run. Existing files are never overwritten or deleted.

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "wingman/mc/record.h"

struct sqlite3;

namespace wingman::mc {

/// The store layout this code writes and reads (meta `schema_version`): 2 adds the events,
/// pairs and clearances tables. Other versions are refused with what to do.
inline constexpr const char* kStoreSchemaVersion = "2";

class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A store opened by one process. Not thread-safe: one writer (see StoreWriter).
class Store {
 public:
  /// Creates `path` (it must not exist) with the given metadata.
  static Store Create(const std::string& path, const std::map<std::string, std::string>& meta);
  /// Opens an existing store after SQLite's quick_check; throws StoreError for a damaged
  /// file, another store schema, or a file that is not a campaign store.
  static Store Open(const std::string& path, bool read_only);
  /// True for a regular file that holds nothing: empty, or an SQLite file without tables
  /// (what a kill during the creation of a store by an older wingman left behind).
  static bool HoldsNothing(const std::string& path);
  Store(Store&& o) noexcept;
  Store& operator=(Store&&) = delete;
  Store(const Store&) = delete;
  ~Store();

  [[nodiscard]] std::map<std::string, std::string> Meta() const;
  void SetMeta(const std::string& key, const std::string& value);
  /// Run id -> status of every stored row.
  [[nodiscard]] std::map<long, std::string> Statuses() const;
  /// Streams (run id, status) of every stored row in run-id order, without holding them; `f`
  /// must not write to this store.
  void ForEachStatus(const std::function<void(long, const std::string&)>& f) const;
  /// True when a row for `run_id` is stored.
  [[nodiscard]] bool Has(long run_id) const;
  /// Writes rows in one transaction (a re-run replaces the row of its id).
  void Write(const std::vector<RunRecord>& rows);
  /// Every row in run-id order.
  void ForEach(const std::function<void(const RunRecord&)>& f) const;
  [[nodiscard]] std::vector<RunRecord> ReadAll() const;
  /// Reads one run; false when it is not stored. Every read checks the rows' checksums and
  /// throws StoreError naming the runs that do not match (ForEach after the others).
  [[nodiscard]] bool Read(long run_id, RunRecord* out) const;
  /// Reads every row and checks its checksum; returns the number of rows.
  long Verify() const;
  const std::string& path() const { return path_; }

 private:
  Store(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  static void CreateSchema(Store& s, const std::map<std::string, std::string>& meta);
  void Exec(const std::string& sql) const;
  sqlite3* db_{nullptr};
  std::string path_;
};

/// One writer thread fed by a queue; rows are committed in batches (every `batch` rows or
/// `max_delay_s`), so a kill loses at most the last uncommitted batch.
class StoreWriter {
 public:
  StoreWriter(Store& store, int batch = 256, double max_delay_s = 1.0);
  ~StoreWriter();
  void Push(RunRecord r);
  /// Flushes everything pushed so far and stops the thread. Rethrows a write error.
  void Close();
  [[nodiscard]] long written() const { return written_.load(); }

 private:
  void Loop();
  Store& store_;
  int batch_;
  double max_delay_s_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<RunRecord> queue_;
  bool closing_{false};
  std::atomic<long> written_{0};
  std::string error_;
  std::thread thread_;
};

}  // namespace wingman::mc
