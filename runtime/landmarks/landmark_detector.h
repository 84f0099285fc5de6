// Automatic feature points for the fit of seed paper section 3.1 (the image points of eq. (7)), when the
// user gives none: dlib's HOG frontal face detector finds the faces, and dlib's 68-point shape predictor
// (an ensemble of regression trees, Kazemi and Sullivan 2014) places the iBUG 68 points on one of them.
// dlib stays inside landmark_detector.cc; this header needs only OpenCV and formats/.
//
// Coordinates: pixels, x right, y down, the centre of the top-left pixel at (0, 0) (formats/landmarks.h);
// that is dlib's own convention (its pixel (x, y) is sampled at integer coordinates), so points pass
// through unchanged. dlib's predictor rounds its points to whole pixels; ours evaluates the same trees and
// returns the unrounded positions (landmark_detector.cc).
//
// Licence: the 68-point model was trained on the iBUG 300-W data, whose terms exclude commercial use
// (kDlibModelLicenceNote). The manual path (the user's own .pts or JSON points) needs none of this.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "formats/landmarks.h"

namespace mm {

// Debian's libdlib-data installs the model here.
inline constexpr const char* kDefaultShapePredictorPath = "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";

// For --help and the README wherever the automatic points are used.
inline constexpr const char* kDlibModelLicenceNote =
    "Automatic feature points use dlib's 68-point shape predictor (Debian package libdlib-data), trained on "
    "the iBUG 300-W face data set, whose licence excludes commercial use; its authors ask that the trained "
    "model not be used in a commercial product. For commercial work, give your own feature points "
    "(--landmarks FILE) instead.";

struct FaceDetectorOptions {
  // Times the image is doubled (bilinear) before detection, 0..3. dlib's detector looks for faces of at
  // least about 80 x 80 px, so with n doublings it finds faces down to about 80 / 2^n px; each doubling
  // costs about 4 times the time.
  int upsample_steps = 0;
  // Added to the detector's decision threshold (dlib's adjust_threshold): negative finds more faces, and
  // more false ones. -1..1.
  double score_threshold = 0.0;
  void Check() const;
};

// A detected face. The box's edges in pixel coordinates: the box of pixel columns l..r (inclusive) spans
// x = l - 0.5 .. r + 0.5 (centres at integers). dlib's boxes are tight: roughly brows to chin, and less than
// the face's full width; the jaw line and chin often reach beyond them.
struct FaceBox {
  cv::Rect2d box_px;
  double score = 0;     // the detector's confidence (> score_threshold)
  int subdetector = 0;  // which of dlib's five HOG filters fired (0 frontal, 1 left, 2 right, 3-4 tilted)
  double Area() const { return box_px.width * box_px.height; }
};

// dlib's HOG frontal face detector (no model file needed). Not thread-safe (the detector keeps scratch
// buffers): one object per thread. Creating one takes about 0.6 s (dlib decodes its built-in filters).
class FaceDetector {
 public:
  explicit FaceDetector(const FaceDetectorOptions& options = {});
  ~FaceDetector();
  FaceDetector(FaceDetector&&) noexcept;
  FaceDetector& operator=(FaceDetector&&) noexcept;

  // The faces in `image` (8-bit grey, BGR or BGRA), the largest box first (equal areas: higher score
  // first); possibly none. `image_name` names the image in errors. Throws FormatError for an empty image
  // or another pixel type.
  std::vector<FaceBox> Detect(const cv::Mat& image, const std::string& image_name);

  const FaceDetectorOptions& options() const { return options_; }

 private:
  friend class LandmarkDetector;  // detects and predicts on one prepared (doubled) image
  struct Impl;
  FaceDetectorOptions options_;
  std::unique_ptr<Impl> impl_;
};

// dlib's 68-point shape predictor, loaded once (the ~100 MB model file takes about a second): Predict is
// const and safe to call from several threads at once.
class ShapePredictor68 {
 public:
  // Throws FormatError naming the file when it is missing (and which Debian package provides the default
  // one), unreadable, not a dlib shape predictor, damaged, or not a 68-point model.
  explicit ShapePredictor68(const std::string& path = kDefaultShapePredictorPath);
  ~ShapePredictor68();
  ShapePredictor68(ShapePredictor68&&) noexcept;
  ShapePredictor68& operator=(ShapePredictor68&&) noexcept;

  // The 68 points (ids 0..67 in iBUG order, image_path = image_name) of the face in `face` (a box from
  // FaceDetector on the same image, or one of the same kind). Points may lie outside the image where the
  // face does. Throws FormatError for an empty image or another pixel type than 8-bit grey, BGR or BGRA.
  Landmarks2D Predict(const cv::Mat& image, const FaceBox& face, const std::string& image_name) const;

  const std::string& path() const { return path_; }

 private:
  friend class LandmarkDetector;
  struct Impl;
  std::string path_;
  std::unique_ptr<const Impl> impl_;
};

struct LandmarkDetectorOptions {
  std::string predictor_path = kDefaultShapePredictorPath;
  FaceDetectorOptions faces;
  void Check() const;
};

struct DetectedFace {
  FaceBox face;           // the chosen face, in the input image's pixels
  int faces_found = 0;    // how many the detector found
  Landmarks2D landmarks;  // its 68 points
};

// Faces and points in one object: loads the predictor once, then serves any number of images. Not
// thread-safe (the face detector): one object per thread, or share a ShapePredictor68 between threads and
// give each its own FaceDetector.
class LandmarkDetector {
 public:
  explicit LandmarkDetector(const LandmarkDetectorOptions& options = {});
  // With a predictor that is already loaded (shared with other detectors, e.g. one per thread).
  LandmarkDetector(std::shared_ptr<const ShapePredictor68> predictor, const FaceDetectorOptions& faces);

  // The face with index `face_index` in the detector's order (0 = the largest) and its 68 points. With
  // upsample_steps > 0 the points are predicted on the doubled image too (finer sampling of small faces)
  // and mapped back. Throws FormatError "IMAGE: face: expected ..., found none" when no face is found, or
  // "found N" when face_index >= N; FormatError for an empty image or another pixel type.
  DetectedFace Detect(const cv::Mat& image, const std::string& image_name, int face_index = 0);

  // Every face found (the largest first), each with its 68 points; empty when there is none. The
  // errors of Detect except "no face".
  std::vector<DetectedFace> DetectAll(const cv::Mat& image, const std::string& image_name);

  FaceDetector& faces() { return faces_; }
  const ShapePredictor68& predictor() const { return *predictor_; }
  const std::shared_ptr<const ShapePredictor68>& shared_predictor() const { return predictor_; }

 private:
  FaceDetector faces_;
  std::shared_ptr<const ShapePredictor68> predictor_;  // never null
};

}  // namespace mm
