// The step timeline (--timeline FILE.json): for each training step, when every kernel ran on the device,
// every transfer moved data, and the host optimizer and staging ran, so a user can see what overlaps.
// Device times come from OpenCL profiling events (the queues are created with profiling on), mapped to
// the host clock through each command's queued time; host spans are host clock readings.
// One process-wide recorder at a time; enqueue_kernel and Buffer's transfers report to it when it is set.
#pragma once
#include <CL/cl.h>

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

namespace gss {

enum class Lane : uint8_t { device, transfer, host, host_optimizer };
const char* lane_name(Lane lane);

class Timeline {
 public:
  using Clock = std::chrono::steady_clock;

  explicit Timeline(int max_steps);  // records steps 1..max_steps
  ~Timeline();
  Timeline(const Timeline&) = delete;
  Timeline& operator=(const Timeline&) = delete;

  static Timeline* active();  // the recorder events go to, or null
  static void set_active(Timeline* timeline);

  void begin_step(int step);  // later events belong to this step
  bool recording() const;     // a step within max_steps is open
  // Takes ownership of `event` (released once its times are read).
  void device_event(cl_event event, Lane lane, const std::string& name);
  void host_span(Lane lane, const std::string& name, Clock::time_point start, Clock::time_point end);
  // Waits for the recorded device commands and writes the JSON (temp file, then rename).
  void write_json(const std::string& path);

 private:
  struct Span {
    int step;
    Lane lane;
    std::string name;
    double start_ms, end_ms;  // host clock, from the recorder's creation
  };
  struct Pending {
    int step;
    Lane lane;
    std::string name;
    cl_event event;
    double queued_host_ms;
  };
  double ms(Clock::time_point t) const;
  void resolve(bool wait);  // moves finished device events to spans_

  const int max_steps_;
  const Clock::time_point origin_;
  mutable std::mutex mutex_;
  int step_ = 0;
  std::vector<Span> spans_;
  std::vector<Pending> pending_;
};

// Records a host span on the active timeline over its lifetime.
class HostSpan {
 public:
  HostSpan(Lane lane, const char* name) : lane_(lane), name_(name), start_(Timeline::Clock::now()) {}
  ~HostSpan();
  HostSpan(const HostSpan&) = delete;
  HostSpan& operator=(const HostSpan&) = delete;

 private:
  Lane lane_;
  const char* name_;
  Timeline::Clock::time_point start_;
};

}  // namespace gss
