#include "runtime/composite/background_continuation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "formats/error.h"
#include "formats/options.h"

namespace mm {

void BackgroundContinuationOptions::Check() const {
  const OptionChecker check("BackgroundContinuationOptions");
  check.Require(std::isfinite(stripe_width_px) && stripe_width_px >= 0, "stripe_width_px", stripe_width_px,
                "must be finite and >= 0");
  check.Require(method == DistanceMethod::kExact || method == DistanceMethod::kIterative, "method",
                static_cast<int>(method), "must be kExact or kIterative");
  check.Require(normal_smoothing_px >= 0 && normal_smoothing_px <= 20, "normal_smoothing_px", normal_smoothing_px,
                "must be in [0, 20]");
  check.Require(gradient_smoothing_px >= 0 && gradient_smoothing_px <= 20, "gradient_smoothing_px",
                gradient_smoothing_px, "must be in [0, 20]");
  check.Require(std::isfinite(inner_blend_px) && inner_blend_px >= 0, "inner_blend_px", inner_blend_px,
                "must be finite and >= 0");
}

double StripeWidthPx(double width_mm, double focal_px, double depth_mm) {
  const OptionChecker check("StripeWidthPx");
  check.Require(std::isfinite(width_mm) && width_mm >= 0, "width_mm", width_mm, "must be finite and >= 0");
  check.Require(std::isfinite(focal_px) && focal_px > 0, "focal_px", focal_px, "must be finite and > 0");
  check.Require(std::isfinite(depth_mm) && depth_mm > 0, "depth_mm", depth_mm, "must be finite and > 0");
  return width_mm * focal_px / depth_mm;  // pinhole projection of a length parallel to the image plane
}

namespace {

constexpr int kNoSite = -1;
constexpr int kFar = std::numeric_limits<int>::max();

// Nearest-source map of a region: for every pixel the squared distance to the nearest pixel centre where
// `source` is non-zero and that pixel's position (kNoSite when the region has no source).
struct FeatureMap {
  cv::Mat dist2;   // CV_32S, kFar without a source
  cv::Mat site_x;  // CV_32S
  cv::Mat site_y;  // CV_32S
};

FeatureMap AllocateFeatureMap(cv::Size size) {
  FeatureMap f;
  f.dist2.create(size, CV_32S);
  f.site_x.create(size, CV_32S);
  f.site_y.create(size, CV_32S);
  return f;
}

// Nearest source in each column (two sweeps); fills site_y and the squared vertical distance.
void ColumnPass(const cv::Mat& source, std::vector<int>* column_dist2, std::vector<int>* column_site) {
  const int w = source.cols, h = source.rows;
  column_dist2->assign(static_cast<std::size_t>(w) * h, kFar);
  column_site->assign(static_cast<std::size_t>(w) * h, kNoSite);
  for (int x = 0; x < w; ++x) {
    int last = kNoSite;
    for (int y = 0; y < h; ++y) {
      if (source.at<uchar>(y, x)) last = y;
      (*column_site)[static_cast<std::size_t>(y) * w + x] = last;
    }
    last = kNoSite;
    for (int y = h - 1; y >= 0; --y) {
      if (source.at<uchar>(y, x)) last = y;
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      const int above = (*column_site)[i];
      int best = above;
      if (last != kNoSite && (above == kNoSite || last - y < y - above)) best = last;
      (*column_site)[i] = best;
      if (best != kNoSite) (*column_dist2)[i] = (best - y) * (best - y);
    }
  }
}

// The exact Euclidean feature transform: per row, the lower envelope of the parabolas
// (x - q)^2 + column_dist2(q) (Felzenszwalb and Huttenlocher 2012), keeping which q is lowest.
FeatureMap ExactFeatureTransform(const cv::Mat& source) {
  const int w = source.cols, h = source.rows;
  std::vector<int> column_dist2, column_site;
  ColumnPass(source, &column_dist2, &column_site);
  FeatureMap f = AllocateFeatureMap(source.size());
  std::vector<int> apex(w);          // q of the envelope's parabolas
  std::vector<double> start(w + 1);  // where each begins to be lowest
  for (int y = 0; y < h; ++y) {
    const int* g = &column_dist2[static_cast<std::size_t>(y) * w];
    int k = -1;
    for (int q = 0; q < w; ++q) {
      if (g[q] == kFar) continue;
      double s = -std::numeric_limits<double>::infinity();
      while (k >= 0) {
        const int p = apex[k];
        s = ((g[q] + double(q) * q) - (g[p] + double(p) * p)) / (2.0 * (q - p));
        if (s > start[k]) break;
        --k;
      }
      ++k;
      apex[k] = q;
      start[k] = k == 0 ? -std::numeric_limits<double>::infinity() : s;
      start[k + 1] = std::numeric_limits<double>::infinity();
    }
    int* d2 = f.dist2.ptr<int>(y);
    int* sx = f.site_x.ptr<int>(y);
    int* sy = f.site_y.ptr<int>(y);
    int j = 0;
    for (int x = 0; x < w; ++x) {
      if (k < 0) {
        d2[x] = kFar, sx[x] = sy[x] = kNoSite;
        continue;
      }
      while (j < k && start[j + 1] < x) ++j;
      const int q = apex[j];
      d2[x] = (x - q) * (x - q) + g[q];
      sx[x] = q;
      sy[x] = column_site[static_cast<std::size_t>(y) * w + q];
    }
  }
  return f;
}

// The paper's iterative propagation (section 3.3): every source is its own nearest point; sweeps down and
// up the region pass each pixel's nearest point on to its 8-neighbours when it is nearer to them than
// theirs (Danielsson 1980's vector propagation), repeated until no pixel changes (two or three rounds).
FeatureMap IterativeFeatureTransform(const cv::Mat& source) {
  const int w = source.cols, h = source.rows;
  FeatureMap f = AllocateFeatureMap(source.size());
  int* d2 = f.dist2.ptr<int>();  // freshly allocated, hence continuous
  int* sx = f.site_x.ptr<int>();
  int* sy = f.site_y.ptr<int>();
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int i = y * w + x;
      const bool s = source.at<uchar>(y, x) != 0;
      d2[i] = s ? 0 : kFar;
      sx[i] = s ? x : kNoSite;
      sy[i] = s ? y : kNoSite;
    }
  }
  // Takes the nearest point of neighbour (nx, ny) for (x, y) when it is nearer; 1 when it was.
  const auto relax = [&](int x, int y, int nx, int ny) {
    if (nx < 0 || ny < 0 || nx >= w || ny >= h) return 0;
    const int j = ny * w + nx, i = y * w + x;
    if (sx[j] == kNoSite) return 0;
    const int dx = x - sx[j], dy = y - sy[j], c = dx * dx + dy * dy;
    if (c >= d2[i]) return 0;
    d2[i] = c, sx[i] = sx[j], sy[i] = sy[j];
    return 1;
  };
  for (int changes = 1; changes > 0;) {
    changes = 0;
    for (int y = 0; y < h; ++y) {  // down: from the row above and the left, then from the right
      for (int x = 0; x < w; ++x) {
        changes +=
            relax(x, y, x - 1, y) + relax(x, y, x - 1, y - 1) + relax(x, y, x, y - 1) + relax(x, y, x + 1, y - 1);
      }
      for (int x = w - 1; x >= 0; --x) changes += relax(x, y, x + 1, y);
    }
    for (int y = h - 1; y >= 0; --y) {  // up: from the row below and the right, then from the left
      for (int x = w - 1; x >= 0; --x) {
        changes +=
            relax(x, y, x + 1, y) + relax(x, y, x + 1, y + 1) + relax(x, y, x, y + 1) + relax(x, y, x - 1, y + 1);
      }
      for (int x = 0; x < w; ++x) changes += relax(x, y, x - 1, y);
    }
  }
  return f;
}

FeatureMap FeatureTransform(const cv::Mat& source, DistanceMethod method) {
  return method == DistanceMethod::kExact ? ExactFeatureTransform(source) : IterativeFeatureTransform(source);
}

// The region the distances and directions are needed in: the face's bounding box, grown by the smoothing's
// reach and a ring of background (which makes the face's distances exact inside it), clipped to the image.
cv::Rect WorkRegion(const cv::Mat& face, const BackgroundContinuationOptions& options, cv::Size image) {
  const cv::Rect box = cv::boundingRect(face);
  const double sigma = std::max(options.normal_smoothing_px, options.gradient_smoothing_px);
  const int margin = 2 + static_cast<int>(std::ceil(3 * sigma));
  const cv::Rect grown(box.x - margin, box.y - margin, box.width + 2 * margin, box.height + 2 * margin);
  return grown & cv::Rect(cv::Point(0, 0), image);
}

// d(x, y) of eq. 9 at the face pixels: the distance of the pixel centre from the contour, which runs half
// way between face and background pixel centres.
cv::Mat FaceDistance(const FeatureMap& to_background, const cv::Mat& face) {
  cv::Mat d = cv::Mat::zeros(face.size(), CV_32F);
  for (int y = 0; y < face.rows; ++y) {
    for (int x = 0; x < face.cols; ++x) {
      if (face.at<uchar>(y, x))
        d.at<float>(y, x) = std::sqrt(static_cast<float>(to_background.dist2.at<int>(y, x))) - 0.5f;
    }
  }
  return d;
}

// The gradient of the face mask blurred by a Gaussian of standard deviation sigma_px, by correlation with
// the Gaussian's sampled derivative (exact for the blurred mask: differences of the blurred mask would bias
// an oblique contour's direction by up to 1 degree at sigma 1.5 px); central differences at sigma 0.
void MaskGradient(const cv::Mat& face, double sigma_px, cv::Mat* dx, cv::Mat* dy) {
  cv::Mat level;
  cv::compare(face, 0, level, cv::CMP_NE);
  level.convertTo(level, CV_32F, 1 / 255.0);
  cv::Mat smooth, derivative;
  if (sigma_px > 0) {
    const int radius = static_cast<int>(std::ceil(4 * sigma_px));
    smooth.create(2 * radius + 1, 1, CV_32F);
    derivative.create(2 * radius + 1, 1, CV_32F);
    double sum = 0;
    for (int i = -radius; i <= radius; ++i) sum += std::exp(-i * i / (2 * sigma_px * sigma_px));
    for (int i = -radius; i <= radius; ++i) {
      const double g = std::exp(-i * i / (2 * sigma_px * sigma_px)) / sum;
      smooth.at<float>(i + radius) = static_cast<float>(g);
      derivative.at<float>(i + radius) = static_cast<float>(i / (sigma_px * sigma_px) * g);
    }
  } else {
    smooth = (cv::Mat_<float>(3, 1) << 0, 1, 0);
    derivative = (cv::Mat_<float>(3, 1) << -0.5f, 0, 0.5f);
  }
  cv::sepFilter2D(level, *dx, CV_32F, derivative, smooth, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
  cv::sepFilter2D(level, *dy, CV_32F, smooth, derivative, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
}

float Bilinear(const cv::Mat& m, float x, float y) {
  x = std::clamp(x, 0.f, static_cast<float>(m.cols - 1));
  y = std::clamp(y, 0.f, static_cast<float>(m.rows - 1));
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
  const float fx = x - x0, fy = y - y0;
  return (1 - fy) * ((1 - fx) * m.at<float>(y0, x0) + fx * m.at<float>(y0, x1)) +
         fy * ((1 - fx) * m.at<float>(y1, x0) + fx * m.at<float>(y1, x1));
}

// The contour's unit normal (into the face) at the contour point nearest face pixel (x, y) at distance d:
// first at its nearest background pixel, then twice at the point d back along that normal (the nearest
// background pixel lies up to half a pixel beside the true foot point, an angle of 0.5 / radius on a
// curved contour).
cv::Vec2f ContourNormal(const cv::Mat& mask_dx, const cv::Mat& mask_dy, int x, int y, float d, cv::Point site) {
  cv::Vec2f n(mask_dx.at<float>(site), mask_dy.at<float>(site));
  if (n.dot(n) < 1e-6f) n = cv::Vec2f(static_cast<float>(x - site.x), static_cast<float>(y - site.y));
  n /= std::sqrt(n.dot(n));  // a face pixel is never its own nearest background pixel
  for (int iteration = 0; iteration < 2; ++iteration) {
    const float qx = x - d * n[0], qy = y - d * n[1];
    const cv::Vec2f m(Bilinear(mask_dx, qx, qy), Bilinear(mask_dy, qx, qy));
    const float norm = std::sqrt(m.dot(m));
    if (norm < 1e-3f) break;
    n = m / norm;
  }
  return n;
}

// g-hat of eq. 9. The gradient of the distance from a smooth contour is, at every point, the contour's
// normal at the nearest contour point; finite differences of the distance to a pixel staircase scatter by
// several degrees instead (3 to 11 degrees measured on a 30-degree line), which the reflection turns into a
// sideways error of 2 d times as much. So each face pixel takes the normal at its nearest background pixel,
// the gradient of the mask blurred by normal_smoothing_px (a staircase blurred by 1 px or more is a smooth
// ramp); the field is then smoothed by gradient_smoothing_px (its jumps at the face's corners become smooth
// turns) and normalised.
void Directions(const cv::Mat& face, const cv::Mat& d, const FeatureMap& to_background,
                const BackgroundContinuationOptions& options, cv::Mat* gx, cv::Mat* gy) {
  cv::Mat mask_dx, mask_dy;
  MaskGradient(face, options.normal_smoothing_px, &mask_dx, &mask_dy);
  *gx = cv::Mat::zeros(face.size(), CV_32F);
  *gy = cv::Mat::zeros(face.size(), CV_32F);
  const int w = face.cols, h = face.rows;
  // Deeper pixels are neither replaced nor within the smoothing's reach of a replaced one.
  const double reach_px = options.stripe_width_px + 3 * options.gradient_smoothing_px + 1;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (!face.at<uchar>(y, x) || d.at<float>(y, x) > reach_px) continue;
      const cv::Point site(to_background.site_x.at<int>(y, x), to_background.site_y.at<int>(y, x));
      const cv::Vec2f n = ContourNormal(mask_dx, mask_dy, x, y, d.at<float>(y, x), site);
      gx->at<float>(y, x) = n[0];
      gy->at<float>(y, x) = n[1];
    }
  }
  if (options.gradient_smoothing_px <= 0) return;
  cv::Mat sx, sy;  // zero outside the face: the blur's direction is the face's own directions' mean
  cv::GaussianBlur(*gx, sx, cv::Size(), options.gradient_smoothing_px, options.gradient_smoothing_px,
                   cv::BORDER_REPLICATE);
  cv::GaussianBlur(*gy, sy, cv::Size(), options.gradient_smoothing_px, options.gradient_smoothing_px,
                   cv::BORDER_REPLICATE);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float norm = std::sqrt(sx.at<float>(y, x) * sx.at<float>(y, x) + sy.at<float>(y, x) * sy.at<float>(y, x));
      if (!face.at<uchar>(y, x) || norm < 0.05f) continue;  // cancelled on a ridge of d: keep the unsmoothed
      gx->at<float>(y, x) = sx.at<float>(y, x) / norm;
      gy->at<float>(y, x) = sy.at<float>(y, x) / norm;
    }
  }
}

// Bilinear sample of the background at (x, y), clamped to the image: only background taps count, and the
// sample is valid when they carry at least half of the weight (the point lies on the background side).
template <typename Pixel>
bool SampleBackground(const cv::Mat& image, const cv::Mat& face, float x, float y, cv::Vec3f* colour) {
  x = std::clamp(x, 0.f, static_cast<float>(image.cols - 1));
  y = std::clamp(y, 0.f, static_cast<float>(image.rows - 1));
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, image.cols - 1), y1 = std::min(y0 + 1, image.rows - 1);
  const float fx = x - x0, fy = y - y0;
  const int tx[4] = {x0, x1, x0, x1}, ty[4] = {y0, y0, y1, y1};
  const float tw[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
  cv::Vec3f sum(0, 0, 0);
  float weight = 0;
  for (int t = 0; t < 4; ++t) {
    if (tw[t] <= 0 || face.at<uchar>(ty[t], tx[t])) continue;
    const Pixel& p = image.at<Pixel>(ty[t], tx[t]);
    sum += tw[t] * cv::Vec3f(static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2]));
    weight += tw[t];
  }
  if (weight < 0.5f) return false;
  *colour = sum / weight;
  return true;
}

struct Reflection {
  cv::Vec3f colour;
  cv::Vec2f offset;  // the point sampled minus the pixel, px
  int kind = 0;      // 0 = eq. 9's mirror point, 1 = shortened, 2 = nearest background pixel
};

// The colour reflected into face pixel (x, y) at distance d with unit direction g (into the face): the
// mirror point (x, y) - 2 d g; when that lies in the face (a concave contour, a thin background sliver),
// the reflection is shortened in steps of 0.5 px towards the contour; failing that, the nearest background
// pixel.
template <typename Pixel>
Reflection Reflect(const cv::Mat& image, const cv::Mat& face, int x, int y, float d, cv::Vec2f g, cv::Point nearest) {
  Reflection r;
  for (float t = 2 * d; t >= d - 1e-4f; t -= 0.5f) {
    const cv::Vec2f offset = -t * g;
    if (SampleBackground<Pixel>(image, face, x + offset[0], y + offset[1], &r.colour)) {
      r.offset = offset;
      r.kind = t == 2 * d ? 0 : 1;
      return r;
    }
  }
  const Pixel& p = image.at<Pixel>(nearest);
  r.colour = cv::Vec3f(static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2]));
  r.offset = cv::Vec2f(static_cast<float>(nearest.x - x), static_cast<float>(nearest.y - y));
  r.kind = 2;
  return r;
}

template <typename Pixel>
void Store(const cv::Vec3f& colour, Pixel* out) {
  for (int c = 0; c < 3; ++c) (*out)[c] = cv::saturate_cast<typename Pixel::value_type>(colour[c]);
}

// Replaces the stripe's pixels (eq. 9) in `out` (a copy of the image); region: the work region.
template <typename Pixel>
void ReplaceStripe(const cv::Mat& image, const cv::Mat& face, const cv::Rect& region, const cv::Mat& d,
                   const cv::Mat& gx, const cv::Mat& gy, const FeatureMap& to_background,
                   const BackgroundContinuationOptions& options, ContinuedBackground* out) {
  const float stripe = static_cast<float>(options.stripe_width_px);
  const float blend = static_cast<float>(std::min(options.inner_blend_px, options.stripe_width_px / 2));
  for (int ry = 0; ry < region.height; ++ry) {
    for (int rx = 0; rx < region.width; ++rx) {
      const int x = rx + region.x, y = ry + region.y;
      if (!face.at<uchar>(y, x)) continue;
      const float dist = d.at<float>(ry, rx);
      out->distance_px.at<float>(y, x) = dist;
      const float weight = blend > 0 ? std::clamp((stripe - dist) / blend, 0.f, 1.f) : (dist <= stripe ? 1.f : 0.f);
      if (weight <= 0) continue;
      const cv::Point nearest(to_background.site_x.at<int>(ry, rx) + region.x,
                              to_background.site_y.at<int>(ry, rx) + region.y);
      const cv::Vec2f g(gx.at<float>(ry, rx), gy.at<float>(ry, rx));
      const Reflection r = Reflect<Pixel>(image, face, x, y, dist, g, nearest);
      const Pixel& original = image.at<Pixel>(y, x);
      const cv::Vec3f o(static_cast<float>(original[0]), static_cast<float>(original[1]),
                        static_cast<float>(original[2]));
      Store(weight * r.colour + (1 - weight) * o, &out->image.at<Pixel>(y, x));
      out->warp.at<cv::Vec2f>(y, x) = r.offset;
      out->filled.at<uchar>(y, x) = 255;
      ++out->num_filled;
      out->num_shortened += r.kind == 1;
      out->num_nearest += r.kind == 2;
    }
  }
}

void CheckInputs(const cv::Mat& image, const cv::Mat& face_mask) {
  if (image.empty()) throw OptionsError("ContinueBackground: image is empty");
  if (image.type() != CV_8UC3 && image.type() != CV_32FC3) {
    throw OptionsError("ContinueBackground: image type " + cv::typeToString(image.type()) +
                       ": expected CV_8UC3 or CV_32FC3");
  }
  if (face_mask.type() != CV_8UC1) {
    throw OptionsError("ContinueBackground: face_mask type " + cv::typeToString(face_mask.type()) +
                       ": expected CV_8UC1");
  }
  if (face_mask.size() != image.size()) {
    throw OptionsError("ContinueBackground: face_mask size " + std::to_string(face_mask.cols) + " x " +
                       std::to_string(face_mask.rows) + ": expected the image's " + std::to_string(image.cols) + " x " +
                       std::to_string(image.rows));
  }
}

}  // namespace

ContinuedBackground ContinueBackground(const cv::Mat& image, const cv::Mat& face_mask,
                                       const BackgroundContinuationOptions& options) {
  options.Check();
  CheckInputs(image, face_mask);
  ContinuedBackground out;
  out.image = image.clone();
  out.distance_px = cv::Mat::zeros(image.size(), CV_32F);
  out.warp = cv::Mat::zeros(image.size(), CV_32FC2);
  out.filled = cv::Mat::zeros(image.size(), CV_8U);
  const int num_face = cv::countNonZero(face_mask);
  if (num_face == 0) return out;
  if (num_face == static_cast<int>(image.total())) {
    out.no_background = true;
    return out;
  }
  const cv::Rect region = WorkRegion(face_mask, options, image.size());
  const cv::Mat face = face_mask(region);
  cv::Mat background;
  cv::compare(face, 0, background, cv::CMP_EQ);
  const FeatureMap to_background = FeatureTransform(background, options.method);
  const cv::Mat d = FaceDistance(to_background, face);
  cv::Mat gx, gy;
  Directions(face, d, to_background, options, &gx, &gy);
  if (image.type() == CV_8UC3) {
    ReplaceStripe<cv::Vec3b>(image, face_mask, region, d, gx, gy, to_background, options, &out);
  } else {
    ReplaceStripe<cv::Vec3f>(image, face_mask, region, d, gx, gy, to_background, options, &out);
  }
  return out;
}

}  // namespace mm
