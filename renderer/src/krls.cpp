#include "gazecast/renderer/krls.hpp"

#include <cmath>

namespace gazecast::renderer {

Krls::Krls(KrlsParams params) : params_(params) {}

void Krls::clear() {
  dict_.clear();
  k_inv_.clear();
  p_.clear();
  alpha_.clear();
  samples_ = 0;
}

double Krls::kernel(const std::vector<double>& a, const std::vector<double>& b) const {
  double d2 = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) d2 += (a[i] - b[i]) * (a[i] - b[i]);
  return std::exp(-params_.gamma * d2);
}

double Krls::predict(const std::vector<double>& x) const {
  double y = 0;
  for (std::size_t i = 0; i < dict_.size(); ++i) y += alpha_[i] * kernel(dict_[i], x);
  return y;
}

void Krls::train(const std::vector<double>& x, double y) {
  ++samples_;
  const double kxx = kernel(x, x);  // 1 for an RBF kernel
  if (dict_.empty()) {
    dict_.push_back(x);
    k_inv_ = {1.0 / kxx};
    p_ = {1.0};
    alpha_ = {y / kxx};
    return;
  }
  const std::size_t m = dict_.size();
  std::vector<double> k(m), a(m, 0.0);
  for (std::size_t i = 0; i < m; ++i) k[i] = kernel(dict_[i], x);
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t j = 0; j < m; ++j) a[i] += k_inv_[i * m + j] * k[j];
  double delta = kxx;
  double pred = 0;
  for (std::size_t i = 0; i < m; ++i) {
    delta -= k[i] * a[i];
    pred += k[i] * alpha_[i];
  }
  const double err = y - pred;
  if (delta > params_.tolerance && m < params_.max_dictionary) {
    // x is not (approximately) in the span of the dictionary: it joins it.
    const std::size_t n = m + 1;
    std::vector<double> ki(n * n), pn(n * n, 0.0);
    for (std::size_t i = 0; i < m; ++i) {
      for (std::size_t j = 0; j < m; ++j) ki[i * n + j] = k_inv_[i * m + j] + a[i] * a[j] / delta;
      ki[i * n + m] = -a[i] / delta;
      ki[m * n + i] = -a[i] / delta;
      for (std::size_t j = 0; j < m; ++j) pn[i * n + j] = p_[i * m + j];
    }
    ki[m * n + m] = 1.0 / delta;
    pn[m * n + m] = 1.0;
    for (std::size_t i = 0; i < m; ++i) alpha_[i] -= a[i] * err / delta;
    alpha_.push_back(err / delta);
    dict_.push_back(x);
    k_inv_ = std::move(ki);
    p_ = std::move(pn);
    return;
  }
  // Dictionary unchanged: recursive least squares on the dictionary's weights.
  std::vector<double> pa(m, 0.0);
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t j = 0; j < m; ++j) pa[i] += p_[i * m + j] * a[j];
  double denom = params_.forgetting;
  for (std::size_t i = 0; i < m; ++i) denom += a[i] * pa[i];
  std::vector<double> q(m);
  for (std::size_t i = 0; i < m; ++i) q[i] = pa[i] / denom;
  // P -= q (P a)^T (P is symmetric, so a^T P = (P a)^T), then P /= lambda.
  const double lambda = params_.forgetting;
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t j = 0; j < m; ++j) p_[i * m + j] = (p_[i * m + j] - q[i] * pa[j]) / lambda;
  for (std::size_t i = 0; i < m; ++i) {
    double kq = 0;
    for (std::size_t j = 0; j < m; ++j) kq += k_inv_[i * m + j] * q[j];
    alpha_[i] += kq * err;
  }
}

LinearRls::LinearRls(std::size_t dims, double forgetting, double initial_p)
    : n_(dims), lambda_(forgetting), w_(dims, 0.0), p_(dims * dims, 0.0) {
  for (std::size_t i = 0; i < n_; ++i) p_[i * n_ + i] = initial_p;
}

double LinearRls::predict(const std::vector<double>& x) const {
  double y = 0;
  for (std::size_t i = 0; i < n_ && i < x.size(); ++i) y += w_[i] * x[i];
  return y;
}

void LinearRls::train(const std::vector<double>& x, double y) {
  ++samples_;
  std::vector<double> px(n_, 0.0);
  for (std::size_t i = 0; i < n_; ++i)
    for (std::size_t j = 0; j < n_; ++j) px[i] += p_[i * n_ + j] * x[j];
  double denom = lambda_;
  for (std::size_t i = 0; i < n_; ++i) denom += x[i] * px[i];
  const double err = y - predict(x);
  for (std::size_t i = 0; i < n_; ++i) w_[i] += px[i] / denom * err;
  for (std::size_t i = 0; i < n_; ++i)
    for (std::size_t j = 0; j < n_; ++j) p_[i * n_ + j] = (p_[i * n_ + j] - px[i] * px[j] / denom) / lambda_;
}

}  // namespace gazecast::renderer
