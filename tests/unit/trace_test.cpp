// Files for machines hold numbers that read back to the same double.

#include <gtest/gtest.h>

#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "wingman/sim.h"

namespace wingman {
namespace {

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  std::string f;
  while (std::getline(s, f, ',')) out.push_back(f);
  return out;
}

TEST(TraceCsv, NumbersReadBackToTheSameDouble) {
  TraceSample s{};
  s.pos_ned_m = Vec3(1.0 / 3.0, -2.0 / 7.0, -3048.123456789012);
  s.speed_mps = 51.44444444444444;
  s.actuators.throttle = 0.6000000000000001;
  s.slot_error_m = 1e-300;
  s.targets.hold_altitude = true;
  s.targets.altitude_m = 3048.000000000001;
  std::ostringstream out;
  TraceCsvWriter w(out, 1);
  const double time_s = 0.30000000000000004;
  w(time_s, {s});
  std::stringstream lines(out.str());
  std::string header, row;
  std::getline(lines, header);
  std::getline(lines, row);
  const std::vector<std::string> f = Split(row);
  ASSERT_EQ(f.size(), Split(header).size());
  EXPECT_EQ(std::strtod(f[0].c_str(), nullptr), time_s);
  EXPECT_EQ(std::strtod(f[1].c_str(), nullptr), s.pos_ned_m.x());
  EXPECT_EQ(std::strtod(f[2].c_str(), nullptr), s.pos_ned_m.y());
  EXPECT_EQ(std::strtod(f[3].c_str(), nullptr), -s.pos_ned_m.z());
  EXPECT_EQ(std::strtod(f[7].c_str(), nullptr), s.speed_mps);
  EXPECT_EQ(std::strtod(f[11].c_str(), nullptr), s.targets.altitude_m);
  EXPECT_EQ(f[12], "nan");  // no vertical-speed target while holding altitude
  EXPECT_EQ(std::strtod(f[17].c_str(), nullptr), s.actuators.throttle);
  EXPECT_EQ(std::strtod(f[20].c_str(), nullptr), s.slot_error_m);
  // ... in the shortest form: a round number stays short.
  EXPECT_EQ(f[5], "0");  // theta of 0 degrees
}

}  // namespace
}  // namespace wingman
