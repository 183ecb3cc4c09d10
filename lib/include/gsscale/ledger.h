// The memory ledger: every buffer allocation is recorded here, by residency and by named owner, with
// current and peak bytes and an optional device budget. It is the source of "peak device bytes", exact
// even on PoCL where "device" memory is host RAM. Every Context has one (Context::ledger()); it is
// internally locked, so another thread may read it while the context works.
#pragma once
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "gsscale/errors.h"
#include "gsscale/export.h"

namespace gss {

enum class Residency { device, mapped_host };
GSS_API const char* residency_name(Residency r);

class GSS_API Ledger {
 public:
  struct Holder {
    std::string owner;
    uint64_t bytes = 0;
  };

  void set_device_budget(uint64_t bytes);  // 0 = no budget
  uint64_t device_budget() const;

  // Records an allocation; throws OutOfDeviceMemory (naming the request, the budget and the largest
  // holders) when a device allocation would pass the budget.
  void allocate(Residency r, const std::string& owner, uint64_t bytes);
  void release(Residency r, const std::string& owner, uint64_t bytes);

  // Bytes of released buffers the context keeps for reuse (its buffer pool): memory held, but by no
  // owner, so not in current() or peak() (what the work needs); peak_reserved() counts them.
  void set_pooled(Residency r, uint64_t bytes);
  uint64_t pooled(Residency r) const;

  uint64_t current(Residency r) const;
  uint64_t peak(Residency r) const;
  uint64_t peak_reserved(Residency r) const;  // of current() + pooled(): the memory held
  void reset_peaks();  // peaks restart from the current figures
  // Current bytes per owner, largest first (owners holding nothing are left out).
  std::vector<Holder> holders(Residency r) const;
  // Peak bytes per owner, largest first.
  std::vector<Holder> peak_holders(Residency r) const;

 private:
  struct Account {
    uint64_t current = 0, peak = 0, pooled = 0, peak_reserved = 0;
    std::map<std::string, std::pair<uint64_t, uint64_t>> owners;  // owner -> (current, peak)
  };
  const Account& account(Residency r) const { return accounts_[static_cast<int>(r)]; }
  Account& account(Residency r) { return accounts_[static_cast<int>(r)]; }

  mutable std::mutex mutex_;
  Account accounts_[2];
  uint64_t budget_ = 0;
};

// "1.50 MiB" style.
GSS_API std::string format_bytes(uint64_t bytes);
// Parses "2G", "512M", "1.5GiB", "1000000" (binary multiples); throws gss::InputError on bad text.
GSS_API uint64_t parse_bytes(const std::string& text);

}  // namespace gss
