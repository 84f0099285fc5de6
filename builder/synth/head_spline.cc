#include "builder/synth/head_spline.h"

#include <stdexcept>

namespace mm {

MonotoneSpline::MonotoneSpline(std::vector<double> x, std::vector<double> y) : x_(std::move(x)), y_(std::move(y)) {
  const std::size_t n = x_.size();
  if (n < 2 || y_.size() != n) throw std::invalid_argument("MonotoneSpline: need >= 2 knots and as many values");
  for (std::size_t i = 0; i + 1 < n; ++i) {
    if (!(x_[i + 1] > x_[i])) throw std::invalid_argument("MonotoneSpline: knots must increase strictly");
  }
  m_.assign(n, 0.0);
  std::vector<double> d(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) d[i] = (y_[i + 1] - y_[i]) / (x_[i + 1] - x_[i]);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    if (d[i - 1] * d[i] <= 0) continue;  // local extremum: flat tangent
    const double w1 = 2 * (x_[i + 1] - x_[i]) + (x_[i] - x_[i - 1]);
    const double w2 = (x_[i + 1] - x_[i]) + 2 * (x_[i] - x_[i - 1]);
    m_[i] = (w1 + w2) / (w1 / d[i - 1] + w2 / d[i]);
  }
  m_[0] = d[0];
  m_[n - 1] = d[n - 2];
}

double MonotoneSpline::operator()(double x) const {
  const std::size_t n = x_.size();
  if (x <= x_[0]) return y_[0] + m_[0] * (x - x_[0]);
  if (x >= x_[n - 1]) return y_[n - 1] + m_[n - 1] * (x - x_[n - 1]);
  const std::size_t i = static_cast<std::size_t>(std::upper_bound(x_.begin(), x_.end(), x) - x_.begin()) - 1;
  const double h = x_[i + 1] - x_[i];
  const double t = (x - x_[i]) / h;
  const double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * y_[i] + (t3 - 2 * t2 + t) * h * m_[i] + (-2 * t3 + 3 * t2) * y_[i + 1] +
         (t3 - t2) * h * m_[i + 1];
}

}  // namespace mm
