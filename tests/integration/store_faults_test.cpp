// The store under the machine's own faults, injected for real: a store that reaches its size
// limit (SQLite's max_page_count), a file system that fills up and one that is read-only
// (tmpfs in a mount namespace of the test's own), a store removed under its writer, and a
// second writer while readers read.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <regex>
#include <string>

#include "campaign_runs.h"
#include "wingman/mc/store.h"

namespace wingman::mc {
namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The stored-run count a fault message gives ("disk full: 496 runs are stored in FILE"), or -1.
long StoredInMessage(const std::string& msg, const std::string& cause, const std::string& path) {
  std::smatch m;
  const std::regex re(cause + ": ([0-9]+) runs? (is|are) stored in " + path +
                      "; free space and run the same command to resume");
  return std::regex_search(msg, m, re) ? std::stol(m[1]) : -1;
}

/// Starts `wingman mc CAMPAIGN --out STORE --threads N --quiet` with its standard error in
/// `err`; returns its process id.
pid_t StartCampaign(const std::string& camp, const std::string& store, const std::string& err,
                    const char* threads) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 2);
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "mc", camp.c_str(), "--out", store.c_str(), "--threads",
          threads, "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

int ExitOf(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// A directory of its own for a test that mounts a file system in it.
std::string Dir(const std::string& name) {
  const std::string d = TestPath(name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

/// Runs `script` with sh in a mount namespace of its own (as root; otherwise as root of a
/// user namespace), where it may mount a tmpfs that goes when the script ends.
int InMountNamespace(const std::string& script) {
  const std::string unshare = ::geteuid() == 0 ? "unshare --mount" : "unshare -r --mount";
  return Shell(unshare + " sh -c '" + script + "'");
}

TEST(StoreFaults, AStoreAtItsSizeLimitStopsFlyingKeepsItsRowsAndResumesToTheSameBits) {
  const std::string camp = LongCampaign("limit", 2000);
  const std::string whole = Temp("whole.db"), limited = Temp("limited.db"), err = Temp("err");
  auto t0 = Clock::now();
  ASSERT_EQ(Cli("mc " + camp + " --out " + whole + " --threads 2 --quiet >/dev/null"), 0);
  const double whole_s = Since(t0);
  // SQLite's max_page_count: the store cannot grow past 200 pages of 4 KiB (a quarter of the
  // 3.3 MB the campaign needs since the exposure table; a batch of 256 runs takes about 420
  // kB), as on a full disk.
  t0 = Clock::now();
  EXPECT_EQ(Shell("WINGMAN_TEST_STORE_MAX_PAGES=200 " + std::string(WINGMAN_BINARY) + " mc " +
                  camp + " --out " + limited + " --threads 2 --quiet >/dev/null 2>" + err),
            kExitStoreFault);
  const double limited_s = Since(t0);
  const std::string msg = Slurp(err);
  const long stored = StoredInMessage(msg, "disk full", limited);
  ASSERT_GE(stored, 0) << msg;
  EXPECT_EQ(stored, static_cast<long>(Rows(limited).size())) << msg;
  EXPECT_GT(stored, 0);
  EXPECT_LT(stored, 2000);
  EXPECT_EQ(msg.find("ROLLBACK"), std::string::npos) << msg;  // the cause, not a follow-on
  // It stopped flying at the fault rather than flying all 2,000 runs first (a ratio measured
  // in this test: about 0.2 here; 1 when it flies on).
  EXPECT_LT(limited_s, 0.6 * whole_s) << limited_s << " s against " << whole_s << " s";
  // Space freed (no limit): the same command finishes the campaign, bit for bit.
  ASSERT_EQ(Cli("mc " + camp + " --out " + limited + " --threads 2 --quiet >/dev/null"), 0);
  ExpectSameRows(Rows(whole), Rows(limited));
}

TEST(StoreFaults, AFileSystemThatFillsUpStopsTheCampaignAndNothingIsLost) {
  const std::string camp = LongCampaign("fill", 2000);
  const std::string whole = Temp("whole.db"), mnt = Dir("mnt"), kept = Dir("kept");
  const std::string err = Temp("err"), status = Temp("status");
  ASSERT_EQ(Cli("mc " + camp + " --out " + whole + " --threads 2 --quiet >/dev/null"), 0);
  // A 1 MiB tmpfs (half of what the campaign needs): the store fills it; what it holds is
  // copied out before the mount goes.
  ASSERT_EQ(
      InMountNamespace("mount -t tmpfs -o size=1m none " + mnt + " && " + WINGMAN_BINARY + " mc " +
                       camp + " --out " + mnt + "/s.db --threads 2 --quiet " + ">/dev/null 2>" +
                       err + "; echo $? >" + status + "; cp " + mnt + "/s.db* " + kept + "/"),
      0)
      << "a tmpfs in a mount namespace of the test's own is needed (unshare, mount)";
  EXPECT_EQ(std::stoi(Slurp(status)), kExitStoreFault) << Slurp(err);
  const std::string msg = Slurp(err);
  const long stored = StoredInMessage(msg, "disk full", mnt + "/s.db");
  ASSERT_GT(stored, 0) << msg;
  const std::string store = kept + "/s.db";
  EXPECT_EQ(stored, static_cast<long>(Rows(store).size())) << msg;
  EXPECT_LT(stored, 2000);
  // On a disk with room, the same command resumes to the uninterrupted campaign's rows.
  ASSERT_EQ(Cli("mc " + camp + " --out " + store + " --threads 2 --quiet >/dev/null"), 0);
  ExpectSameRows(Rows(whole), Rows(store));
}

TEST(StoreFaults, AReadOnlyFileSystemIsRefusedBeforeAnythingFliesAndStillRead) {
  const std::string camp = kData + "mc-campaign.yaml";
  const std::string mnt = Dir("mnt"), out = Temp("out"), status = Temp("status");
  // A new store on a read-only file system; then an existing store (flown while the file
  // system was writable) resumed there, and read there.
  ASSERT_EQ(InMountNamespace(
                "mount -t tmpfs -o size=4m none " + mnt + " && mount -o remount,ro " + mnt +
                " && { " + WINGMAN_BINARY + " mc " + camp + " --out " + mnt + "/new.db --quiet; " +
                "echo $?; } >" + out + " 2>&1; mount -o remount,rw " + mnt + " && " +
                WINGMAN_BINARY + " mc " + camp + " --out " + mnt + "/s.db --quiet >/dev/null " +
                "&& mount -o remount,ro " + mnt + " && { " + WINGMAN_BINARY + " mc " + camp +
                " --out " + mnt + "/s.db --quiet; echo $?; " + WINGMAN_BINARY + " stats " + mnt +
                "/s.db >/dev/null; echo $?; } >>" + out + " 2>&1; echo $? >" + status),
            0);
  const std::string msg = Slurp(out);
  EXPECT_NE(msg.find(mnt + "/new.db: cannot take the store's writer lock"), std::string::npos)
      << msg;
  EXPECT_NE(msg.find("Read-only file system"), std::string::npos) << msg;
  EXPECT_NE(msg.find(mnt + "/s.db: cannot take the store's writer lock"), std::string::npos) << msg;
  // Exit statuses in order: the new store 2, the resume 2, stats on the read-only store 0.
  EXPECT_NE(msg.find("\n2\n"), std::string::npos) << msg;
  EXPECT_TRUE(msg.size() >= 2 && msg.substr(msg.size() - 2) == "0\n") << msg;
}

TEST(StoreFaults, OutputThatCannotBeWrittenIsNeverCutSilently) {
  const std::string camp = LongCampaign("output", 200);
  const std::string store = Temp("store.db"), mnt = Dir("mnt"), out = Temp("out");
  ASSERT_EQ(Cli("mc " + camp + " --out " + store + " --threads 2 --quiet >/dev/null"), 0);
  // A 64 KiB tmpfs: the export (about 0.5 MB) does not fit, written to a file or to `>`.
  const std::string bin = WINGMAN_BINARY;
  ASSERT_EQ(InMountNamespace("mount -t tmpfs -o size=64k none " + mnt + " && { " + bin +
                             " export " + store + " --json --out " + mnt + "/e.json; echo $?; " +
                             "ls " + mnt + "; " + bin + " export " + store + " --json >" + mnt +
                             "/stdout.json; echo $?; } >" + out + " 2>&1"),
            0);
  const std::string msg = Slurp(out);
  EXPECT_NE(msg.find("cannot write " + mnt +
                     "/e.json (No space left on device); the cut file "
                     "was removed\n4\n"),
            std::string::npos)
      << msg;
  EXPECT_EQ(msg.find("e.json\n"), std::string::npos) << msg;  // `ls` found no cut export
  EXPECT_NE(msg.find("cannot write the standard output (its disk is full); what it printed is "
                     "cut\n4\n"),
            std::string::npos)
      << msg;
}

TEST(StoreFaults, AStoreRemovedUnderItsWriterStopsIt) {
  const std::string camp = LongCampaign("removed", 3000);
  const std::string store = Temp("store.db"), err = Temp("err");
  const pid_t pid = StartCampaign(camp, store, err, "1");
  ASSERT_GT(pid, 0);
  WaitForRows(store);
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(store + suffix);
  EXPECT_EQ(ExitOf(pid), kExitStoreFault) << Slurp(err);
  const std::string msg = Slurp(err);
  EXPECT_NE(msg.find("store removed: " + store + " was removed or replaced"), std::string::npos)
      << msg;
  EXPECT_FALSE(std::filesystem::exists(store));  // nothing written to a new file at the path
}

TEST(StoreFaults, ASecondWriterIsRefusedWithTheHolderWhileReadersRead) {
  const std::string camp = LongCampaign("two", 3000);
  const std::string store = Temp("store.db"), err = Temp("err"), err2 = Temp("err2");
  const pid_t pid = StartCampaign(camp, store, err, "1");
  ASSERT_GT(pid, 0);
  WaitForRows(store);
  const auto t0 = Clock::now();
  EXPECT_EQ(Cli("mc " + camp + " --out " + store + " --threads 1 --quiet >/dev/null 2>" + err2), 2);
  EXPECT_LT(Since(t0), 10.0);  // at once: it flies nothing, it waits for nothing
  const std::string msg = Slurp(err2);
  EXPECT_NE(msg.find(store + " is being written by process " + std::to_string(pid) + " on host "),
            std::string::npos)
      << msg;
  // Readers read the store as it is written: each sees whole runs whose checksums match.
  for (int round = 0; round < 2; ++round) {
    EXPECT_EQ(Cli("stats " + store + " >/dev/null"), 0);
    EXPECT_EQ(Cli("stats " + store + " --json >/dev/null"), 0);
    EXPECT_EQ(Cli("export " + store + " --csv --table events >/dev/null"), 0);
    EXPECT_EQ(Cli("verify " + store + " --replay 0.02 >/dev/null"), 0);
  }
  EXPECT_EQ(waitpid(pid, nullptr, WNOHANG), 0)
      << "the campaign ended before the readers did: nothing was shown";
  // The lock goes with its process, however it ends: a SIGKILL leaves nothing to clean.
  kill(pid, SIGKILL);
  EXPECT_EQ(ExitOf(pid), -1);
  ASSERT_EQ(Cli("mc " + camp + " --out " + store + " --threads 2 --quiet >/dev/null"), 0);
  EXPECT_EQ(Rows(store).size(), 3000u);
}

TEST(StoreFaults, OneWriterLockPerStoreEvenInOneProcess) {
  const std::string store = Temp("lock.db");
  {
    const WriterLock first(store);
    try {
      const WriterLock second(store);
      ADD_FAILURE() << "a second writer lock was granted";
    } catch (const StoreError& e) {
      EXPECT_NE(
          std::string(e.what()).find("is being written by process " + std::to_string(::getpid())),
          std::string::npos)
          << e.what();
    }
  }
  EXPECT_EQ(Slurp(store + "-writer"), "");  // released: it names no holder
  const WriterLock again(store);            // free again
}

}  // namespace
}  // namespace wingman::mc
