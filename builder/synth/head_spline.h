// Monotone piecewise-cubic interpolation (Fritsch-Carlson) used by the procedural head: C1 and free of
// overshoot between knots, so layout warps stay monotone and profiles leave no creases.
#pragma once

#include <algorithm>
#include <vector>

namespace mm {

class MonotoneSpline {
 public:
  MonotoneSpline() = default;
  // x strictly increasing, same length as y (>= 2).
  MonotoneSpline(std::vector<double> x, std::vector<double> y);
  double operator()(double x) const;

 private:
  std::vector<double> x_, y_, m_;
};

}  // namespace mm
