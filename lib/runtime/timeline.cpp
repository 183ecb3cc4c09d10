#include "runtime/timeline.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "gsscale/errors.h"

namespace gss {
namespace {

std::atomic<Timeline*> g_active{nullptr};

cl_ulong profiling(cl_event e, cl_profiling_info what) {
  cl_ulong t = 0;
  return clGetEventProfilingInfo(e, what, sizeof t, &t, nullptr) == CL_SUCCESS ? t : 0;
}

bool complete(cl_event e) {
  cl_int status = CL_QUEUED;
  clGetEventInfo(e, CL_EVENT_COMMAND_EXECUTION_STATUS, sizeof status, &status, nullptr);
  return status == CL_COMPLETE || status < 0;  // negative: failed; its times are whatever the driver has
}

}  // namespace

const char* lane_name(Lane lane) {
  switch (lane) {
    case Lane::device: return "device compute";
    case Lane::transfer: return "transfer";
    case Lane::host: return "host";
    case Lane::host_optimizer: return "host optimizer";
  }
  return "?";
}

Timeline::Timeline(int max_steps) : max_steps_(max_steps), origin_(Clock::now()) {}

Timeline::~Timeline() {
  if (active() == this) set_active(nullptr);
  for (Pending& p : pending_) clReleaseEvent(p.event);
}

Timeline* Timeline::active() { return g_active.load(); }
void Timeline::set_active(Timeline* t) { g_active.store(t); }

double Timeline::ms(Clock::time_point t) const {
  return std::chrono::duration<double, std::milli>(t - origin_).count();
}

void Timeline::begin_step(int step) {
  std::lock_guard<std::mutex> lock(mutex_);
  step_ = step;
  resolve(false);
}

bool Timeline::recording() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return step_ >= 1 && step_ <= max_steps_;
}

void Timeline::device_event(cl_event event, Lane lane, const std::string& name) {
  const double now = ms(Clock::now());
  std::lock_guard<std::mutex> lock(mutex_);
  if (step_ < 1 || step_ > max_steps_) {
    clReleaseEvent(event);
    return;
  }
  pending_.push_back({step_, lane, name, event, now});
}

void Timeline::host_span(Lane lane, const std::string& name, Clock::time_point start, Clock::time_point end) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (step_ < 1 || step_ > max_steps_) return;
  spans_.push_back({step_, lane, name, ms(start), ms(end)});
}

void Timeline::resolve(bool wait) {
  std::vector<Pending> left;
  for (Pending& p : pending_) {
    if (!wait && !complete(p.event)) {
      left.push_back(p);
      continue;
    }
    if (wait) clWaitForEvents(1, &p.event);
    // The device clock is mapped to the host's through the moment the command was queued, which the host
    // saw just before enqueueing returned (within the enqueue call's latency).
    const double queued = double(profiling(p.event, CL_PROFILING_COMMAND_QUEUED)) * 1e-6;
    const double start = double(profiling(p.event, CL_PROFILING_COMMAND_START)) * 1e-6;
    const double end = double(profiling(p.event, CL_PROFILING_COMMAND_END)) * 1e-6;
    const double offset = p.queued_host_ms - queued;
    spans_.push_back({p.step, p.lane, p.name, start + offset, std::max(start, end) + offset});
    clReleaseEvent(p.event);
  }
  pending_ = std::move(left);
}

void Timeline::write_json(const std::string& path) {
  std::lock_guard<std::mutex> lock(mutex_);
  resolve(true);
  std::vector<Span> spans = spans_;
  std::stable_sort(spans.begin(), spans.end(), [](const Span& a, const Span& b) {
    return a.step != b.step ? a.step < b.step : a.start_ms < b.start_ms;
  });
  nlohmann::json lanes = nlohmann::json::array();
  for (Lane l : {Lane::device, Lane::transfer, Lane::host, Lane::host_optimizer}) lanes.push_back(lane_name(l));
  std::map<int, nlohmann::json> steps;
  for (const Span& s : spans) {
    nlohmann::json& st = steps[s.step];
    if (st.is_null()) st = {{"step", s.step}, {"spans", nlohmann::json::array()}};
    st["spans"].push_back({{"lane", lane_name(s.lane)}, {"name", s.name}, {"start_ms", s.start_ms},
                           {"end_ms", s.end_ms}});
  }
  nlohmann::json j = {{"time_unit", "ms since the recorder started (host steady clock)"},
                      {"lanes", lanes},
                      {"steps", nlohmann::json::array()}};
  for (auto& [step, st] : steps) j["steps"].push_back(std::move(st));
  const std::filesystem::path tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << j.dump(1) << "\n";
    out.close();
    if (!out) {
      const int err = errno;
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("cannot write " + tmp.string() + ": " + std::strerror(err));
    }
  }
  std::filesystem::rename(tmp, path);
}

HostSpan::~HostSpan() {
  if (Timeline* t = Timeline::active()) t->host_span(lane_, name_, start_, Timeline::Clock::now());
}

}  // namespace gss
