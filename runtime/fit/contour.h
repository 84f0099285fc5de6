// The temporary correspondence of contour feature points (seed paper section 3.1, eq. 7): a point on the
// face's outline in the image corresponds to the vertex on the occluding contour (surface normal
// orthogonal to the line of sight) nearest to it in the image, chosen anew as the face turns and deforms.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "formats/fit_file.h"
#include "runtime/model/morphable_model.h"

namespace mm {

class ContourCandidates {
 public:
  // The vertices that may carry a contour point with the default vertex `v`: skin vertices of the mean
  // face within `radius_mm` of v's mean position, on v's side of the midline (x < 0 is the subject's
  // right). Computed once per default vertex and cached.
  ContourCandidates(const MorphableModel& model, double radius_mm) : model_(model), radius_mm_(radius_mm) {}
  const std::vector<int>& Of(int default_vertex);

  // The vertex for a contour point at `image_px` (full image): among `default_vertex` itself and those of
  // its candidates that are visible and have |n . v| <= max_cosine (n the normal, v the direction to the
  // camera), the one whose projection is nearest; -1 when default_vertex < 0.
  int Match(const Eigen::Matrix3Xf& vertices, const Eigen::Matrix3Xf& normals, const std::vector<std::uint8_t>& visible,
            const RenderParameters& params, int width, int height, const Eigen::Vector2d& image_px, int default_vertex,
            double max_cosine);

 private:
  const MorphableModel& model_;
  double radius_mm_;
  std::vector<std::pair<int, std::vector<int>>> cache_;
};

}  // namespace mm
