#include "gsscale/ledger.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

namespace gss {

const char* residency_name(Residency r) { return r == Residency::device ? "device" : "mapped host"; }

void Ledger::set_device_budget(uint64_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  budget_ = bytes;
}

uint64_t Ledger::device_budget() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return budget_;
}

void Ledger::allocate(Residency r, const std::string& owner, uint64_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  Account& a = account(r);
  if (r == Residency::device && budget_ > 0 && a.current + bytes > budget_) {
    std::vector<std::pair<uint64_t, std::string>> top;
    for (const auto& [name, cp] : a.owners)
      if (cp.first > 0) top.emplace_back(cp.first, name);
    std::sort(top.rbegin(), top.rend());
    std::string msg = "out of device memory: \"" + owner + "\" requests " + format_bytes(bytes) + " with " +
                      format_bytes(a.current) + " in use and a device budget of " + format_bytes(budget_);
    if (!top.empty()) {
      msg += "; largest holders:";
      for (size_t i = 0; i < top.size() && i < 5; ++i)
        msg += std::string(i ? "," : "") + " " + top[i].second + " " + format_bytes(top[i].first);
    }
    throw OutOfDeviceMemory(msg);
  }
  a.current += bytes;
  a.peak = std::max(a.peak, a.current);
  a.peak_reserved = std::max(a.peak_reserved, a.current + a.pooled);
  auto& cp = a.owners[owner];
  cp.first += bytes;
  cp.second = std::max(cp.second, cp.first);
}

void Ledger::release(Residency r, const std::string& owner, uint64_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  Account& a = account(r);
  a.current -= std::min(a.current, bytes);
  auto& cp = a.owners[owner];
  cp.first -= std::min(cp.first, bytes);
}

void Ledger::set_pooled(Residency r, uint64_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  Account& a = account(r);
  a.pooled = bytes;
  a.peak_reserved = std::max(a.peak_reserved, a.current + a.pooled);
}

uint64_t Ledger::pooled(Residency r) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return account(r).pooled;
}

uint64_t Ledger::peak_reserved(Residency r) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return account(r).peak_reserved;
}

uint64_t Ledger::current(Residency r) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return account(r).current;
}

uint64_t Ledger::peak(Residency r) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return account(r).peak;
}

void Ledger::reset_peaks() {
  std::lock_guard<std::mutex> lock(mutex_);
  for (Account& a : accounts_) {
    a.peak = a.current;
    a.peak_reserved = a.current + a.pooled;
    for (auto& [name, cp] : a.owners) cp.second = cp.first;
  }
}

namespace {
std::vector<Ledger::Holder> sorted_holders(const std::map<std::string, std::pair<uint64_t, uint64_t>>& owners,
                                           bool peak) {
  std::vector<Ledger::Holder> out;
  for (const auto& [name, cp] : owners) {
    const uint64_t b = peak ? cp.second : cp.first;
    if (b > 0) out.push_back({name, b});
  }
  std::stable_sort(out.begin(), out.end(), [](const auto& x, const auto& y) { return x.bytes > y.bytes; });
  return out;
}
}  // namespace

std::vector<Ledger::Holder> Ledger::holders(Residency r) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return sorted_holders(account(r).owners, false);
}

std::vector<Ledger::Holder> Ledger::peak_holders(Residency r) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return sorted_holders(account(r).owners, true);
}

std::string format_bytes(uint64_t bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = static_cast<double>(bytes);
  int u = 0;
  while (v >= 1024.0 && u < 4) v /= 1024.0, ++u;
  char buf[32];
  std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.2f %s", v, units[u]);
  return buf;
}

uint64_t parse_bytes(const std::string& text) {
  size_t pos = 0;
  double value = 0;
  try {
    value = std::stod(text, &pos);
  } catch (const std::exception&) {
    throw InputError("\"" + text + "\" is not a byte count (examples: 2G, 512M, 1048576)");
  }
  std::string unit = text.substr(pos);
  std::transform(unit.begin(), unit.end(), unit.begin(), [](unsigned char c) { return std::toupper(c); });
  double mult = 1;
  if (unit.empty() || unit == "B") mult = 1;
  else if (unit == "K" || unit == "KB" || unit == "KIB") mult = 1024.0;
  else if (unit == "M" || unit == "MB" || unit == "MIB") mult = 1024.0 * 1024;
  else if (unit == "G" || unit == "GB" || unit == "GIB") mult = 1024.0 * 1024 * 1024;
  else if (unit == "T" || unit == "TB" || unit == "TIB") mult = 1024.0 * 1024 * 1024 * 1024;
  else throw InputError("\"" + text + "\": unknown size unit \"" + unit + "\" (use K, M, G or T)");
  if (!(value >= 0) || !std::isfinite(value)) throw InputError("\"" + text + "\" is not a valid byte count");
  return static_cast<uint64_t>(std::llround(value * mult));
}

}  // namespace gss
