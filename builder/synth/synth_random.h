// Deterministic random numbers for the synthetic dataset: the same seed gives the same numbers on every
// platform and standard library (std::normal_distribution is implementation-defined, so it is not used).
#pragma once

#include <cmath>
#include <cstdint>

namespace mm {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed ^ 0x2545F4914F6CDD1DULL) {}
  // SplitMix64.
  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double Normal() {  // Box-Muller, one value per call
    const double u1 = 1.0 - Uniform(), u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::uint64_t state_;
};

// A seed derived from a base seed and a stream label, so that streams are independent.
inline std::uint64_t DeriveSeed(std::uint64_t base, std::uint64_t stream) {
  Rng rng(base * 0x100000001B3ULL ^ (stream + 0x632BE59BD9B4E019ULL));
  rng.Next();
  return rng.Next();
}

}  // namespace mm
