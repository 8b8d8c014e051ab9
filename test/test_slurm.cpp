// Studies on a cluster (issue 17, item 5): a single-node Slurm (munge, slurmctld and
// slurmd on 127.0.0.1, started and stopped here by scripts/slurm/local_cluster.sh) runs a
// two-cell study submitted by scripts/slurm/submit_study.sh as a job array, both cells at
// once, then the merge job; the merged CSV has both cells' rows. Skipped, saying why, only
// where slurm-wlm or munge is not installed (scripts/run_tests.sh installs them).
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

namespace fs = std::filesystem;

namespace {

std::string run(const std::string& cmd, int* rc = nullptr) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = pclose(p);
  if (rc) *rc = WEXITSTATUS(status);
  return out;
}

bool have(const std::string& binary) {
  int rc = 0;
  run("command -v " + binary, &rc);
  return rc == 0;
}

const std::string kScripts = std::string(MODEX_SOURCE_DIR) + "/scripts/slurm";

}  // namespace

TEST(Slurm, ATwoCellStudyRunsAsAJobArrayAndMerges) {
  for (const char* b : {"munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue"}) {
    if (!have(b)) GTEST_SKIP() << b << " is not installed (apt install slurm-wlm munge; scripts/run_tests.sh does)";
  }
  if (geteuid() != 0) GTEST_SKIP() << "the local Slurm's daemons run as root";
  const fs::path dir = fs::temp_directory_path() / ("modex_test_slurm_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  int rc = 0;
  const std::string up = run("bash " + kScripts + "/local_cluster.sh start " + dir.string() + " 2", &rc);
  ASSERT_EQ(rc, 0) << up;
  const std::string env = "SLURM_CONF=" + (dir / "slurm.conf").string() + " MODEX_BIN=" + MODEX_CLI_PATH + " ";
  struct Stop {  // the daemons go down however the test ends, then their directory
    std::string cmd;
    fs::path dir;
    ~Stop() {
      run(cmd);
      fs::remove_all(dir);
    }
  } stop{"bash " + kScripts + "/local_cluster.sh stop " + dir.string(), dir};

  const fs::path csv = dir / "results" / "data_volume.csv";
  fs::create_directories(csv.parent_path());
  const std::string study = "ablation data --hands robotiq,allegro --sizes 200 --epochs 1 --setting sequential --out " +
                            csv.string();
  const std::string submitted = run("cd " + dir.string() + " && " + env + "bash " + kScripts + "/submit_study.sh " + study, &rc);
  ASSERT_EQ(rc, 0) << submitted;
  ASSERT_NE(submitted.find("(2 cells)"), std::string::npos) << submitted;
  unsigned array = 0, merge = 0;
  ASSERT_EQ(std::sscanf(submitted.c_str() + submitted.find("array job"), "array job %u (2 cells), merge job %u", &array,
                        &merge),
            2)
      << submitted;

  // wait for the queue to empty (a cell takes a few seconds)
  const auto t0 = std::chrono::steady_clock::now();
  for (;;) {
    const std::string q = run(env + "squeue -h -o %i");
    if (q.find_first_not_of(" \n") == std::string::npos) break;
    ASSERT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(240)) << "jobs still queued:\n" << q;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  // every task of the array and the merge completed (MinJobAge keeps them listed)
  for (const std::string job : {std::to_string(array) + "_0", std::to_string(array) + "_1", std::to_string(merge)}) {
    const std::string info = run(env + "scontrol show job " + job);
    EXPECT_NE(info.find("JobState=COMPLETED"), std::string::npos) << job << ":\n" << info;
  }
  // the merged file: the header and one row per cell, in the study's order; each cell's own file
  std::ifstream in(csv);
  ASSERT_TRUE(in) << csv;
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0].rfind("hand,setting,action_dim,train_transitions", 0), 0u);
  EXPECT_EQ(lines[1].rfind("robotiq,sequential,11,200,", 0), 0u) << lines[1];
  EXPECT_EQ(lines[2].rfind("allegro,sequential,16,200,", 0), 0u) << lines[2];
  EXPECT_TRUE(fs::exists(csv.string() + ".cells/robotiq_200.csv"));
  EXPECT_TRUE(fs::exists(csv.string() + ".cells/allegro_200.csv"));
  // merging again changes nothing (idempotent)
  run(std::string(MODEX_CLI_PATH) + " " + study + " --merge-only true", &rc);
  EXPECT_EQ(rc, 0);
  std::ifstream again(csv);
  std::vector<std::string> lines2;
  for (std::string l; std::getline(again, l);) lines2.push_back(l);
  EXPECT_EQ(lines2, lines);
  // a cell index out of range names the valid range
  const std::string bad = run(std::string(MODEX_CLI_PATH) + " " + study + " --cell 2", &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(bad.find("2 cells, 0 to 1"), std::string::npos) << bad;
}
