// What a benchmark report says about the machine it ran on: this machine is shared, so every report
// carries its CPU, thread settings and load next to its figures.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace gss::bench {

// The first line of a text file (e.g. /proc/loadavg), or with `key` the value of the first line that
// starts with it ("model name" in /proc/cpuinfo); "" when absent.
std::string read_first_line(const char* path, const char* key = nullptr);

// cpu, hardware_threads, omp_max_threads, omp_wait_policy, pocl_max_pthread_count and loadavg_after.
nlohmann::json machine_json();

}  // namespace gss::bench
