#pragma once
// A seeded random generator whose streams are the same on every compiler and platform
// (xoshiro256** seeded by splitmix64; the distributions are written out here because the
// standard library's distributions are implementation-defined).
#include <cstdint>

namespace gazecast::gaze {

class Rng {
 public:
  explicit Rng(std::uint64_t seed);
  std::uint64_t next_u64();
  double uniform();                          // [0, 1)
  double uniform(double lo, double hi);      // [lo, hi)
  double normal();                           // mean 0, sd 1 (Box-Muller)
  double normal(double mean, double sd) { return mean + sd * normal(); }
  double lognormal_median(double median, double sigma);  // exp(N(log median, sigma))
  double gamma(double shape, double scale);  // Marsaglia-Tsang
  double exponential(double mean);
  bool bernoulli(double p) { return uniform() < p; }

 private:
  std::uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace gazecast::gaze
