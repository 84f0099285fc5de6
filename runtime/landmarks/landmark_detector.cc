// The only file that includes dlib (its headers are heavy and template-laden).
//
// Pixel convention: dlib samples its pixel (x, y) at integer coordinates and its rectangles are inclusive
// pixel ranges, so a dlib point is already in our convention (formats/landmarks.h, centre of the top-left
// pixel at (0, 0)); a dlib rectangle l..r becomes the edges l - 0.5 .. r + 0.5. Doubling an image with
// cv::resize (bilinear, centre-aligned) maps x to 2 x + 0.5; for a scale s, x_scaled = s (x + 0.5) - 0.5.
#include "runtime/landmarks/landmark_detector.h"

#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_processing/shape_predictor.h>
#include <dlib/opencv/cv_image.h>
#include <dlib/serialize.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <utility>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/landmarks/ibug68.h"

namespace mm {
namespace {

// The image as dlib reads it: 8-bit grey or BGR (BGRA loses its alpha), doubled `upsample_steps` times.
struct DlibInput {
  cv::Mat pixels;
  double scale = 1;  // pixels of `pixels` per pixel of the caller's image
};

std::string TypeName(const cv::Mat& image) {
  std::ostringstream out;
  const int depth = image.depth();
  const char* names[] = {"8U", "8S", "16U", "16S", "32S", "32F", "64F", "16F"};
  out << "CV_" << (depth >= 0 && depth < 8 ? names[depth] : "?") << "C" << image.channels();
  return out.str();
}

DlibInput PrepareInput(const cv::Mat& image, const std::string& image_name, int upsample_steps) {
  if (image.empty()) throw FormatError(image_name, "image", "a non-empty image", "an empty one");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    throw FormatError(image_name, "pixel type", "8-bit grey, BGR or BGRA (CV_8UC1, CV_8UC3, CV_8UC4)", TypeName(image));
  }
  DlibInput input;
  if (image.channels() == 4) {
    cv::cvtColor(image, input.pixels, cv::COLOR_BGRA2BGR);
  } else {
    input.pixels = image;
  }
  if (upsample_steps > 0) {
    input.scale = std::ldexp(1.0, upsample_steps);
    cv::Mat doubled;
    cv::resize(input.pixels, doubled, cv::Size(image.cols << upsample_steps, image.rows << upsample_steps), 0, 0,
               cv::INTER_LINEAR);
    input.pixels = doubled;
  }
  return input;
}

// Calls f with the dlib view of the pixels (no copy).
template <typename F>
auto WithDlibImage(const cv::Mat& pixels, F&& f) {
  if (pixels.channels() == 1) return f(dlib::cv_image<unsigned char>(pixels));
  return f(dlib::cv_image<dlib::bgr_pixel>(pixels));
}

// A coordinate of the caller's image to the scaled one and back (module comment).
double ToScaled(double x, double scale) { return scale * (x + 0.5) - 0.5; }
double FromScaled(double x, double scale) { return (x + 0.5) / scale - 0.5; }

FaceBox FromDlib(const dlib::rect_detection& detection, double scale) {
  const dlib::rectangle& r = detection.rect;
  const double left = FromScaled(r.left() - 0.5, scale), right = FromScaled(r.right() + 0.5, scale);
  const double top = FromScaled(r.top() - 0.5, scale), bottom = FromScaled(r.bottom() + 0.5, scale);
  FaceBox face;
  face.box_px = cv::Rect2d(left, top, right - left, bottom - top);
  face.score = detection.detection_confidence;
  face.subdetector = static_cast<int>(detection.weight_index);
  return face;
}

dlib::rectangle ToDlib(const cv::Rect2d& box_px, double scale) {
  const auto pixel = [scale](double edge, double inward) {
    return static_cast<long>(std::lround(ToScaled(edge, scale) + inward));
  };
  return dlib::rectangle(pixel(box_px.x, 0.5), pixel(box_px.y, 0.5), pixel(box_px.x + box_px.width, -0.5),
                         pixel(box_px.y + box_px.height, -0.5));
}

}  // namespace

// ---- FaceDetector ----

void FaceDetectorOptions::Check() const {
  const OptionChecker check("FaceDetectorOptions");
  check.Require(upsample_steps >= 0 && upsample_steps <= 3, "upsample_steps", upsample_steps, "must be in 0..3");
  check.Require(std::isfinite(score_threshold) && score_threshold >= -1 && score_threshold <= 1, "score_threshold",
                score_threshold, "must be in -1..1");
}

struct FaceDetector::Impl {
  dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();

  std::vector<FaceBox> Run(const DlibInput& input, double score_threshold) {
    std::vector<dlib::rect_detection> detections;
    WithDlibImage(input.pixels, [&](const auto& view) { detector(view, detections, score_threshold); });
    std::vector<FaceBox> faces;
    faces.reserve(detections.size());
    for (const auto& d : detections) faces.push_back(FromDlib(d, input.scale));
    std::stable_sort(faces.begin(), faces.end(), [](const FaceBox& a, const FaceBox& b) {
      return a.Area() != b.Area() ? a.Area() > b.Area() : a.score > b.score;
    });
    return faces;
  }
};

FaceDetector::FaceDetector(const FaceDetectorOptions& options) : options_(options) {
  options_.Check();
  impl_ = std::make_unique<Impl>();
}
FaceDetector::~FaceDetector() = default;
FaceDetector::FaceDetector(FaceDetector&&) noexcept = default;
FaceDetector& FaceDetector::operator=(FaceDetector&&) noexcept = default;

std::vector<FaceBox> FaceDetector::Detect(const cv::Mat& image, const std::string& image_name) {
  return impl_->Run(PrepareInput(image, image_name, options_.upsample_steps), options_.score_threshold);
}

// ---- ShapePredictor68 ----

// dlib::shape_predictor's data, read from its file in dlib's own order (dlib's deserialize for
// shape_predictor), so that Predict can evaluate the same cascade of regression trees and keep the
// unrounded positions that dlib's operator() rounds to whole pixels.
struct ShapePredictor68::Impl {
  dlib::matrix<float, 0, 1> initial_shape;  // the mean shape in the box's unit square, x0 y0 x1 y1 ...
  std::vector<std::vector<dlib::impl::regression_tree>> forests;  // one forest per cascade stage
  std::vector<std::vector<unsigned long>> anchor_idx;             // per stage: the point each feature hangs on
  std::vector<std::vector<dlib::vector<float, 2>>> deltas;        // per stage: its offset from that point

  void Read(std::istream& in, const std::string& path);
  void CheckStructure(const std::string& path) const;

  template <typename Image>
  std::vector<Eigen::Vector2d> Run(const Image& image, const dlib::rectangle& rect) const {
    dlib::matrix<float, 0, 1> shape = initial_shape;
    std::vector<float> feature_pixel_values;
    for (std::size_t stage = 0; stage < forests.size(); ++stage) {
      dlib::impl::extract_feature_pixel_values(image, rect, shape, initial_shape, anchor_idx[stage], deltas[stage],
                                               feature_pixel_values);
      unsigned long leaf = 0;
      for (const auto& tree : forests[stage]) shape += tree(feature_pixel_values, leaf);
    }
    const dlib::point_transform_affine to_image = dlib::impl::unnormalizing_tform(rect);
    std::vector<Eigen::Vector2d> points(ibug68::kCount);
    for (int i = 0; i < ibug68::kCount; ++i) {
      const dlib::vector<double, 2> p = to_image(dlib::impl::location(shape, i));
      points[i] = Eigen::Vector2d(p.x(), p.y());
    }
    return points;
  }
};

void ShapePredictor68::Impl::Read(std::istream& in, const std::string& path) {
  try {
    int version = 0;
    dlib::deserialize(version, in);
    if (version != 1) {
      throw FormatError(path, "shape predictor version", "1 (a dlib shape_predictor file)", std::to_string(version));
    }
    dlib::deserialize(initial_shape, in);
    dlib::deserialize(forests, in);
    dlib::deserialize(anchor_idx, in);
    dlib::deserialize(deltas, in);
  } catch (const FormatError&) {
    throw;
  } catch (const std::exception& e) {  // dlib::serialization_error, or std::bad_alloc from a damaged size
    std::string what = e.what();
    what = what.substr(0, what.find('\n'));
    throw FormatError(path, "shape predictor", "a dlib shape_predictor file", "unreadable (" + what + ")");
  }
  CheckStructure(path);
}

// dlib is built without its run-time checks (DLIB_DISABLE_ASSERTS): a damaged file must fail here, not
// read out of bounds in Run.
void ShapePredictor68::Impl::CheckStructure(const std::string& path) const {
  const auto fail = [&path](const std::string& item, const std::string& expected, const std::string& found) {
    throw FormatError(path, item, expected, found);
  };
  if (initial_shape.size() != 2 * ibug68::kCount) {
    fail("parts", "68 (the iBUG 68-point model)", std::to_string(initial_shape.size() / 2));
  }
  if (forests.empty() || anchor_idx.size() != forests.size() || deltas.size() != forests.size()) {
    fail("cascade stages", "the same non-zero number of forests, anchors and deltas",
         std::to_string(forests.size()) + ", " + std::to_string(anchor_idx.size()) + ", " +
             std::to_string(deltas.size()));
  }
  for (std::size_t stage = 0; stage < forests.size(); ++stage) {
    const std::string where = "stage " + std::to_string(stage);
    if (anchor_idx[stage].size() != deltas[stage].size()) fail(where, "one anchor per feature pixel", "a mismatch");
    for (unsigned long a : anchor_idx[stage]) {
      if (a >= static_cast<unsigned long>(ibug68::kCount)) fail(where + " anchor", "0..67", std::to_string(a));
    }
    for (const auto& tree : forests[stage]) {
      if (tree.leaf_values.size() != tree.splits.size() + 1) fail(where, "a full binary tree", "a damaged tree");
      for (const auto& split : tree.splits) {
        if (split.idx1 >= deltas[stage].size() || split.idx2 >= deltas[stage].size()) {
          fail(where + " split", "a feature index below " + std::to_string(deltas[stage].size()), "one beyond");
        }
      }
      for (const auto& leaf : tree.leaf_values) {
        if (leaf.size() != initial_shape.size()) fail(where + " leaf", "136 values", std::to_string(leaf.size()));
      }
    }
  }
}

ShapePredictor68::ShapePredictor68(const std::string& path) : path_(path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    throw FormatError(path, "shape predictor",
                      "dlib's 68-point face landmark model (Debian package libdlib-data installs it as " +
                          std::string(kDefaultShapePredictorPath) + ")",
                      "no such file");
  }
  CheckReadableFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FormatError(path, "shape predictor", "a readable file", "cannot open it");
  auto impl = std::make_unique<Impl>();
  impl->Read(in, path);
  impl_ = std::move(impl);
}
ShapePredictor68::~ShapePredictor68() = default;
ShapePredictor68::ShapePredictor68(ShapePredictor68&&) noexcept = default;
ShapePredictor68& ShapePredictor68::operator=(ShapePredictor68&&) noexcept = default;

namespace {

// The 68 points of `face` predicted on the (possibly scaled) input, in the caller's pixels.
template <typename PredictorImpl>
Landmarks2D PredictOn(const PredictorImpl& impl, const DlibInput& input, const FaceBox& face,
                      const std::string& image_name) {
  const dlib::rectangle rect = ToDlib(face.box_px, input.scale);
  std::vector<Eigen::Vector2d> points =
      WithDlibImage(input.pixels, [&](const auto& view) { return impl.Run(view, rect); });
  Landmarks2D landmarks;
  landmarks.points.reserve(points.size());
  for (int i = 0; i < ibug68::kCount; ++i) {
    landmarks.points.emplace_back(FromScaled(points[i].x(), input.scale), FromScaled(points[i].y(), input.scale));
    landmarks.ids.push_back(i);
  }
  landmarks.image_path = image_name;
  return landmarks;
}

}  // namespace

Landmarks2D ShapePredictor68::Predict(const cv::Mat& image, const FaceBox& face, const std::string& image_name) const {
  return PredictOn(*impl_, PrepareInput(image, image_name, 0), face, image_name);
}

// ---- LandmarkDetector ----

void LandmarkDetectorOptions::Check() const {
  const OptionChecker check("LandmarkDetectorOptions");
  check.Require(!predictor_path.empty(), "predictor_path", "\"\"", "must name dlib's 68-point model file");
  check.Nested("faces", faces);
}

namespace {
const LandmarkDetectorOptions& Checked(const LandmarkDetectorOptions& options) {
  options.Check();
  return options;
}
}  // namespace

LandmarkDetector::LandmarkDetector(const LandmarkDetectorOptions& options)
    : faces_(Checked(options).faces), predictor_(std::make_shared<const ShapePredictor68>(options.predictor_path)) {}

LandmarkDetector::LandmarkDetector(std::shared_ptr<const ShapePredictor68> predictor, const FaceDetectorOptions& faces)
    : faces_(faces), predictor_(std::move(predictor)) {
  if (!predictor_) throw OptionsError("LandmarkDetector: predictor = null: must be a loaded ShapePredictor68");
}

DetectedFace LandmarkDetector::Detect(const cv::Mat& image, const std::string& image_name, int face_index) {
  if (face_index < 0) {
    throw OptionsError("LandmarkDetector::Detect: face_index = " + std::to_string(face_index) + ": must be >= 0");
  }
  const FaceDetectorOptions& o = faces_.options();
  const DlibInput input = PrepareInput(image, image_name, o.upsample_steps);
  const std::vector<FaceBox> faces = faces_.impl_->Run(input, o.score_threshold);
  if (face_index >= static_cast<int>(faces.size())) {
    std::ostringstream expected;
    expected << (face_index == 0 ? "a frontal face" : "at least " + std::to_string(face_index + 1) + " faces")
             << " (dlib's HOG detector, image doubled " << o.upsample_steps << " times, faces down to about "
             << std::lround(80.0 / input.scale) << " px)";
    throw FormatError(image_name, "face", expected.str(), faces.empty() ? "none" : std::to_string(faces.size()));
  }
  DetectedFace result;
  result.face = faces[face_index];
  result.faces_found = static_cast<int>(faces.size());
  result.landmarks = PredictOn(*predictor_->impl_, input, result.face, image_name);
  return result;
}

std::vector<DetectedFace> LandmarkDetector::DetectAll(const cv::Mat& image, const std::string& image_name) {
  const FaceDetectorOptions& o = faces_.options();
  const DlibInput input = PrepareInput(image, image_name, o.upsample_steps);
  const std::vector<FaceBox> faces = faces_.impl_->Run(input, o.score_threshold);
  std::vector<DetectedFace> result(faces.size());
  for (std::size_t k = 0; k < faces.size(); ++k) {
    result[k].face = faces[k];
    result[k].faces_found = static_cast<int>(faces.size());
    result[k].landmarks = PredictOn(*predictor_->impl_, input, faces[k], image_name);
  }
  return result;
}

}  // namespace mm
