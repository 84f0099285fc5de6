#include "builder/model/lip_seam.h"

#include <algorithm>

namespace mm {

LipSeam::LipSeam(const std::vector<int>& loop, const Eigen::Matrix3Xf& reference, const std::vector<std::uint8_t>& keep,
                 double radius_mm) {
  if (loop.size() < 4 || radius_mm <= 0) return;
  loop_ = loop;
  const size_t n = loop_.size();
  size_t left = 0, right = 0;
  for (size_t i = 0; i < n; ++i) {
    loop_x_.push_back(reference(0, loop_[i]));
    if (loop_x_[i] < loop_x_[left]) left = i;
    if (loop_x_[i] > loop_x_[right]) right = i;
  }
  chain_of_.assign(n, 0);
  chain_of_[left] = chain_of_[right] = -1;
  for (size_t i = (left + 1) % n; i != right; i = (i + 1) % n) chain_of_[i] = 1;
  for (size_t i = 0; i < n; ++i) {
    if (chain_of_[i] >= 0) chains_[static_cast<size_t>(chain_of_[i])].push_back(static_cast<int>(i));
  }
  for (std::vector<int>& chain : chains_) {
    chain.push_back(static_cast<int>(left));
    chain.push_back(static_cast<int>(right));
    std::sort(chain.begin(), chain.end(),
              [&](int a, int b) { return loop_x_[static_cast<size_t>(a)] < loop_x_[static_cast<size_t>(b)]; });
  }
  const float r = static_cast<float>(radius_mm);
  for (int k = 0; k < reference.cols(); ++k) {
    if (!keep.empty() && !keep[static_cast<size_t>(k)]) continue;
    float best = r;
    int nearest = -1;
    for (size_t i = 0; i < n; ++i) {
      const float d = (reference.col(k) - reference.col(loop_[i])).norm();
      if (d < best) {
        best = d;
        nearest = static_cast<int>(i);
      }
    }
    if (nearest < 0) continue;
    const float t = best / r;
    near_vertex_.push_back(k);
    near_loop_.push_back(nearest);
    near_weight_.push_back(1.0f - t * t * (3.0f - 2.0f * t));
  }
}

Eigen::Vector3f LipSeam::ChainAt(const Eigen::Matrix3Xf& face, int c, float x) const {
  const std::vector<int>& chain = chains_[static_cast<size_t>(c)];
  size_t b = 1;
  while (b + 1 < chain.size() && loop_x_[static_cast<size_t>(chain[b])] < x) ++b;
  const int ia = chain[b - 1], ib = chain[b];
  const float xa = loop_x_[static_cast<size_t>(ia)], xb = loop_x_[static_cast<size_t>(ib)];
  const float t = xb > xa ? std::clamp((x - xa) / (xb - xa), 0.0f, 1.0f) : 0.0f;
  return (1 - t) * face.col(loop_[static_cast<size_t>(ia)]) + t * face.col(loop_[static_cast<size_t>(ib)]);
}

double LipSeam::Close(Eigen::Matrix3Xf* face) const {
  std::vector<Eigen::Vector3f> shift(loop_.size(), Eigen::Vector3f::Zero());
  double gap_sum = 0;
  int gaps = 0;
  for (size_t i = 0; i < loop_.size(); ++i) {
    if (chain_of_[i] < 0) continue;
    const Eigen::Vector3f other = ChainAt(*face, 1 - chain_of_[i], loop_x_[i]);
    const Eigen::Vector3f here = face->col(loop_[i]);
    shift[i] = 0.5f * (other - here);
    gap_sum += (other - here).norm();
    ++gaps;
  }
  for (size_t n = 0; n < near_vertex_.size(); ++n) {
    face->col(near_vertex_[n]) += near_weight_[n] * shift[static_cast<size_t>(near_loop_[n])];
  }
  return gaps > 0 ? gap_sum / gaps : 0.0;
}

}  // namespace mm
