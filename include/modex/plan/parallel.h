// Planning on every core: the sample batch cut into parts, each rolled out on
// its own thread with one GEMM stream (PartPool), and the thread counts of the
// math libraries pinned so that those threads do not oversubscribe the cores.
#pragma once
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace modex::plan {

int hardwareThreads();    // std::thread::hardware_concurrency(), at least 1
int maxPlannerThreads();  // 4 x hardwareThreads(): more is a typo, not a plan
// A thread count from a user: throws modex::Error naming `what` and the limit unless
// it is a whole number in [1, maxPlannerThreads()].
int checkedThreads(double threads, const std::string& what);

// torch's intra-op threads and OpenBLAS's threads, set at run time. The planner's
// own threads each run one GEMM stream, so a process that plans with threads > 1
// pins both to 1 (pinMathThreads(1)); a process that plans on one thread may give
// the GEMMs `n` BLAS threads instead. Where the BLAS is not OpenBLAS only torch's is set.
void pinMathThreads(int n);
int blasThreads();  // OpenBLAS's current thread count; -1 when the BLAS is not OpenBLAS
std::string mathThreadsDescription();  // "torch_threads=1 openblas_threads=1 openblas_core=Zen"

// "" or a warning that OPENBLAS_CORETYPE holds OpenBLAS on a kernel narrower than AVX-512 on
// a CPU that has it (this project's machines set Haswell, AVX2, where Debian 12's OpenBLAS
// left to itself runs Cooperlake): planning ran 1.7x and training 1.3x slower there
// (docs/benchmarks.md, "The BLAS kernel"). Only said, never changed: a machine may need it.
// Judged by the kernel OpenBLAS runs (openblas_get_corename), not by the variable's text.
std::string blasKernelWarning();
std::string blasKernelWarningFor(const char* openblas_coretype, const std::string& running_core,
                                 bool cpu_has_avx512);  // the rule, testable
bool cpuHasAvx512();  // F, CD, BW, DQ and VL, with the OS's ZMM state enabled

// threads - 1 persistent workers; the calling thread runs part 0. Not reentrant:
// one run() at a time per pool.
class PartPool {
 public:
  explicit PartPool(int threads);
  ~PartPool();
  PartPool(const PartPool&) = delete;
  PartPool& operator=(const PartPool&) = delete;
  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  // Cuts [0, n) into min(threads, n) contiguous parts of near-equal size and runs
  // fn(part, begin, end) for each, one per thread; rethrows the first part's exception.
  void run(int64_t n, const std::function<void(int, int64_t, int64_t)>& fn);

 private:
  void work(int index);
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int, int64_t, int64_t)>* job_ = nullptr;
  int64_t n_ = 0;
  int parts_ = 0, pending_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
  std::vector<std::exception_ptr> errors_;
};

}  // namespace modex::plan
