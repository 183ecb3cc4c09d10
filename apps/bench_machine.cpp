#include "bench_machine.h"

#include <omp.h>

#include <cstdlib>
#include <fstream>
#include <thread>

namespace gss::bench {
namespace {

std::string env_or_empty(const char* name) {
  const char* value = std::getenv(name);
  return value ? value : "";
}

}  // namespace

std::string read_first_line(const char* path, const char* key) {
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line))
    if (!key || line.rfind(key, 0) == 0) return key ? line.substr(line.find(':') + 2) : line;
  return "";
}

nlohmann::json machine_json() {
  return {{"cpu", read_first_line("/proc/cpuinfo", "model name")},
          {"hardware_threads", std::thread::hardware_concurrency()},
          {"omp_max_threads", omp_get_max_threads()},
          {"omp_wait_policy", env_or_empty("OMP_WAIT_POLICY")},
          {"pocl_max_pthread_count", env_or_empty("POCL_MAX_PTHREAD_COUNT")},
          {"loadavg_after", read_first_line("/proc/loadavg")}};
}

}  // namespace gss::bench
