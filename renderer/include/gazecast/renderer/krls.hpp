#pragma once
// Kernel recursive least squares (Engel, Mannor and Meir 2004), the online regressor of the
// thesis' cost model (chapter 4.3.1, there through dlib's krls): an RBF kernel
// k(a, b) = exp(-gamma |a - b|^2), a dictionary of training inputs kept by the approximate linear
// dependence (ALD) test - a sample joins it only when its feature-space distance to the span of
// the dictionary exceeds `tolerance` - and the weights updated recursively, so training and
// prediction cost O(m^2) and O(m) for a dictionary of m entries, independent of the samples seen.
// The thesis' parameters: gamma 0.00025, tolerance 0.006 (features on a scale of tens to hundreds).
#include <cstddef>
#include <vector>

namespace gazecast::renderer {

struct KrlsParams {
  double gamma = 0.00025;
  double tolerance = 0.006;
  std::size_t max_dictionary = 1000;  // the thesis' 10 million is "never"; ours bounds the cost
  // Exponential forgetting of old samples (the lambda of the thesis' eq. 4.1; 1 = none, as dlib).
  // Below 1 the weights follow a cost that drifts where the features cannot see it.
  double forgetting = 1.0;
};

class Krls {
 public:
  explicit Krls(KrlsParams params = {});
  // Adds one (x, y) pair; x must have the same length every time.
  void train(const std::vector<double>& x, double y);
  // 0 before any training.
  double predict(const std::vector<double>& x) const;
  std::size_t dictionary_size() const { return dict_.size(); }
  std::size_t samples() const { return samples_; }
  void clear();
  const KrlsParams& params() const { return params_; }

 private:
  double kernel(const std::vector<double>& a, const std::vector<double>& b) const;
  KrlsParams params_;
  std::vector<std::vector<double>> dict_;
  std::vector<double> k_inv_;  // m x m, row-major: inverse of the dictionary's kernel matrix
  std::vector<double> p_;      // m x m
  std::vector<double> alpha_;  // m weights
  std::size_t samples_ = 0;
};

// Recursive least squares on a linear model y = w . x with an exponential forgetting factor:
// the simple alternative the adaption benchmark compares KRLS with.
class LinearRls {
 public:
  explicit LinearRls(std::size_t dims, double forgetting = 0.98, double initial_p = 1e4);
  void train(const std::vector<double>& x, double y);
  double predict(const std::vector<double>& x) const;
  std::size_t samples() const { return samples_; }

 private:
  std::size_t n_;
  double lambda_;
  std::vector<double> w_, p_;
  std::size_t samples_ = 0;
};

}  // namespace gazecast::renderer
