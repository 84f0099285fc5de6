#include "builder/synth/ict_texture.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

namespace {
// ICT-FaceKit landmark vertices (README, 68-point iBUG order).
constexpr int kOuterLip[] = {5708, 5695, 2081, 0, 4275, 6200, 6213, 6346, 6461, 5518, 5957, 5841};  // 48..59
constexpr int kBrows[2][5] = {{268, 493, 1914, 2044, 1401}, {3615, 4240, 4114, 2734, 2509}};        // 17..26
constexpr int kJaw[] = {1225, 1888, 1052, 367,  1719, 1722, 2199, 1447, 966,
                        3661, 4390, 3927, 3924, 2608, 3272, 4088, 3443};
constexpr int kNoseTip = 4942;    // 30
constexpr int kNoseLeft = 1140;   // 31
constexpr int kNoseRight = 4269;  // 35
constexpr int kNasion = 978;      // 27
constexpr int kMaxLandmark = 6461;

// A smooth random field, mean 0 and standard deviation about 1: normal noise on a coarse grid, cubically
// upsampled.
cv::Mat SmoothNoise(int size, int grid, cv::RNG* rng) {
  cv::Mat coarse(grid, grid, CV_32F);
  rng->fill(coarse, cv::RNG::NORMAL, 0.0, 1.0);
  cv::Mat fine;
  cv::resize(coarse, fine, cv::Size(size, size), 0, 0, cv::INTER_CUBIC);
  return fine;
}
}  // namespace

void IctTextureOptions::Check() const {
  const OptionChecker check("IctTextureOptions");
  check.Require(size_px >= 256 && size_px <= 8192, "size_px", size_px, "must be in 256..8192");
  check.Require(large_variation >= 0 && large_variation <= 0.5, "large_variation", large_variation,
                "must be in 0..0.5");
  check.Require(small_variation >= 0 && small_variation <= 0.5, "small_variation", small_variation,
                "must be in 0..0.5");
}

std::vector<Eigen::Vector2f> VertexUv(const TriMesh& mesh) {
  if (mesh.texcoords.empty() || mesh.triangle_texcoords.size() != mesh.triangles.size()) {
    throw std::invalid_argument("VertexUv: the mesh has no texture coordinates");
  }
  std::vector<Eigen::Vector2f> uv(mesh.positions_mm.size(), Eigen::Vector2f(-1, -1));
  std::vector<std::uint8_t> set(uv.size(), 0);
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles[f][k], t = mesh.triangle_texcoords[f][k];
      if (v < 0 || static_cast<std::size_t>(v) >= uv.size() || t < 0 ||
          static_cast<std::size_t>(t) >= mesh.texcoords.size() || set[static_cast<std::size_t>(v)]) {
        continue;
      }
      uv[static_cast<std::size_t>(v)] = mesh.texcoords[static_cast<std::size_t>(t)];
      set[static_cast<std::size_t>(v)] = 1;
    }
  }
  return uv;
}

cv::Mat PaintIctTexture(const TriMesh& mesh, const IctTextureOptions& options) {
  options.Check();
  if (mesh.positions_mm.size() <= static_cast<std::size_t>(kMaxLandmark)) {
    throw std::invalid_argument("PaintIctTexture: the mesh has " + std::to_string(mesh.positions_mm.size()) +
                                " vertices, the ICT-FaceKit layout needs more than " + std::to_string(kMaxLandmark));
  }
  const std::vector<Eigen::Vector2f> uv = VertexUv(mesh);
  const int size = options.size_px;
  // Image position (pixels, sub-pixel precision through cv's shift) of a UV point: v up, row 0 at the top,
  // as builder/ingest/ingest.cc samples it.
  constexpr int kShift = 4;
  auto at = [&](const Eigen::Vector2f& p) {
    return cv::Point(static_cast<int>(std::lround(p.x() * size * (1 << kShift))),
                     static_cast<int>(std::lround((1.0f - p.y()) * size * (1 << kShift))));
  };
  auto vertex = [&](int v) {
    const Eigen::Vector2f p = uv[static_cast<std::size_t>(v)];
    if (p.x() < 0) throw std::invalid_argument("PaintIctTexture: landmark vertex " + std::to_string(v) + " has no UV");
    return p;
  };
  // One UV unit of the face in pixels, from the face's width (jaw landmark 0 to 16).
  const float face_width_px = (vertex(kJaw[0]) - vertex(kJaw[16])).norm() * size;

  // Skin: a light tone with brightness blotches (multiplicative, linear in 8-bit sRGB is close enough for
  // a test texture) and a slight redness variation.
  cv::RNG rng(options.variation_seed);
  const cv::Mat large = SmoothNoise(size, 10, &rng), small = SmoothNoise(size, 150, &rng),
                redness = SmoothNoise(size, 16, &rng);
  cv::Mat image(size, size, CV_8UC3);
  const cv::Vec3f skin_bgr(150, 175, 215);
  for (int i = 0; i < size; ++i) {
    const float* l = large.ptr<float>(i);
    const float* s = small.ptr<float>(i);
    const float* r = redness.ptr<float>(i);
    cv::Vec3b* out = image.ptr<cv::Vec3b>(i);
    for (int j = 0; j < size; ++j) {
      const float gain = 1.0f + static_cast<float>(options.large_variation) * l[j] +
                         static_cast<float>(options.small_variation) * s[j];
      const float red = 0.03f * r[j];
      out[j] = cv::Vec3b(cv::saturate_cast<std::uint8_t>(skin_bgr[0] * gain * (1 - red)),
                         cv::saturate_cast<std::uint8_t>(skin_bgr[1] * gain * (1 - red)),
                         cv::saturate_cast<std::uint8_t>(skin_bgr[2] * gain * (1 + red)));
    }
  }

  // Lipstick: the outer lip contour filled (the vermilion, and its continuation into the mouth).
  std::vector<cv::Point> lips;
  for (int v : kOuterLip) lips.push_back(at(vertex(v)));
  cv::fillPoly(image, std::vector<std::vector<cv::Point>>{lips}, cv::Scalar(45, 25, 185), cv::LINE_AA, kShift);

  // Brows: thick in the middle, thin at the ends, dark brown.
  const int brow_px = std::max(2, static_cast<int>(std::lround(0.035f * face_width_px)));
  for (const auto& brow : kBrows) {
    for (int k = 0; k + 1 < 5; ++k) {
      const int thickness = (k == 0 || k == 3) ? std::max(1, brow_px * 2 / 3) : brow_px;
      cv::line(image, at(vertex(brow[k])), at(vertex(brow[k + 1])), cv::Scalar(35, 45, 60), thickness, cv::LINE_AA,
               kShift);
    }
  }

  if (options.markers) {
    // Spots of about 4 mm (section 2.1: markers on cheeks and forehead), placed between landmarks: cheeks
    // between the jaw line and the nose wings, the forehead above the brows (the nasion-to-nose-tip
    // distance up from the brows' middle).
    const int radius = std::max(2, static_cast<int>(std::lround(0.012f * face_width_px))) << kShift;
    const Eigen::Vector2f nasion = vertex(kNasion), tip = vertex(kNoseTip);
    const Eigen::Vector2f up = nasion - tip;
    const Eigen::Vector2f brow_mid = 0.5f * (vertex(kBrows[0][2]) + vertex(kBrows[1][2]));
    struct Spot {
      Eigen::Vector2f uv;
      bool white;
    };
    const Spot spots[] = {
        {0.5f * (vertex(kJaw[3]) + vertex(kNoseLeft)), true},
        {0.5f * (vertex(kJaw[13]) + vertex(kNoseRight)), true},
        {0.35f * vertex(kJaw[5]) + 0.65f * vertex(kNoseLeft), false},
        {0.35f * vertex(kJaw[11]) + 0.65f * vertex(kNoseRight), false},
        {0.55f * vertex(kJaw[2]) + 0.45f * vertex(kBrows[0][1]), false},
        {0.55f * vertex(kJaw[14]) + 0.45f * vertex(kBrows[1][3]), false},
        {brow_mid + 0.6f * up, true},
        {vertex(kBrows[0][2]) + 0.45f * up, false},
        {vertex(kBrows[1][2]) + 0.45f * up, false},
    };
    for (const Spot& spot : spots) {
      const cv::Scalar color = spot.white ? cv::Scalar(245, 245, 245) : cv::Scalar(25, 25, 25);
      cv::circle(image, at(spot.uv), radius, color, cv::FILLED, cv::LINE_AA, kShift);
    }
  }
  return image;
}

}  // namespace mm
