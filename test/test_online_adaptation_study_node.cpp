// rostest for online_adaptation_study_node (online_adaptation_study.test): the driver of the
// online adaptation study through ROS runs a short stream on a lockstep Allegro with every
// actuator fatigued to 0.4 after 30 targets, and appends the in-process study's rows.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "modex/plan/online_study.h"
#include "planner_model_params.h"
#include "small_models.h"

using namespace modex;
namespace fs = std::filesystem;

namespace {

fs::path g_dir;

// Runs the driver node as a process; its exit status and output.
std::pair<int, std::string> runDriver(const std::string& args) {
  const std::string cmd = std::string(STUDY_NODE) + " __name:=study " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  char buf[512];
  while (p && std::fgets(buf, sizeof buf, p)) out += buf;
  const int status = p ? pclose(p) : -1;
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::vector<std::vector<std::string>> readCsv(const fs::path& path) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream f(path);
  for (std::string line; std::getline(f, line);) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace

TEST(OnlineAdaptationStudyNode, BadScenarioAndWrongHandAreRefusedNamingThem) {
  const fs::path csv = g_dir / "refused.csv";
  auto [rc, out] = runDriver("_hand:=allegro _scenario:='broken nosuch' _output:=" + csv.string());
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("nosuch"), std::string::npos) << out;
  std::tie(rc, out) = runDriver("_hand:=allegro _scenario:='fatigue 1.7 (all)' _output:=" + csv.string());
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("not in [0, 1]"), std::string::npos) << out;
  std::tie(rc, out) = runDriver("_hand:=shadow _scenario:='fatigue 0.4 (all)' _output:=" + csv.string());
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("'allegro'"), std::string::npos) << out;
  EXPECT_NE(out.find("'shadow'"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(csv)) << "nothing is written for a refused run";
}

TEST(OnlineAdaptationStudyNode, RunsAStreamWithAFaultAndWritesTheStudysRows) {
  const fs::path csv = g_dir / "rows.csv";
  const auto [rc, out] = runDriver("_hand:=allegro _setting:=quasi_static _scenario:='fatigue 0.4 (all)' _targets:=60 "
                                   "_fault_after:=30 _block:=10 _steps:=3 _output:=" + csv.string());
  ASSERT_EQ(rc, 0) << out;
  const auto rows = readCsv(csv);
  ASSERT_EQ(rows.size(), 7u) << "header + 6 blocks of 10 targets";
  std::vector<std::string> header;
  std::stringstream hs(plan::kOnlineStudyCsvHeader);
  for (std::string c; std::getline(hs, c, ',');) header.push_back(c);
  EXPECT_EQ(rows[0], header);
  auto col = [&](const std::vector<std::string>& row, const std::string& name) {
    return row.at(std::find(header.begin(), header.end(), name) - header.begin());
  };
  double healthy = 0, faulty_first = 0;
  long previous_steps = 0;
  for (size_t b = 1; b < rows.size(); ++b) {
    const auto& r = rows[b];
    EXPECT_EQ(col(r, "hand"), "allegro");
    EXPECT_EQ(col(r, "scenario"), "fatigue 0.4 (all)");
    EXPECT_EQ(col(r, "adapt"), "on");
    EXPECT_EQ(std::stoi(col(r, "first_target")), 10 * static_cast<int>(b - 1));
    const long steps = std::stol(col(r, "steps_end"));
    EXPECT_GE(steps, previous_steps + 10) << "at least one MPC step per target";
    EXPECT_LE(steps, previous_steps + 30) << "at most ~steps (3) per target";
    previous_steps = steps;
    if (b <= 3) healthy += std::stod(col(r, "success")) / 3;
    if (b == 4) faulty_first = std::stod(col(r, "success"));
    if (b >= 4) EXPECT_TRUE(col(r, "phase") == "fault" || col(r, "phase") == "recovered") << col(r, "phase");
  }
  const long fault_step = std::stol(col(rows[1], "fault_step"));
  const long declared = std::stol(col(rows[1], "declared_step"));
  EXPECT_EQ(fault_step, std::stol(col(rows[3], "steps_end"))) << "the fault comes after the 30th target";
  EXPECT_GT(declared, fault_step) << "the planner declared the fault the driver injected";
  EXPECT_LE(declared, fault_step + 30);
  std::printf("healthy success %.2f, first faulty block %.2f, declared %ld steps after the fault\n", healthy,
              faulty_first, declared - fault_step);
  // measured (seeds 0-4, this machine): healthy 1.00, first faulty block 0.00, declared 5-6 steps after the fault
  EXPECT_GE(healthy, 0.6) << out;
  EXPECT_LE(faulty_first, healthy - 0.3) << "fatigue 0.4 on every actuator shows in reaching";
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_online_adaptation_study_node");
  ros::NodeHandle nh;
  g_dir = fs::temp_directory_path() / ("modex_online_study_" + std::to_string(::getpid()));
  fs::remove_all(g_dir);
  const modex::testing::SmallAllegroModels small = modex::testing::trainSmallAllegroModels();
  modex::testing::giveModelsToPlanners(small.models, g_dir, {"/planner"});
  const int rc = RUN_ALL_TESTS();
  fs::remove_all(g_dir);
  return rc;
}
