#include "train/host_threads.h"

#include <sched.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <thread>

namespace gss {

int available_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) {
    const int n = CPU_COUNT(&set);
    if (n > 0) return n;
  }
  return int(std::max(1u, std::thread::hardware_concurrency()));
}

HostThreadSplit host_thread_split(const DeviceInfo& device, int requested, bool idle_priority) {
  HostThreadSplit s;
  s.cores = available_cores();
  s.device_threads = (device.type & CL_DEVICE_TYPE_CPU) ? int(device.compute_units) : 0;
  s.overlap = requested > 0 ? requested : std::max(1, s.cores - s.device_threads);
  s.serial = s.cores;
  s.idle_priority = idle_priority;
  return s;
}

long lower_to_idle_priority() {
  sched_param p{};
  p.sched_priority = 0;
  if (sched_setscheduler(0, SCHED_IDLE, &p) != 0) return -1;
  return long(syscall(SYS_gettid));
}

void restore_priority(long tid) {
  if (tid <= 0) return;
  sched_param p{};
  p.sched_priority = 0;
  (void)sched_setscheduler(pid_t(tid), SCHED_OTHER, &p);
}

}  // namespace gss
