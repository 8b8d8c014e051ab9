#include "modex/plan/parallel.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>

#include <cstdlib>

#include "modex/core/error.h"
#include "modex/core/threads.h"

namespace modex::plan {

// the limit lives in modex_core (core/threads.h), shared with the trainers
int hardwareThreads() { return modex::hardwareThreads(); }
int maxPlannerThreads() { return modex::maxThreadCount(); }
int checkedThreads(double threads, const std::string& what) { return modex::checkedThreadCount(threads, what); }

namespace {
// Looked up at run time: libtorch may be linked to another BLAS, and then there is nothing to set.
using SetThreads = void (*)(int);
using GetThreads = int (*)();
SetThreads openblasSet() { return reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads")); }
GetThreads openblasGet() { return reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads")); }
// the kernel OpenBLAS runs ("Haswell", "Cooperlake", ...); "" when the BLAS is not OpenBLAS
std::string openblasCore() {
  using CoreName = char* (*)();
  auto core = reinterpret_cast<CoreName>(dlsym(RTLD_DEFAULT, "openblas_get_corename"));
  return core ? std::string(core()) : std::string();
}
}  // namespace

void pinMathThreads(int n) {
  if (n < 1) throw Error("math library threads must be >= 1");
  at::set_num_threads(n);
  if (SetThreads set = openblasSet()) set(n);
}

int blasThreads() {
  GetThreads get = openblasGet();
  return get ? get() : -1;
}

std::string mathThreadsDescription() {
  const int b = blasThreads();
  std::string d = "torch_threads=" + std::to_string(at::get_num_threads()) +
                  " openblas_threads=" + (b < 0 ? std::string("n/a") : std::to_string(b));
  if (const std::string core = openblasCore(); !core.empty()) d += " openblas_core=" + core;
  return d;
}

bool cpuHasAvx512() {
  __builtin_cpu_init();  // libgcc's checks include XCR0's ZMM bits
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512cd") &&
         __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl");
}

std::string blasKernelWarningFor(const char* openblas_coretype, const std::string& running_core,
                                 bool cpu_has_avx512) {
  // not set: OpenBLAS picked for itself; not OpenBLAS: nothing to say; no AVX-512: nothing wider
  if (openblas_coretype == nullptr || running_core.empty() || !cpu_has_avx512) return "";
  // OpenBLAS 0.3.21's x86-64 AVX-512 kernels (an unknown name falls back to Prescott, SSE3)
  if (running_core == "SkylakeX" || running_core == "Cooperlake") return "";
  return std::string("OPENBLAS_CORETYPE=") + openblas_coretype + " runs OpenBLAS's " + running_core +
         " kernel on a CPU with AVX-512: planning and training are slower than on its AVX-512 kernel (1.7x and "
         "1.3x on the 2-core machine of docs/benchmarks.md, \"The BLAS kernel\"); unset it unless this machine's "
         "OpenBLAS needs it";
}

std::string blasKernelWarning() {
  return blasKernelWarningFor(std::getenv("OPENBLAS_CORETYPE"), openblasCore(), cpuHasAvx512());
}

// ---------------------------------------------------------------- pool
PartPool::PartPool(int threads) {
  if (threads < 1) throw Error("planner threads must be >= 1");
  errors_.resize(threads);
  for (int i = 1; i < threads; ++i) workers_.emplace_back(&PartPool::work, this, i);
}

PartPool::~PartPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

namespace {
int64_t partBegin(int64_t n, int parts, int p) { return n * p / parts; }
}  // namespace

void PartPool::work(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    const std::function<void(int, int64_t, int64_t)>* job;
    int64_t n;
    int parts;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      job = job_;
      n = n_;
      parts = parts_;
    }
    if (index >= parts) continue;  // a small batch: fewer parts than threads
    try {
      (*job)(index, partBegin(n, parts, index), partBegin(n, parts, index + 1));
    } catch (...) {
      errors_[index] = std::current_exception();
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_one();
    }
  }
}

void PartPool::run(int64_t n, const std::function<void(int, int64_t, int64_t)>& fn) {
  const int parts = static_cast<int>(std::min<int64_t>(threads(), n));
  if (parts <= 1) {
    if (n > 0) fn(0, 0, n);
    return;
  }
  for (auto& e : errors_) e = nullptr;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = &fn;
    n_ = n;
    parts_ = parts;
    pending_ = parts - 1;
    ++generation_;
  }
  wake_.notify_all();
  try {
    fn(0, 0, partBegin(n, parts, 1));
  } catch (...) {
    errors_[0] = std::current_exception();
  }
  {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
    job_ = nullptr;
  }
  for (auto& e : errors_) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace modex::plan
