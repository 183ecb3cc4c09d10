// Counter-based random numbers: every draw is a hash of (seed, stream, index...), so results do not depend
// on how OpenMP schedules pixels or points, and two runs with one seed give the same bytes.
#pragma once
#include <cmath>
#include <cstdint>

namespace gss::synth {

inline uint64_t mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

inline uint64_t hash_of(uint64_t a, uint64_t b, uint64_t c = 0, uint64_t d = 0) {
  return mix64(mix64(mix64(mix64(a) ^ b) ^ c) ^ d);
}

// A tiny sequential generator seeded from a hash; used per pixel, per point or per scene part.
class Rng {
 public:
  explicit Rng(uint64_t state) : s_(mix64(state)) {}
  uint64_t next() {
    s_ += 0x9e3779b97f4a7c15ull;
    return mix64(s_);
  }
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int below(int n) { return static_cast<int>(uniform() * n); }
  double normal() {  // Box-Muller; one value per call keeps the sequence simple
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  uint64_t s_;
};

}  // namespace gss::synth
