// How the gsscale step shares the CPU between the device's threads and the host Adam (issue 14 item 4;
// docs/offload.md, "Thread schedule"). On a CPU device (PoCL) the device's compute units are threads on
// the same cores as the host optimizer, so an overlapped host Adam with a team of every core
// oversubscribes them.
#pragma once

#include "gsscale/devices.h"

namespace gss {

struct HostThreadSplit {
  int cores = 1;           // cores this process may run on (its affinity mask)
  int device_threads = 0;  // a CPU device's compute units (its worker threads); 0 for other devices
  int overlap = 1;         // OpenMP team of the host Adam while it overlaps the device's work
  int serial = 1;          // OpenMP team of the host Adam applied in the step (device idle)
  bool idle_priority = false;  // the overlapped host Adam runs at SCHED_IDLE
};

int available_cores();
// requested > 0: that team while overlapping; 0: the cores a CPU device's compute units leave free (at
// least 1), every core for other devices.
HostThreadSplit host_thread_split(const DeviceInfo& device, int requested, bool idle_priority);

// The calling thread at SCHED_IDLE (runs only where no other thread wants the core); returns its thread id
// for restore_priority, or -1 when refused.
long lower_to_idle_priority();
// Thread `tid` back to SCHED_OTHER (ignored when refused: e.g. RLIMIT_NICE, or the thread has ended).
void restore_priority(long tid);

}  // namespace gss
