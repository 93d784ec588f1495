// The front program and its helpers (cli/programs.h): which libraries each command maps.
// The front `wingman` must not map MPI, Ceres, NLopt, SQLite or cpp-httplib for the commands
// that do not use them (docs/PERFORMANCE.md, "Start-up"); each helper maps its own.
//
// What a process maps is read from /proc/PID/maps at the moment it exits: the test runs the
// program under ptrace with PTRACE_O_TRACEEXIT, so the maps are those of the real command
// after it has done its work (libraries loaded at start-up and any opened later), with no
// hook in the program itself.

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/ptrace.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct Mapped {
  int status{-1};               ///< exit status, -1 when it did not exit normally
  std::set<std::string> files;  ///< paths mapped at exit
  std::string exe;              ///< the program image at exit (after any exec)
};

/// Runs `args` (args[0] a path) to its end, its output to /dev/null, and returns what it had
/// mapped just before it exited.
Mapped RunAndReadMaps(const std::vector<std::string>& args) {
  Mapped m;
  const pid_t pid = ::fork();
  if (pid == 0) {
    // In an ASan build LeakSanitizer would abort the program at its exit ("does not work
    // under ptrace": it stops the world with ptrace itself); the maps are read here, and the
    // other tests check the same programs for leaks.
    const char* asan = std::getenv("ASAN_OPTIONS");
    ::setenv("ASAN_OPTIONS", (std::string(asan ? asan : "") + ":detect_leaks=0").c_str(), 1);
    ::ptrace(PTRACE_TRACEME, 0, nullptr, nullptr);
    const int null = ::open("/dev/null", O_RDWR);
    ::dup2(null, 0);
    ::dup2(null, 1);
    ::dup2(null, 2);
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int st = 0;
  ::waitpid(pid, &st, 0);  // stopped by SIGTRAP at its exec
  if (!WIFSTOPPED(st)) return m;
  ::ptrace(PTRACE_SETOPTIONS, pid, nullptr,
           reinterpret_cast<void*>(PTRACE_O_TRACEEXIT | PTRACE_O_TRACEEXEC));
  ::ptrace(PTRACE_CONT, pid, nullptr, nullptr);
  for (;;) {
    if (::waitpid(pid, &st, 0) < 0) break;
    if (WIFEXITED(st)) {
      m.status = WEXITSTATUS(st);
      break;
    }
    if (WIFSIGNALED(st)) break;
    long sig = 0;
    if (st >> 8 == (SIGTRAP | (PTRACE_EVENT_EXIT << 8))) {
      std::ifstream maps("/proc/" + std::to_string(pid) + "/maps");
      std::string line;
      while (std::getline(maps, line)) {
        const auto slash = line.find('/');
        if (slash != std::string::npos) m.files.insert(line.substr(slash));
      }
      m.exe = fs::read_symlink("/proc/" + std::to_string(pid) + "/exe").string();
    } else if (st >> 8 != (SIGTRAP | (PTRACE_EVENT_EXEC << 8))) {
      sig = WSTOPSIG(st);  // an ordinary signal: delivered as without the tracer
    }
    ::ptrace(PTRACE_CONT, pid, nullptr, reinterpret_cast<void*>(sig));
  }
  return m;
}

/// The mapped files whose name matches `pattern`.
std::vector<std::string> Matching(const Mapped& m, const std::string& pattern) {
  const std::regex re(pattern);
  std::vector<std::string> out;
  for (const std::string& f : m.files) {
    if (std::regex_search(fs::path(f).filename().string(), re)) out.push_back(f);
  }
  return out;
}

std::string List(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += " " + x;
  return s;
}

const std::string kMpi = "^lib(mpi|open-pal|open-rte|hwloc|event|pmix)";
const std::string kTuner =
    "^lib(ceres|glog|gflags|nlopt|cholmod|spqr|amd|camd|colamd|ccolamd|"
    "suitesparse|atlas|f77blas|cblas|lapack|blas)";
const std::string kStore = "^lib(sqlite3|gomp)";
const std::string kLive = "^lib(cpp-httplib|ssl|crypto|brotli)";

const std::string kFront = WINGMAN_BINARY;
std::string Helper(const std::string& name) {
  return (fs::path(kFront).parent_path() / name).string();
}
const std::string kScenario = std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly.yaml";

TEST(Programs, ValidateAndHelpMapNoMpiTunerStoreOrLiveLibrary) {
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{kFront, "validate", kScenario},
        std::vector<std::string>{kFront, "--help"},
        std::vector<std::string>{kFront, "tune", "--help"},
        std::vector<std::string>{kFront, "estimate", "--help"}}) {
    const Mapped m = RunAndReadMaps(args);
    ASSERT_EQ(m.status, 0) << args[1];
    // The maps were read: the program itself is among them.
    EXPECT_EQ(m.exe, fs::canonical(kFront).string());
    EXPECT_EQ(m.files.count(m.exe), 1u) << List({m.files.begin(), m.files.end()});
    for (const std::string& p : {kMpi, kTuner, kStore, kLive}) {
      EXPECT_TRUE(Matching(m, p).empty()) << args[1] << " maps" << List(Matching(m, p));
    }
  }
}

// The same reading finds each helper's libraries, so the assertions above can fail.
TEST(Programs, EachHelperMapsItsOwnLibrariesOnly) {
  const Mapped tune = RunAndReadMaps({Helper("wingman-tune"), "--help"});
  ASSERT_EQ(tune.status, 0);
  // Ceres itself is a static archive in Debian; its glog and SuiteSparse are shared.
  EXPECT_FALSE(Matching(tune, "^lib(ceres|glog|cholmod)").empty())
      << List({tune.files.begin(), tune.files.end()});
  EXPECT_FALSE(Matching(tune, "^libnlopt").empty());
  EXPECT_TRUE(Matching(tune, kMpi).empty()) << List(Matching(tune, kMpi));
  EXPECT_TRUE(Matching(tune, kLive).empty()) << List(Matching(tune, kLive));

  const Mapped live = RunAndReadMaps({Helper("wingman-live"), "--help"});
  ASSERT_EQ(live.status, 0);
  EXPECT_FALSE(Matching(live, "^libcpp-httplib").empty());
  for (const std::string& p : {kMpi, kTuner, kStore}) EXPECT_TRUE(Matching(live, p).empty());
  const Mapped analysis = RunAndReadMaps({Helper("wingman-analysis"), "--help"});
  ASSERT_EQ(analysis.status, 0);
  EXPECT_FALSE(Matching(analysis, "^libpagmo").empty());
  EXPECT_FALSE(Matching(analysis, "^libOT").empty());
  // OpenTURNS brings its own (libcurl's SSL and Brotli, NLopt, glog): no MPI, no httplib, no
  // Ceres.
  EXPECT_TRUE(Matching(analysis, kMpi).empty()) << List(Matching(analysis, kMpi));
  EXPECT_TRUE(Matching(analysis, "^lib(cpp-httplib|ceres)").empty());
#ifdef WINGMAN_WITH_MPI_HELPER
  const Mapped mpi = RunAndReadMaps({Helper("wingman-mpi"), "--help"});
  ASSERT_EQ(mpi.status, 0);
  EXPECT_FALSE(Matching(mpi, "^libmpi").empty());
  EXPECT_TRUE(Matching(mpi, kTuner).empty()) << List(Matching(mpi, kTuner));
#endif
}

// `wingman mc` through the front: the process becomes wingman-mc, which maps SQLite and
// OpenMP, but neither MPI nor the tuner's libraries.
TEST(Programs, CampaignThroughTheFrontRunsInTheStoreHelper) {
  const std::string db = ::testing::TempDir() + "/wm_programs_campaign.db";
  for (const char* suffix : {"", "-wal", "-shm", "-inflight"}) std::remove((db + suffix).c_str());
  const Mapped m = RunAndReadMaps({kFront, "mc",
                                   std::string(WINGMAN_SOURCE_DIR) + "/tests/data/mc-campaign.yaml",
                                   "--out", db, "--quiet"});
  ASSERT_EQ(m.status, 0);
  EXPECT_EQ(fs::path(m.exe).filename(), "wingman-mc");
  EXPECT_FALSE(Matching(m, "^libsqlite3").empty()) << List({m.files.begin(), m.files.end()});
  EXPECT_TRUE(Matching(m, kMpi).empty()) << List(Matching(m, kMpi));
  EXPECT_TRUE(Matching(m, "^lib(ceres|nlopt|cpp-httplib)").empty());
  EXPECT_TRUE(fs::exists(db));
}

// A front without its helpers says which program it needed and where it looked (exit 2).
TEST(Programs, AMissingHelperIsNamed) {
  const fs::path dir = fs::path(::testing::TempDir()) / "wm_programs_alone";
  fs::create_directories(dir);
  const fs::path lone = dir / "wingman";
  fs::copy_file(kFront, lone, fs::copy_options::overwrite_existing);
  const std::string err = (dir / "err.txt").string();
  const std::string cmd = lone.string() + " tune " + WINGMAN_SOURCE_DIR +
                          "/tests/data/tune-job.yaml --out " + (dir / "out").string() + " 2>" + err;
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 2);
  std::ifstream in(err);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("run by the program wingman-tune, which could not be started"),
            std::string::npos)
      << text.str();
  EXPECT_NE(text.str().find((dir / "wingman-tune").string()), std::string::npos) << text.str();
  EXPECT_FALSE(fs::exists(dir / "out"));  // nothing ran
  // The commands the front runs itself still work.
  EXPECT_EQ(std::system((lone.string() + " validate " + kScenario + " >/dev/null").c_str()), 0);
}

}  // namespace
