// Studies cut into cells, one process per cell, for a cluster (scripts/slurm/):
//   --list-cells   prints "K<TAB>id" for every cell of the study and exits
//   --cell K       runs only cell K (Slurm: --cell $SLURM_ARRAY_TASK_ID), then merges
//   --merge-only   merges the cells found into the study's results, runs nothing
// Every cell writes its own file; a merge rebuilds the results from all cell files
// under an exclusive lock and replaces them atomically, so cells finishing at the same
// time never corrupt them, and the last merge always sees every finished cell.
#pragma once
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "cli_args.h"
#include "modex/core/error.h"

namespace modex::cli {

// --list-cells: prints the cells; true when it did (the command then returns 0).
inline bool listCells(const Args& args, const std::vector<std::string>& ids) {
  if (!args.flag("list-cells", false)) return false;
  for (size_t k = 0; k < ids.size(); ++k) std::printf("%zu\t%s\n", k, ids[k].c_str());
  return true;
}

// --cell K: the id of cell K; none without --cell. Out of range: an error naming the valid range.
inline std::optional<std::string> selectedCell(const Args& args, const std::vector<std::string>& ids) {
  if (!args.options.count("cell")) return std::nullopt;
  const double k = args.number("cell", -1);
  if (ids.empty()) throw Error("this study has no cells with these options");
  if (k != static_cast<long>(k) || k < 0 || k >= static_cast<double>(ids.size())) {
    throw Error("--cell " + args.get("cell", "") + " is out of range: this study has " + std::to_string(ids.size()) +
                " cells, 0 to " + std::to_string(ids.size() - 1) + " (--list-cells lists them)");
  }
  return ids[static_cast<size_t>(k)];
}

inline bool mergeOnly(const Args& args) { return args.flag("merge-only", false); }

// An exclusive lock on `<path>.lock` for as long as it lives (flock: released if the process dies).
class MergeLock {
 public:
  explicit MergeLock(const std::filesystem::path& path) {
    const std::string lock = path.string() + ".lock";
    fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT, 0644);
    if (fd_ < 0) throw Error("cannot open " + lock + ": " + std::strerror(errno));
    while (::flock(fd_, LOCK_EX) != 0) {
      if (errno != EINTR) throw Error("cannot lock " + lock + ": " + std::strerror(errno));
    }
  }
  ~MergeLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  MergeLock(const MergeLock&) = delete;
  MergeLock& operator=(const MergeLock&) = delete;

 private:
  int fd_ = -1;
};

// Writes `content` to `path` through a temporary file beside it and a rename.
inline void writeFileAtomically(const std::filesystem::path& path, const std::string& content) {
  const std::filesystem::path tmp = path.string() + "." + std::to_string(::getpid()) + ".tmp";
  {
    std::ofstream out(tmp);
    out << content;
    if (!out) throw Error("cannot write " + tmp.string());
  }
  std::filesystem::rename(tmp, path);
}

// A cell's file name from its id (ids hold ',' and ':').
inline std::string cellFileName(std::string id) {
  for (char& c : id) {
    if (c == ',' || c == ':' || c == '/') c = '_';
  }
  return id + ".csv";
}

// Rebuilds `results` from the cells' files in `cells_dir` (one header line each), in the
// order of `ids`, under the merge lock; a cell without a file is left out.
inline void mergeCellFiles(const std::filesystem::path& results, const std::filesystem::path& cells_dir,
                           const std::vector<std::string>& ids, const std::string& header) {
  MergeLock lock(results);
  std::string all = header;
  for (const auto& id : ids) {
    std::ifstream in(cells_dir / cellFileName(id));
    std::string line;
    std::getline(in, line);  // its header
    while (std::getline(in, line)) {
      if (!line.empty()) all += line + "\n";
    }
  }
  writeFileAtomically(results, all);
}

}  // namespace modex::cli
