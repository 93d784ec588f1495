#include "wingman/mc/store.h"

#include "wingman/mc/campaign.h"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <limits>
#include <memory>
#include <type_traits>
#include <variant>

namespace wingman::mc {
namespace {

std::string Err(sqlite3* db, const std::string& what) {
  return what + ": " + (db ? sqlite3_errmsg(db) : "out of memory");
}

/// Throws the error of the SQLite call that just failed on `db`: a StoreWriteError when the
/// machine refused a write (the disk or the store's size limit full, an I/O error, a file
/// system become read-only), with the system's words; a StoreError otherwise.
[[noreturn]] void ThrowSqlite(sqlite3* db, const std::string& what) {
  using Cause = StoreWriteError::Cause;
  const int code = db ? sqlite3_errcode(db) : SQLITE_NOMEM;
  std::string msg = Err(db, what);
  if (db && sqlite3_extended_errcode(db) == SQLITE_READONLY_DBMOVED) {
    throw StoreWriteError(Cause::kRemoved, msg);  // SQLite saw the file go from its path
  }
  // A reader's error is not a refused write (exit 2, not 4), whatever its code.
  if ((code != SQLITE_FULL && code != SQLITE_IOERR && code != SQLITE_READONLY) ||
      (db && sqlite3_db_readonly(db, "main") == 1)) {
    throw StoreError(msg);
  }
  const int sys = sqlite3_system_errno(db);  // the failed system call's, for these codes
  if (sys) msg += std::string(" (") + std::strerror(sys) + ")";
  if (code == SQLITE_FULL || sys == ENOSPC || sys == EDQUOT) {
    throw StoreWriteError(Cause::kDiskFull, msg);
  }
  if (code == SQLITE_READONLY || sys == EROFS) throw StoreWriteError(Cause::kReadOnly, msg);
  throw StoreWriteError(Cause::kIoError, msg);
}

/// RAII statement.
class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st_, nullptr) != SQLITE_OK) {
      ThrowSqlite(db, "preparing '" + sql + "'");
    }
  }
  ~Statement() { sqlite3_finalize(st_); }
  sqlite3_stmt* get() { return st_; }
  bool Step() {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    ThrowSqlite(db_, "executing a statement");
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* st_{nullptr};
};

/// One snapshot for a read of several statements. Without it, a scan that ends before the
/// others ends its read, and a writer's commit before the next step shows a run without its
/// events (a false checksum failure). Declared before the statements, so they go first.
class ReadTransaction {
 public:
  explicit ReadTransaction(sqlite3* db) : db_(db) {
    if (!sqlite3_get_autocommit(db_)) return;  // inside a transaction already
    if (sqlite3_exec(db_, "BEGIN", nullptr, nullptr, nullptr) != SQLITE_OK) {
      ThrowSqlite(db_, "beginning a read");
    }
    owned_ = true;
  }
  ~ReadTransaction() {
    if (owned_ && sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr) != SQLITE_OK) {
      sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);  // never left open
    }
  }
  ReadTransaction(const ReadTransaction&) = delete;
  ReadTransaction& operator=(const ReadTransaction&) = delete;

 private:
  sqlite3* db_;
  bool owned_{false};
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
  std::string sql = "SELECT run_id, status, message, wall_s, dispersed, checksum";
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
    r.metrics[i] = Real(st, 6 + static_cast<int>(i));
  return r;
}

/// Of every meta row but the times of the last start and finish, which resumes rewrite.
std::string MetaChecksum(const std::map<std::string, std::string>& meta) {
  std::string all;
  for (const auto& [k, v] : meta) {
    if (k.rfind("last_", 0) == 0 || k == "meta_checksum") continue;
    all += k + '\0' + v + '\0';
  }
  return Fnv1a64(all);
}

/// Throws naming the runs whose stored values no longer match their checksums.
void RefuseDamagedRuns(const std::string& path, const std::vector<long>& bad) {
  if (bad.empty()) return;
  std::string ids;
  for (std::size_t i = 0; i < bad.size() && i < 20; ++i) {
    ids += (i ? ", " : "") + std::to_string(bad[i]);
  }
  if (bad.size() > 20) ids += " ... (" + std::to_string(bad.size()) + " in all)";
  throw StoreError(path + ": the stored values of run" + (bad.size() > 1 ? "s " : " ") + ids +
                   " do not match their checksum" + (bad.size() > 1 ? "s" : "") +
                   " (changed after they were written); nothing is computed on them. Run them "
                   "again: delete those rows (sqlite3 FILE.db \"DELETE FROM runs WHERE run_id "
                   "IN (...)\") and resume the campaign");
}

// The child tables (the record schema's ForEachTable): one row per event, per pair, per
// (aircraft, object) and per commanded shape of a run, keyed by (run_id, seq).
void BindReal(sqlite3_stmt* st, int col, double v) {
  if (std::isnan(v)) {
    sqlite3_bind_null(st, col);
  } else {
    sqlite3_bind_double(st, col, v);
  }
}
void BindText(sqlite3_stmt* st, int col, const std::string& v) {
  sqlite3_bind_text(st, col, v.c_str(), -1, SQLITE_TRANSIENT);
}

std::string Placeholders(const char* columns) {
  std::string q = "?";
  for (const char* c = columns; *c; ++c) {
    if (*c == ',') q += ", ?";
  }
  return q;
}

template <typename Row>
std::string ColumnNames(const Table<Row>& t) {
  std::string names = "run_id, seq";
  for (const Column<Row>& c : t.columns) names += std::string(", ") + c.name;
  return names;
}

template <typename Row>
std::string CreateTableSql(const Table<Row>& t) {
  std::string sql =
      std::string("CREATE TABLE ") + t.name + "(run_id INTEGER NOT NULL, seq INTEGER NOT NULL";
  for (const Column<Row>& c : t.columns) {
    const char* type = std::visit(
        [](auto member) {
          using T = std::remove_cvref_t<decltype(std::declval<Row&>().*member)>;
          return std::is_same_v<T, double>        ? "REAL"
                 : std::is_same_v<T, std::string> ? "TEXT"
                                                  : "INTEGER";
        },
        c.member);
    sql += std::string(", ") + c.name + " " + type;
  }
  return sql + ", PRIMARY KEY(run_id, seq))";
}

void BindField(sqlite3_stmt* q, int col, const std::string& v, bool nullable) {
  if (nullable && v.empty()) {
    sqlite3_bind_null(q, col);
  } else {
    BindText(q, col, v);
  }
}
void BindField(sqlite3_stmt* q, int col, int v, bool nullable) {
  if (nullable && v < 0) {
    sqlite3_bind_null(q, col);
  } else {
    sqlite3_bind_int(q, col, v);
  }
}
void BindField(sqlite3_stmt* q, int col, double v, bool) { BindReal(q, col, v); }
void BindField(sqlite3_stmt* q, int col, bool v, bool) { sqlite3_bind_int(q, col, v); }
void LoadField(sqlite3_stmt* st, int col, std::string* v) { *v = Text(st, col); }
void LoadField(sqlite3_stmt* st, int col, int* v) {
  *v = sqlite3_column_type(st, col) == SQLITE_NULL ? -1 : sqlite3_column_int(st, col);
}
void LoadField(sqlite3_stmt* st, int col, double* v) { *v = Real(st, col); }
void LoadField(sqlite3_stmt* st, int col, bool* v) { *v = sqlite3_column_int(st, col) != 0; }

/// One child table's statements for a batch of writes: its rows of a run deleted, then
/// inserted.
class TableWriter {
 public:
  virtual ~TableWriter() = default;
  virtual void Write(const RunRecord& r) = 0;
};

template <typename Row>
class TableWriterOf final : public TableWriter {
 public:
  TableWriterOf(sqlite3* db, const Table<Row>& t)
      : t_(t),
        clear_(db, std::string("DELETE FROM ") + t.name + " WHERE run_id = ?"),
        insert_(db, std::string("INSERT INTO ") + t.name + "(" + ColumnNames(t) + ") VALUES(" +
                        Placeholders(ColumnNames(t).c_str()) + ")") {}
  void Write(const RunRecord& r) override {
    sqlite3_reset(clear_.get());
    sqlite3_bind_int64(clear_.get(), 1, r.run_id);
    clear_.Step();
    const std::vector<Row>& rows = r.*t_.rows;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      sqlite3_stmt* q = insert_.get();
      sqlite3_reset(q);
      sqlite3_bind_int64(q, 1, r.run_id);
      sqlite3_bind_int64(q, 2, static_cast<sqlite3_int64>(i));
      int col = 3;
      for (const Column<Row>& c : t_.columns) {
        std::visit([&](auto member) { BindField(q, col, rows[i].*member, c.nullable); }, c.member);
        ++col;
      }
      insert_.Step();
    }
  }

 private:
  Table<Row> t_;
  Statement clear_, insert_;
};

/// One child table read in (run_id, seq) order, the rows of one run at a time (`where` empty),
/// or those of one run (`where` "WHERE run_id = ?", bound by the caller through get()).
class TableScan {
 public:
  virtual ~TableScan() = default;
  /// Appends the scan's rows of run r (skipping rows of earlier runs, which have no run).
  virtual void Fill(RunRecord* r) = 0;
  virtual sqlite3_stmt* get() = 0;
};

template <typename Row>
class TableScanOf final : public TableScan {
 public:
  TableScanOf(sqlite3* db, const Table<Row>& t, const std::string& where)
      : t_(t),
        st_(db, "SELECT " + ColumnNames(t) + " FROM " + t.name + " " + where +
                    " ORDER BY run_id, seq") {}
  void Fill(RunRecord* r) override {
    if (!started_) row_ = st_.Step(), started_ = true;
    auto id = [&] { return static_cast<long>(sqlite3_column_int64(st_.get(), 0)); };
    while (row_ && id() < r->run_id) row_ = st_.Step();
    for (; row_ && id() == r->run_id; row_ = st_.Step()) {
      Row& row = (r->*t_.rows).emplace_back();
      int col = 2;
      for (const Column<Row>& c : t_.columns) {
        std::visit([&](auto member) { LoadField(st_.get(), col, &(row.*member)); }, c.member);
        ++col;
      }
    }
  }
  sqlite3_stmt* get() override { return st_.get(); }

 private:
  Table<Row> t_;
  Statement st_;
  bool started_{false}, row_{false};
};

std::vector<std::unique_ptr<TableScan>> Scans(sqlite3* db, const std::string& where) {
  std::vector<std::unique_ptr<TableScan>> out;
  ForEachTable([&](const auto& t) {
    using Row = typename std::remove_cvref_t<decltype(t)>::Row;
    out.push_back(std::make_unique<TableScanOf<Row>>(db, t, where));
  });
  return out;
}

/// True when `path` is on a file system mounted read-only: no process can write the store
/// there, so a reader needs neither SQLite's locks nor its -shm file, which it could not make.
bool OnReadOnlyFileSystem(const std::string& path) {
  struct statvfs fs;
  return ::statvfs(path.c_str(), &fs) == 0 && (fs.f_flag & ST_RDONLY);
}

/// An immutable reader of a store on a read-only file system, where SQLite cannot make the
/// -shm file a WAL reader needs. Refused while a non-empty -wal holds its last writes, which
/// an immutable reader would not see.
sqlite3* OpenImmutable(const std::string& path) {
  struct stat wal;
  if (::stat((path + "-wal").c_str(), &wal) == 0 && wal.st_size > 0) {
    throw StoreError(path + ": its last writes are still in " + path +
                     "-wal, which SQLite cannot fold into the store on a read-only file "
                     "system; copy the store with its -wal file to a writable place and read it "
                     "there");
  }
  std::string uri = "file:";
  for (const char ch : std::filesystem::absolute(path).lexically_normal().string()) {
    if (ch == '%' || ch == '?' || ch == '#') {
      static const char* hex = "0123456789ABCDEF";
      uri += '%';
      uri += hex[static_cast<unsigned char>(ch) >> 4];
      uri += hex[ch & 15];
    } else {
      uri += ch;
    }
  }
  uri += "?immutable=1";
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(uri.c_str(), &db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr) !=
      SQLITE_OK) {
    const std::string msg = Err(db, "cannot open the store " + path);
    sqlite3_close(db);
    throw StoreError(msg);
  }
  return db;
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
    if ((flags & SQLITE_OPEN_READONLY) && OnReadOnlyFileSystem(path)) {
      db = OpenImmutable(path);
      sqlite3_exec(db, "PRAGMA cache_size=-256", nullptr, nullptr, nullptr);
      return db;
    }
    throw StoreError(msg);
  }
  return db;
}

}  // namespace

StoreWriteError OutputFault(const std::string& path, int err) {
  using Cause = StoreWriteError::Cause;
  const Cause cause = err == ENOSPC || err == EDQUOT ? Cause::kDiskFull
                      : err == EROFS                 ? Cause::kReadOnly
                                                     : Cause::kIoError;
  return StoreWriteError(cause, "cannot write " + path + " (" + std::strerror(err) + ")");
}

std::string StoreFaultMessage(const StoreWriteError& e, const std::string& path, long stored) {
  const std::string runs = stored < 0
                               ? "the runs committed before it are"
                               : std::to_string(stored) + (stored == 1 ? " run is" : " runs are");
  switch (e.cause()) {
    case StoreWriteError::Cause::kDiskFull:
      return "disk full: " + runs + " stored in " + path +
             "; free space and run the same command to resume (" + e.what() + ")";
    case StoreWriteError::Cause::kIoError:
      return "I/O error: " + runs + " stored in " + path +
             "; check the device and run the same command to resume (" + e.what() + ")";
    case StoreWriteError::Cause::kReadOnly:
      return "read-only: the file system of " + path + " no longer takes writes; " + runs +
             " stored there; make it writable (or copy the store with its -wal file to a "
             "writable place) and run the same command to resume (" +
             e.what() + ")";
    case StoreWriteError::Cause::kRemoved:
      break;
  }
  return "store removed: " + path +
         " was removed or replaced while this process wrote it, and the runs written into it "
         "went with it; nothing was written to a file now at that path. Run the same command "
         "to fly the campaign again into a new " +
         path;
}

WriterLock::WriterLock(const std::string& store_path) : path_(store_path + "-writer") {
  // The lock file stays in place when its holder ends (an empty file that holds no lock):
  // removing it would let a writer that opened it just before lock a file no longer at the
  // path, beside one that made a new file there.
  const int fd = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    const std::string what = store_path + ": cannot take the store's writer lock " + path_ + " (" +
                             std::strerror(err) + ")";
    if (err == ENOSPC || err == EDQUOT || err == EIO) {
      throw StoreWriteError(OutputFault(path_, err).cause(), what);
    }
    throw StoreError(what + "; a store is written where its writer can create files");
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[512] = {0};
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    ::close(fd);
    if (err != EWOULDBLOCK) {
      throw StoreError(store_path + ": cannot take the store's writer lock " + path_ + " (" +
                       std::strerror(err) + ")");
    }
    const std::string holder = n > 0 ? std::string(buf, static_cast<std::size_t>(n))
                                     : "a process that has not yet said which";
    throw StoreError(store_path + " is being written by " + holder +
                     "; it has one writer at a time (readers read it meanwhile). Wait for it "
                     "to finish, or stop it and run the same command to resume");
  }
  char host[256] = {0};
  if (::gethostname(host, sizeof host - 1) != 0) std::strcpy(host, "unknown");
  const std::time_t t = std::time(nullptr);
  char when[32];
  std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  const std::string me =
      "process " + std::to_string(::getpid()) + " on host " + host + " (since " + when + ")";
  // Who holds it, for the message of a second writer; the lock is the flock, so a file
  // system too full to take these bytes still refuses a second writer.
  (void)!::ftruncate(fd, 0);
  (void)!::pwrite(fd, me.data(), me.size(), 0);
  fd_ = fd;
}

void WriterLock::CloseInChild() const {
  if (fd_ >= 0) ::close(fd_);
}

WriterLock::WriterLock(WriterLock&& o) noexcept : fd_(o.fd_), path_(std::move(o.path_)) {
  o.fd_ = -1;
}

WriterLock::~WriterLock() {
  if (fd_ < 0) return;
  (void)!::ftruncate(fd_, 0);  // no holder named while none holds it
  ::close(fd_);
}

Store::Store(Store&& o) noexcept
    : db_(o.db_), path_(std::move(o.path_)), dev_(o.dev_), ino_(o.ino_), lock_(std::move(o.lock_)) {
  o.db_ = nullptr;
  o.lock_.reset();
}

Store::~Store() {
  if (db_) sqlite3_close(db_);
}

void Store::Exec(const std::string& sql) const {
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr) != SQLITE_OK) {
    ThrowSqlite(db_, path_ + " (in '" + sql.substr(0, 60) + "')");
  }
}

void Store::CheckInPlace() const {
  struct stat st;
  if (::stat(path_.c_str(), &st) != 0 || st.st_dev != dev_ || st.st_ino != ino_) {
    throw StoreWriteError(StoreWriteError::Cause::kRemoved,
                          path_ + " is no longer the file this process opened");
  }
}

Store Store::Create(const std::string& path, const std::map<std::string, std::string>& meta) {
  return Create(path, meta, WriterLock(path));
}

Store Store::Create(const std::string& path, const std::map<std::string, std::string>& meta,
                    WriterLock lock) {
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) {
    throw StoreError(path + " exists already; wingman never overwrites a store");
  }
  // Built whole under a temporary name and linked into place (link() never replaces a file):
  // a kill at any moment leaves either no store or a complete empty one, never a file
  // without tables at `path`.
  const std::string tmp = path + ".creating-" + std::to_string(::getpid());
  ::unlink(tmp.c_str());
  {
    Store s(OpenDb(tmp, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE), tmp);
    try {
      CreateSchema(s, meta);
    } catch (...) {
      ::unlink(tmp.c_str());
      throw;
    }
  }
  if (::link(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw StoreError(err == EEXIST ? path + " exists already; wingman never overwrites a store"
                                   : path + ": cannot create the store: " + std::strerror(err));
  }
  ::unlink(tmp.c_str());
  Store s = OpenFile(path, false);
  s.Exec("PRAGMA synchronous=NORMAL");
  s.lock_.emplace(std::move(lock));
  return s;
}

bool Store::HoldsNothing(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;
  if (st.st_size == 0) return true;
  sqlite3* db = nullptr;
  bool empty = false;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_stmt* q = nullptr;
    if (sqlite3_prepare_v2(db, "SELECT count(*) FROM sqlite_master", -1, &q, nullptr) ==
            SQLITE_OK &&
        sqlite3_step(q) == SQLITE_ROW) {
      empty = sqlite3_column_int64(q, 0) == 0;
    }
    sqlite3_finalize(q);
  }
  sqlite3_close(db);
  return empty;
}

void Store::CreateSchema(Store& s, const std::map<std::string, std::string>& meta) {
  std::string runs =
      "CREATE TABLE runs(run_id INTEGER PRIMARY KEY, status TEXT NOT NULL, message TEXT NOT "
      "NULL, wall_s REAL, dispersed TEXT NOT NULL, checksum TEXT NOT NULL";
  for (const char* c : kMetricColumns) runs += std::string(", ") + c + " REAL";
  runs += ")";
  s.Exec("BEGIN");
  s.Exec("CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL)");
  s.Exec(runs);
  ForEachTable([&](const auto& t) { s.Exec(CreateTableSql(t)); });
  for (const auto& [k, v] : meta) s.SetMeta(k, v);
  s.SetMeta("schema_version", kStoreSchemaVersion);
  s.SetMeta("meta_checksum", MetaChecksum(s.Meta()));
  s.Exec("COMMIT");
  s.Exec("PRAGMA journal_mode=WAL");  // kept in the file: every later connection uses it
}

Store Store::OpenFile(const std::string& path, bool read_only) {
  Store s(OpenDb(path, read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE), path);
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw StoreError(path + ": no such store");
  s.dev_ = st.st_dev;
  s.ino_ = st.st_ino;
  if (!read_only) {
    // A test hook: the store's size limit in pages (SQLite's max_page_count), a disk that
    // fills up at a chosen size without a file system of that size.
    if (const char* pages = std::getenv("WINGMAN_TEST_STORE_MAX_PAGES")) {
      s.Exec("PRAGMA max_page_count=" + std::to_string(std::atol(pages)));
    }
  }
  return s;
}

Store Store::Open(const std::string& path, bool read_only) {
  return read_only ? OpenChecked(path, std::nullopt) : OpenChecked(path, WriterLock(path));
}

Store Store::Open(const std::string& path, WriterLock lock) {
  return OpenChecked(path, std::move(lock));
}

Store Store::OpenChecked(const std::string& path, std::optional<WriterLock> lock) {
  const bool read_only = !lock;
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw StoreError(path + ": no such store");
  Store s = OpenFile(path, read_only);
  if (lock) s.lock_.emplace(std::move(*lock));
  {
    // SQLite's own check of the file's structure: a damaged store is neither resumed nor read.
    std::string problem;
    try {
      Statement q(s.db_, "PRAGMA quick_check(1)");
      if (q.Step()) problem = Text(q.get(), 0);
    } catch (const StoreWriteError&) {
      throw;  // the machine refused (a full disk, say): the store is not damaged
    } catch (const StoreError& e) {
      problem = e.what();
    }
    if (problem != "ok") {
      throw StoreError(
          path + ": SQLite finds the store damaged (quick_check: " + problem +
          "); it is neither resumed nor read. Recover the readable rows into a new file with "
          "'sqlite3 " +
          path +
          " .recover | sqlite3 RECOVERED.db', then 'wingman mc CAMPAIGN "
          "--out RECOVERED.db' runs the missing ones again");
    }
  }
  std::map<std::string, std::string> meta;
  try {
    meta = s.Meta();
  } catch (const StoreWriteError&) {
    throw;
  } catch (const StoreError&) {  // no meta table
  }
  if (!meta.count("format") || meta.at("format").rfind("wingman-campaign", 0) != 0) {
    throw StoreError(path + ": not a wingman campaign store");
  }
  const std::string version = meta.count("schema_version") ? meta.at("schema_version") : "1";
  if (version == kStoreSchemaVersion &&
      (!meta.count("meta_checksum") || meta.at("meta_checksum") != MetaChecksum(meta))) {
    throw StoreError(path +
                     ": its campaign record (the meta table: campaign and scenario texts, seed, "
                     "runs, shard) does not match its checksum; it was changed after the store "
                     "was made, and nothing in it can be trusted to reproduce: fly the campaign "
                     "again into a new file");
  }
  if (version != kStoreSchemaVersion) {
    throw StoreError(
        path + ": written by " +
        (meta.count("wingman_version") ? "wingman " + meta.at("wingman_version")
                                       : "another wingman") +
        " with store schema " + version + "; this wingman reads schema " + kStoreSchemaVersion +
        " (every run's events, pairs, clearances, formations and exposure). Events and exposure "
        "cannot be recovered from run totals, so the store is not migrated: fly the campaign again "
        "into a new file (wingman mc "
        "CAMPAIGN --out NEW.db), or read this one with the wingman that wrote it");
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
  std::string sql =
      "INSERT OR REPLACE INTO runs(run_id, status, message, wall_s, dispersed, checksum";
  std::string qs = "?, ?, ?, ?, ?, ?";
  for (const char* c : kMetricColumns) {
    sql += std::string(", ") + c;
    qs += ", ?";
  }
  sql += ") VALUES(" + qs + ")";
  CheckInPlace();
  Exec("BEGIN IMMEDIATE");
  try {
    Statement st(db_, sql);
    std::vector<std::unique_ptr<TableWriter>> tables;
    ForEachTable([&](const auto& t) {
      using Row = typename std::remove_cvref_t<decltype(t)>::Row;
      tables.push_back(std::make_unique<TableWriterOf<Row>>(db_, t));
    });
    for (const RunRecord& r : rows) {
      for (const std::unique_ptr<TableWriter>& t : tables) t->Write(r);
      sqlite3_reset(st.get());
      sqlite3_bind_int64(st.get(), 1, r.run_id);
      sqlite3_bind_text(st.get(), 2, r.status.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_bind_text(st.get(), 3, r.message.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_bind_double(st.get(), 4, r.wall_s);
      sqlite3_bind_text(st.get(), 5, r.dispersed_json.c_str(), -1, SQLITE_TRANSIENT);
      BindText(st.get(), 6, Checksum(r));
      for (std::size_t i = 0; i < r.metrics.size(); ++i) {
        const int col = 7 + static_cast<int>(i);
        if (std::isnan(r.metrics[i])) {
          sqlite3_bind_null(st.get(), col);
        } else {
          sqlite3_bind_double(st.get(), col, r.metrics[i]);
        }
      }
      st.Step();
    }
    Exec("COMMIT");
  } catch (...) {
    // SQLite may have rolled the transaction back itself (SQLITE_FULL, SQLITE_IOERR): a
    // ROLLBACK then fails with "no transaction is active" and would hide the cause.
    if (!sqlite3_get_autocommit(db_)) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

long Store::Count() const {
  Statement st(db_, "SELECT count(*) FROM runs");
  return st.Step() ? static_cast<long>(sqlite3_column_int64(st.get(), 0)) : 0;
}

void Store::ForEach(const std::function<void(const RunRecord&)>& f) const {
  // A merge of four scans in run-id order: one run's rows in memory at a time.
  const ReadTransaction snapshot(db_);
  Statement st(db_, SelectRuns() + " ORDER BY run_id");
  std::vector<std::unique_ptr<TableScan>> tables = Scans(db_, "");
  std::vector<long> bad;
  while (st.Step()) {
    RunRecord r = FromRow(st.get());
    const std::string stored = Text(st.get(), 5);
    for (const std::unique_ptr<TableScan>& t : tables) t->Fill(&r);
    if (Checksum(r) != stored) {
      bad.push_back(r.run_id);
      continue;
    }
    f(r);
  }
  RefuseDamagedRuns(path_, bad);
}

std::vector<RunRecord> Store::ReadAll() const {
  std::vector<RunRecord> out;
  ForEach([&](const RunRecord& r) { out.push_back(r); });
  return out;
}

bool Store::Read(long run_id, RunRecord* out) const {
  const ReadTransaction snapshot(db_);
  Statement st(db_, SelectRuns() + " WHERE run_id = ?");
  sqlite3_bind_int64(st.get(), 1, run_id);
  if (!st.Step()) return false;
  *out = FromRow(st.get());
  for (const std::unique_ptr<TableScan>& t : Scans(db_, "WHERE run_id = ?")) {
    sqlite3_bind_int64(t->get(), 1, run_id);
    t->Fill(out);
  }
  RefuseDamagedRuns(
      path_, Checksum(*out) == Text(st.get(), 5) ? std::vector<long>{} : std::vector<long>{run_id});
  return true;
}

long Store::Verify() const {
  long rows = 0;
  ForEach([&](const RunRecord&) { ++rows; });
  return rows;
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
  if (error_) std::rethrow_exception(error_);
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
    if (!batch.empty() && !error_) {
      try {
        store_.Write(batch);
        written_ += static_cast<long>(batch.size());
      } catch (...) {
        error_ = std::current_exception();
        failed_ = true;
      }
    }
    batch.clear();
    if (done) return;
  }
}

}  // namespace wingman::mc
