// wingman live end to end: the program on a free port, its page, its event stream, commands
// posted while it flies, and the recorded session replayed by `wingman sim` to the same bits.
// Every wait is bounded; the program is killed if it outlives the test.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <utility>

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

/// The 2D no-fly scenario whole: 200 s at 1x, longer than any test that streams at 1x.
std::string Scenario() {
  return std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly.yaml";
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

/// Reads the event stream until `done` says so, `stop` is set or the timeout passes; returns
/// the events as (name, data) pairs.
std::vector<std::pair<std::string, json>> ReadEvents(
    int port, const std::function<bool(const std::string&, const json&)>& done,
    std::chrono::seconds timeout, const std::atomic<bool>* stop = nullptr) {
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
    return Clock::now() < end && !(stop && *stop);
  });
  return got;
}

/// An event stream read in its own thread until stopped: counts the frames and keeps the
/// first and the last frame's clocks.
class StreamReader {
 public:
  explicit StreamReader(int port)
      : thread_([this, port] {
          ReadEvents(
              port,
              [this](const std::string& name, const json& j) {
                if (name == "frame") {
                  std::lock_guard lk(mu_);
                  const double t = j["t_s"].get<double>(), w = j["wall_s"].get<double>();
                  if (frames_++ == 0) first_ = {t, w};
                  last_ = {t, w};
                }
                return false;
              },
              std::chrono::seconds(90), &stop_);
          ended_ = true;
        }) {}
  ~StreamReader() { Stop(); }
  int frames() {
    std::lock_guard lk(mu_);
    return frames_;
  }
  /// Simulated seconds over the server's wall seconds between the first and last frame.
  std::pair<double, double> Advance() {
    std::lock_guard lk(mu_);
    return {last_.first - first_.first, last_.second - first_.second};
  }
  bool ended() const { return ended_; }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  /// Waits until `n` more frames than now have come, or the timeout; whether they did.
  bool More(int n, std::chrono::seconds timeout) {
    const int want = frames() + n;
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end && frames() < want && !ended_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return frames() >= want;
  }

 private:
  std::mutex mu_;
  int frames_{0};
  std::pair<double, double> first_, last_;
  std::atomic<bool> stop_{false}, ended_{false};
  std::thread thread_;  // last: started once the rest is built
};

/// GET /events on a socket of its own: for the answer's head (a refusal's status and headers,
/// which httplib's client gives only at the end of a stream), and for a client that sends
/// its request and never reads (its receive buffer as small as the kernel allows).
class RawStream {
 public:
  RawStream(int port, bool small_buffer) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    if (small_buffer) {
      const int bytes = 4096;
      setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes);
    }
    timeval tv{};
    tv.tv_usec = 200 * 1000;
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const std::string req = "GET /events HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
                            "\r\nAccept: text/event-stream\r\n\r\n";
    ok_ = connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0 &&
          send(fd_, req.data(), req.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(req.size());
  }
  ~RawStream() { close(fd_); }
  bool ok() const { return ok_; }
  /// What the server sent, read until `want` is in it, the connection closes or the timeout.
  std::string ReadUntil(const std::string& want, std::chrono::seconds timeout) {
    const auto end = Clock::now() + timeout;
    char buf[4096];
    while (Clock::now() < end && got_.find(want) == std::string::npos) {
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n == 0) break;
      if (n > 0) got_.append(buf, static_cast<std::size_t>(n));
    }
    return got_;
  }

 private:
  int fd_{-1};
  bool ok_{false};
  std::string got_;
};

/// Opens streams until one is admitted (its `hello` comes) or the timeout; the admitted one.
std::unique_ptr<RawStream> AdmittedStream(int port, std::chrono::seconds timeout) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    auto s = std::make_unique<RawStream>(port, false);
    const std::string head = s->ReadUntil("\r\n\r\n", std::chrono::seconds(5));
    if (head.rfind("HTTP/1.1 200", 0) == 0 &&
        s->ReadUntil("event: hello", std::chrono::seconds(5)).find("event: hello") !=
            std::string::npos) {
      return s;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return nullptr;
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

// Load (docs/LIVE.md, "Load"): at most --max-streams streams; one more gets 503 at once with
// Retry-After while the others go on; a stream that ends gives its place back.
TEST(Live, RefusesStreamsBeyondTheCapAtOnceAndTheOthersGoOn) {
  LiveProcess live({"live", Scenario(), "--port", "0", "--no-wait", "--max-streams", "2"});
  const int port = live.Port();
  ASSERT_GT(port, 0) << live.err();
  auto a = std::make_unique<StreamReader>(port);
  StreamReader b(port);
  ASSERT_TRUE(a->More(5, std::chrono::seconds(20))) << live.err();
  ASSERT_TRUE(b.More(5, std::chrono::seconds(20))) << live.err();

  // The third: refused at once (a thread of its own answers it; before the cap, a stream
  // beyond the server's threads waited for one of the streams to end).
  RawStream third(port, false);
  ASSERT_TRUE(third.ok());
  const std::string refused = third.ReadUntil("try again later", std::chrono::seconds(10));
  EXPECT_EQ(refused.rfind("HTTP/1.1 503", 0), 0u) << refused;
  EXPECT_NE(refused.find("Retry-After: 5\r\n"), std::string::npos) << refused;
  EXPECT_NE(refused.find("2 event streams are open"), std::string::npos) << refused;
  EXPECT_NE(refused.find("--max-streams"), std::string::npos) << refused;
  EXPECT_EQ(refused.find("event: "), std::string::npos) << refused;
  // The admitted ones go on, and the posts are still served.
  EXPECT_TRUE(a->More(10, std::chrono::seconds(20)));
  EXPECT_TRUE(b.More(10, std::chrono::seconds(20)));
  httplib::Client cli("127.0.0.1", port);
  cli.set_read_timeout(5, 0);
  EXPECT_EQ(Status(cli.Post("/control", "scale 1", "text/plain")), 200);
  EXPECT_EQ(Status(cli.Get("/")), 200);

  // A stream that ends gives its place back: the next is admitted.
  a.reset();
  EXPECT_TRUE(AdmittedStream(port, std::chrono::seconds(20))) << live.err();
  EXPECT_TRUE(b.More(10, std::chrono::seconds(20)));
}

// A client that sends its request and never reads blocks only itself: another stream keeps
// its frames and the simulator its pace, and the server drops the silent one once its socket
// buffer stays full for the write timeout (its place is then free again).
TEST(Live, AClientThatNeverReadsStallsNeitherTheOthersNorThePace) {
  LiveProcess live({"live", Scenario(), "--port", "0", "--no-wait", "--max-streams", "2"});
  const int port = live.Port();
  ASSERT_GT(port, 0) << live.err();
  RawStream silent(port, true);
  ASSERT_TRUE(silent.ok());
  StreamReader reader(port);
  ASSERT_TRUE(reader.More(5, std::chrono::seconds(20))) << live.err();
  // Both places are taken, the silent client's too (its buffers hold seconds of frames).
  RawStream third(port, false);
  EXPECT_EQ(third.ReadUntil("try again later", std::chrono::seconds(10)).rfind("HTTP/1.1 503", 0),
            0u);
  // About 30 frames a second; 90 is 3 s of them, and more than the silent client's
  // buffers hold before its writes block.
  EXPECT_TRUE(reader.More(90, std::chrono::seconds(40))) << reader.frames() << " frames";
  const auto [sim_s, wall_s] = reader.Advance();
  EXPECT_GT(wall_s, 1.0);
  EXPECT_GT(sim_s, 0.25 * wall_s) << sim_s << " simulated s in " << wall_s << " s";
  // The silent one is dropped: a new stream is admitted.
  EXPECT_TRUE(AdmittedStream(port, std::chrono::seconds(60))) << live.err();
  EXPECT_FALSE(reader.ended());
  EXPECT_TRUE(reader.More(10, std::chrono::seconds(20)));
}

TEST(Live, ASecondServerOnTheSamePortIsRefused) {
  // cpp-httplib's default SO_REUSEPORT let a second server share the port, and the kernel
  // split the pages' connections between the two.
  LiveProcess first({"live", ShortScenario(), "--port", "0", "--no-wait", "--stay"});
  const int port = first.Port();
  ASSERT_GT(port, 0) << first.err();
  LiveProcess second({"live", ShortScenario(), "--port", std::to_string(port), "--no-wait"});
  EXPECT_EQ(second.Wait(std::chrono::seconds(10)), 2);
  EXPECT_NE(second.err().find("cannot listen on 127.0.0.1:" + std::to_string(port)),
            std::string::npos)
      << second.err();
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
