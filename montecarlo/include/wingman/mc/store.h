#pragma once
/// The campaign store: one SQLite file per campaign (WAL), holding the exact campaign and
/// scenario texts, their hash, the seed, the generator, the code version and host, and one
/// row per run. Existing files are never overwritten or deleted.

#include <sys/types.h>

#include <atomic>
#include <condition_variable>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "wingman/mc/record.h"

struct sqlite3;

namespace wingman::mc {

/// The store layout this code writes and reads (meta `schema_version`): 2 adds the events,
/// pairs and clearances tables; 3 the formations table, the formation_unreached events and
/// the events' `final`, `sensed_s`, `avoidable` and `sensed_too_late` columns; 4 the exposure
/// table; 5 the events' `avoiding_s` and `avoiding` (the record schema, record.h). Other
/// versions are refused with what to do.
inline constexpr const char* kStoreSchemaVersion = "5";

class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A write the store could not take, from the machine rather than from wingman: the disk (or
/// the store's size limit) is full, an I/O error, a file system that became read-only, or the
/// store removed or replaced under its writer. Rows committed before it stay (but with
/// kRemoved, where they went with the file). Writers stop at once and exit kExitStoreFault.
class StoreWriteError : public StoreError {
 public:
  enum class Cause { kDiskFull, kIoError, kReadOnly, kRemoved };
  StoreWriteError(Cause cause, const std::string& message, bool explained = false)
      : StoreError(message), cause_(cause), explained_(explained) {}
  [[nodiscard]] Cause cause() const { return cause_; }
  /// Says already what is stored and how to resume (RethrowStoreFault's).
  [[nodiscard]] bool explained() const { return explained_; }

 private:
  Cause cause_;
  bool explained_;
};

/// The StoreWriteError of an output file (an export, a JUnit file, a tuning result) that the
/// system refused with errno `err`: "cannot write FILE (No space left on device)".
[[nodiscard]] StoreWriteError OutputFault(const std::string& path, int err);

/// Exit status of a command stopped by a StoreWriteError (docs/MONTECARLO.md, "Exit status").
inline constexpr int kExitStoreFault = 4;

/// What to tell the user of a write fault on `path` when `stored` runs are stored there:
/// `disk full: 496 runs are stored in FILE; free space and run the same command to resume`,
/// then the system's own words.
[[nodiscard]] std::string StoreFaultMessage(const StoreWriteError& e, const std::string& path,
                                            long stored);

/// The one writer of a store: an exclusive lock (flock) on `STORE-writer`, which holds the
/// holder's process id, host and start time. A second writer of the same store is refused at
/// once with the holder's; readers take no lock. The lock goes with its process, however
/// that ends (a SIGKILL included), so a killed campaign resumes without clean-up; the file
/// stays, empty.
class WriterLock {
 public:
  /// Takes the lock of the store at `store_path` or throws StoreError naming the holder.
  explicit WriterLock(const std::string& store_path);
  WriterLock(WriterLock&& o) noexcept;
  WriterLock& operator=(WriterLock&&) = delete;
  WriterLock(const WriterLock&) = delete;
  ~WriterLock();
  /// In a child forked without exec: closes the child's copy, so that the lock goes with
  /// the parent (a flock is held while any descriptor of its open file stays open).
  void CloseInChild() const;

 private:
  int fd_{-1};
  std::string path_;
};

/// A store opened by one process. Not thread-safe: one writer (see StoreWriter).
class Store {
 public:
  /// Creates `path` (it must not exist) with the given metadata, as its one writer (the lock
  /// is taken first when not given).
  static Store Create(const std::string& path, const std::map<std::string, std::string>& meta);
  static Store Create(const std::string& path, const std::map<std::string, std::string>& meta,
                      WriterLock lock);
  /// Opens an existing store after SQLite's quick_check; throws StoreError for a damaged
  /// file, another store schema, or a file that is not a campaign store. Opened to write, it
  /// holds the store's WriterLock (taken here when not given).
  static Store Open(const std::string& path, bool read_only);
  static Store Open(const std::string& path, WriterLock lock);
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
  /// Writes rows in one transaction (a re-run replaces the row of its id). Throws
  /// StoreWriteError when the machine refuses the write (nothing of `rows` is then stored)
  /// or when the file at the store's path is no longer the one opened.
  void Write(const std::vector<RunRecord>& rows);
  /// The number of stored runs.
  [[nodiscard]] long Count() const;
  /// In a child forked without exec (an isolated run): lets the writer lock go with the
  /// parent (WriterLock::CloseInChild).
  void CloseLockInChild() const {
    if (lock_) lock_->CloseInChild();
  }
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
  static Store OpenFile(const std::string& path, bool read_only);
  static Store OpenChecked(const std::string& path, std::optional<WriterLock> lock);
  static void CreateSchema(Store& s, const std::map<std::string, std::string>& meta);
  void Exec(const std::string& sql) const;
  /// Throws StoreWriteError(kRemoved) when `path_` no longer names the file opened.
  void CheckInPlace() const;
  sqlite3* db_{nullptr};
  std::string path_;
  dev_t dev_{0};
  ino_t ino_{0};
  std::optional<WriterLock> lock_;  ///< a writer's; released after the database is closed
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
  /// True once a write failed: what is pushed after it is dropped, and producers should stop.
  [[nodiscard]] bool failed() const { return failed_.load(); }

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
  std::atomic<bool> failed_{false};
  std::exception_ptr error_;
  std::thread thread_;
};

}  // namespace wingman::mc
