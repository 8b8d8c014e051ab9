// The studies' parallelism: each unit of work runs as a child process of the
// modex tool (the same command line plus `--<flag> <item>`), at most `jobs` at
// once, each on one core (OpenBLAS at one thread, so no oversubscription).
#pragma once
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace modex::cli {

// Returns how many children failed (a non-zero exit or a signal).
inline int runAsChildren(char** argv, const std::string& flag, const std::vector<std::string>& items, int jobs) {
  std::fflush(stdout);  // a child must not inherit unwritten output
  std::vector<pid_t> running;
  int failures = 0;
  auto reap = [&] {
    int status = 0;
    const pid_t p = wait(&status);
    if (p > 0 && (!WIFEXITED(status) || WEXITSTATUS(status) != 0)) ++failures;
    running.erase(std::remove(running.begin(), running.end(), p), running.end());
  };
  for (const auto& item : items) {
    while (static_cast<int>(running.size()) >= std::max(1, jobs)) reap();
    const pid_t child = fork();
    if (child == 0) {
      std::vector<std::string> args;
      for (int i = 0; argv[i]; ++i) args.push_back(argv[i]);
      args.push_back("--" + flag);
      args.push_back(item);
      std::vector<char*> cargv;
      for (auto& a : args) cargv.push_back(a.data());
      cargv.push_back(nullptr);
      setenv("OPENBLAS_NUM_THREADS", "1", 1);
      execv("/proc/self/exe", cargv.data());
      _exit(127);
    }
    if (child < 0) {
      ++failures;
      continue;
    }
    running.push_back(child);
  }
  while (!running.empty()) reap();
  return failures;
}

}  // namespace modex::cli
