// Which version of a file a loader last read. A model retrained to the same path (the
// rehearsal's object model after every iteration, trainer_node writing its output over
// the last) is another version, and whatever caches what it loaded must load it again.
#pragma once
#include <sys/stat.h>

#include <string>

namespace modex {

struct FileVersion {
  std::string path;
  long long size = -1, mtime_ns = -1, inode = -1;  // -1: no such file

  static FileVersion of(const std::string& path) {
    FileVersion v;
    v.path = path;
    struct stat st {};
    if (!path.empty() && ::stat(path.c_str(), &st) == 0) {
      v.size = static_cast<long long>(st.st_size);
      v.mtime_ns = static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec;
      v.inode = static_cast<long long>(st.st_ino);
    }
    return v;
  }
  bool operator==(const FileVersion& o) const {
    return path == o.path && size == o.size && mtime_ns == o.mtime_ns && inode == o.inode;
  }
  bool operator!=(const FileVersion& o) const { return !(*this == o); }
};

}  // namespace modex
