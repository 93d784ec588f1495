// wingman live end to end: the program on a free port, its page, its event stream, commands
// posted while it flies, and the recorded session replayed by `wingman sim` to the same bits.
// Every wait is bounded; the program is killed if it outlives the test.

#include <gtest/gtest.h>
#include <httplib.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>
#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <thread>

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

std::string Slurp(const std::string& f) {
  std::ifstream s(f);
  std::stringstream b;
  b << s.rdbuf();
  return b.str();
}

std::string Temp(const std::string& name) {
  return ::testing::TempDir() + "/wm_live_" +
         ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" + name;
}

/// A scenario short enough to fly in a few seconds at 10x: the 2D no-fly scenario's start.
std::string ShortScenario() {
  std::string text = Slurp(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly.yaml");
  text = std::regex_replace(text, std::regex("duration_s: 200"), "duration_s: 30");
  text = std::regex_replace(text, std::regex("  - \\{time_s: (40|120).*\\n"), "");
  const std::string path = Temp("short.yaml");
  std::ofstream(path) << text;
  return path;
}

/// wingman live in a child process, stdout and stderr to files.
class LiveProcess {
 public:
  explicit LiveProcess(const std::vector<std::string>& args)
      : out_(Temp("live.out")), err_(Temp("live.err")) {
    // A file left by an earlier run would show its port.
    std::remove(out_.c_str());
    std::remove(err_.c_str());
    pid_ = fork();
    if (pid_ == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      const int o = open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(o, 1);
      dup2(e, 2);
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(WINGMAN_BINARY));
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(WINGMAN_BINARY, argv.data());
      _exit(127);
    }
  }
  ~LiveProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  /// The port from "open http://127.0.0.1:PORT/" on stderr, or 0 after the timeout.
  int Port(std::chrono::seconds timeout = std::chrono::seconds(20)) {
    const auto end = Clock::now() + timeout;
    const std::regex re("open http://127\\.0\\.0\\.1:([0-9]+)/");
    while (Clock::now() < end) {
      std::smatch m;
      const std::string e = Slurp(err_);
      if (std::regex_search(e, m, re)) return std::stoi(m[1]);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return 0;
  }
  /// The exit status, or -1 when it is still running after the timeout.
  int Wait(std::chrono::seconds timeout) {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return -1;
  }
  void Signal(int sig) { kill(pid_, sig); }
  std::string out() const { return Slurp(out_); }
  std::string err() const { return Slurp(err_); }

 private:
  std::string out_, err_;
  pid_t pid_{-1};
  bool exited_{false};
};

/// Reads the event stream until `done` says so or the timeout passes; returns the events
/// as (name, data) pairs.
std::vector<std::pair<std::string, json>> ReadEvents(
    int port, const std::function<bool(const std::string&, const json&)>& done,
    std::chrono::seconds timeout) {
  std::vector<std::pair<std::string, json>> got;
  httplib::Client cli("127.0.0.1", port);
  cli.set_read_timeout(5, 0);
  const auto end = Clock::now() + timeout;
  std::string buffer;
  cli.Get("/events", [&](const char* data, std::size_t n) {
    buffer.append(data, n);
    for (std::size_t at; (at = buffer.find("\n\n")) != std::string::npos;) {
      const std::string block = buffer.substr(0, at);
      buffer.erase(0, at + 2);
      std::string name = "message", payload;
      std::istringstream lines(block);
      for (std::string l; std::getline(lines, l);) {
        if (l.rfind("event: ", 0) == 0) name = l.substr(7);
        if (l.rfind("data: ", 0) == 0) payload += l.substr(6);
      }
      if (payload.empty()) continue;  // a keep-alive comment
      got.emplace_back(name, json::parse(payload));
      if (done(name, got.back().second)) return false;
    }
    return Clock::now() < end;
  });
  return got;
}

/// The HTTP status, or -1 when the request failed: a failed request must fail the test, not
/// crash it (a crashed test would leave its wingman running).
int Status(const httplib::Result& r) { return r ? r->status : -1; }
std::string Body(const httplib::Result& r) { return r ? r->body : std::string("(no answer)"); }

double Wrap360(double d) { return std::fmod(std::fmod(d, 360.0) + 360.0, 360.0); }

TEST(Live, ServesThePageStreamsFramesTakesCommandsAndReplaysBitForBit) {
  const std::string cfg = ShortScenario();
  const std::string session = Temp("session.commands");
  std::remove(session.c_str());
  LiveProcess live(
      {"live", cfg, "--port", "0", "--time-scale", "6", "--record", session, "--json"});
  const int port = live.Port();
  ASSERT_GT(port, 0) << live.err();

  httplib::Client cli("127.0.0.1", port);
  cli.set_read_timeout(5, 0);
  cli.set_connection_timeout(5, 0);
  // The page: one self-contained document.
  const auto page = cli.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("<canvas id=\"map\""), std::string::npos);
  EXPECT_EQ(page->body.find("http://"), std::string::npos) << "nothing fetched from elsewhere";
  EXPECT_EQ(Status(cli.Get("/etc/passwd")), 404);
  EXPECT_EQ(Status(cli.Get("/../CMakeLists.txt")), 404);
  // Another site's name for this address is refused (DNS rebinding).
  EXPECT_EQ(Status(cli.Get("/", {{"Host", "evil.example:80"}})), 403);

  // The stream: hello first, then frames whose time advances (the clock starts with it).
  const auto first = ReadEvents(
      port,
      [n = 0](const std::string& name, const json&) mutable { return name == "frame" && ++n == 4; },
      std::chrono::seconds(20));
  ASSERT_FALSE(first.empty());
  EXPECT_EQ(first.front().first, "hello");
  EXPECT_EQ(first.front().second["name"], "apf-2d-nofly");
  std::vector<double> times;
  for (const auto& [name, j] : first) {
    if (name == "frame") times.push_back(j["t_s"].get<double>());
  }
  ASSERT_EQ(times.size(), 4u);
  EXPECT_GT(times.back(), times.front());
  const json& frame = std::find_if(first.rbegin(), first.rend(), [](const auto& e) {
                        return e.first == "frame";
                      })->second;
  EXPECT_EQ(frame["aircraft"].size(), 5u);
  EXPECT_EQ(frame["metrics"]["pairs"].size(), 10u);

  // A heading change: accepted, then seen as the leader's commanded heading.
  auto ok = cli.Post("/command", "heading_deg: 120, turn: right", "text/plain");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200) << ok->body;
  // A bad command: 400 with the --commands message, and the run goes on.
  auto bad = cli.Post("/command", "heading_deg: 999", "text/plain");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_NE(bad->body.find("command:1: heading_deg: expected a number in [-360, 360], got '999'"),
            std::string::npos)
      << bad->body;
  bad = cli.Post("/command", "time_s: 0, shape: box", "text/plain");  // already flown
  EXPECT_EQ(Status(bad), 400);
  EXPECT_NE(Body(bad).find("time_s: expected a time after the session's clock"), std::string::npos)
      << bad->body;
  EXPECT_EQ(Status(cli.Post("/command", "{shape: [", "text/plain")), 400);
  EXPECT_EQ(Status(cli.Post("/control", "frobnicate", "text/plain")), 400);
  EXPECT_EQ(Status(cli.Post("/command", "shape: box", "text/plain")), 200);
  // An obstacle dropped (what a click on the map sends).
  EXPECT_EQ(Status(cli.Post("/command",
                            "obstacle: {north_m: 600, east_m: 80, altitude_m: 3048, radius_m: 15, "
                            "repulsive_radius_m: 45}",
                            "text/plain")),
            200);

  bool heading_seen = false, command_logged = false, obstacle_seen = false;
  int frames = 0;
  const auto t0 = Clock::now();
  const auto later = ReadEvents(
      port,
      [&](const std::string& name, const json& j) {
        if (name == "command" &&
            j["line"].get<std::string>().find("heading_deg: 120") != std::string::npos) {
          command_logged = true;
        }
        if (name == "frame") {
          ++frames;
          obstacle_seen = obstacle_seen || j["obstacles"].size() == 1;
          const double h = j["aircraft"][0]["cmd"]["heading_deg"].get<double>();
          if (std::abs(Wrap360(h) - 120.0) < 1e-9) heading_seen = true;
          if (j["aircraft"][0]["heading_deg"].get<double>() > 5.0 && heading_seen) return true;
        }
        return false;
      },
      std::chrono::seconds(20));
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_TRUE(heading_seen);
  EXPECT_TRUE(command_logged);
  EXPECT_TRUE(obstacle_seen);
  // About 30 frames per second, never more than the server's cap.
  if (wall > 0.5) {
    EXPECT_LE(frames / wall, 40.0) << frames << " frames in " << wall << " s";
  }

  // The run ends by itself (30 s at 6x) and prints the final metrics.
  ASSERT_EQ(live.Wait(std::chrono::seconds(40)), 0) << live.err();
  const std::string recorded = Slurp(session);
  EXPECT_NE(recorded.find(", heading_deg: 120, turn: right\n"), std::string::npos) << recorded;
  EXPECT_NE(recorded.find(", shape: box\n"), std::string::npos) << recorded;
  const json final_metrics = json::parse(live.out());
  EXPECT_EQ(final_metrics["metrics"]["obstacle_clearance"].size(), 1u);
  bool box = false;  // posted before the schedule's vic at 5 s
  for (const json& f : final_metrics["metrics"]["formations"]) box = box || f["shape"] == "box";
  EXPECT_TRUE(box) << final_metrics["metrics"]["formations"].dump();

  // The replay: `wingman sim --json` of the recorded file prints the very same metrics.
  const std::string replay_out = Temp("replay.json");
  const std::string cmd = std::string(WINGMAN_BINARY) + " sim " + cfg + " --json --commands " +
                          session + " >" + replay_out;
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_EQ(Slurp(replay_out), live.out());
}

TEST(Live, PausesStepsAndStopsOnSigint) {
  const std::string cfg = ShortScenario();
  LiveProcess live({"live", cfg, "--port", "0", "--no-wait", "--paused", "--json"});
  const int port = live.Port();
  ASSERT_GT(port, 0) << live.err();
  httplib::Client cli("127.0.0.1", port);
  cli.set_read_timeout(5, 0);
  auto t_now = [&] {
    double t = -1;
    ReadEvents(
        port,
        [&](const std::string& name, const json& j) {
          if (name != "frame") return false;
          t = j["t_s"].get<double>();
          return true;
        },
        std::chrono::seconds(10));
    return t;
  };
  const double t0 = t_now();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(t_now(), t0) << "paused: the clock stands still";
  ASSERT_EQ(Status(cli.Post("/control", "step 2", "text/plain")), 200);
  const auto end = Clock::now() + std::chrono::seconds(10);
  double t1 = t0;
  while (Clock::now() < end && t1 < t0 + 2.0 - 1e-6) t1 = t_now();
  EXPECT_NEAR(t1, t0 + 2.0, 0.011);
  EXPECT_EQ(Status(cli.Post("/control", "scale 0", "text/plain")), 400);
  // Ctrl-C: the rest is flown unpaced, the metrics printed, the program exits.
  live.Signal(SIGINT);
  ASSERT_EQ(live.Wait(std::chrono::seconds(30)), 0) << live.err();
  const json j = json::parse(live.out());
  EXPECT_DOUBLE_EQ(j["end_time_s"].get<double>(), 30.0);
}

TEST(Live, BadInputNamesTheProblem) {
  LiveProcess missing({"live", "/nonexistent/x.yaml", "--port", "0"});
  EXPECT_EQ(missing.Wait(std::chrono::seconds(10)), 2);
  EXPECT_NE(missing.err().find("cannot open"), std::string::npos) << missing.err();
  LiveProcess scale({"live", ShortScenario(), "--time-scale", "-1"});
  EXPECT_EQ(scale.Wait(std::chrono::seconds(10)), 2);
  EXPECT_NE(scale.err().find("--time-scale"), std::string::npos) << scale.err();
}

}  // namespace
