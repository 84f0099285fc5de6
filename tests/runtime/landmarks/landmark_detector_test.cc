#include "runtime/landmarks/landmark_detector.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/landmarks/ibug68.h"
#include "tests/runtime/landmarks/real_inputs.h"
#include "tests/runtime/test_models.h"

namespace mm {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

// Loaded once per test process (ctest runs every test in its own process).
LandmarkDetector& SharedDetector() {
  static LandmarkDetector detector = [] {
    const auto start = Clock::now();
    LandmarkDetector d;
    std::printf("[ measured ] loading %s: %.2f s\n", kDefaultShapePredictorPath, Seconds(start));
    return d;
  }();
  return detector;
}

Eigen::Vector2d Mean(const Landmarks2D& l, int first, int last) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int i = first; i < last; ++i) sum += l.points[i];
  return sum / (last - first);
}

std::string OneLine(const std::exception& e) {
  const std::string what = e.what();
  EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  return what;
}

// ---- options and errors (no real inputs needed) ----

TEST(LandmarkDetectorOptions, CheckNamesTheFieldAndRule) {
  FaceDetectorOptions faces;
  EXPECT_EQ(OptionsProblem(faces), "");
  faces.upsample_steps = 4;
  EXPECT_EQ(OptionsProblem(faces), "FaceDetectorOptions.upsample_steps = 4: must be in 0..3");
  faces.upsample_steps = -1;
  EXPECT_NE(OptionsProblem(faces), "");
  faces = {};
  faces.score_threshold = std::nan("");
  EXPECT_NE(OptionsProblem(faces).find("FaceDetectorOptions.score_threshold"), std::string::npos);

  LandmarkDetectorOptions options;
  EXPECT_EQ(OptionsProblem(options), "");
  options.faces.upsample_steps = 5;
  EXPECT_EQ(OptionsProblem(options),
            "LandmarkDetectorOptions.faces: FaceDetectorOptions.upsample_steps = 5: must be in 0..3");
  options = {};
  options.predictor_path.clear();
  EXPECT_NE(OptionsProblem(options).find("LandmarkDetectorOptions.predictor_path"), std::string::npos);
  EXPECT_THROW(FaceDetector(FaceDetectorOptions{7, 0}), OptionsError);
}

TEST(ShapePredictor68, MissingFileNamesTheDebianPackage) {
  const std::string path = "/nonexistent/shape_predictor_68_face_landmarks.dat";
  try {
    ShapePredictor68 predictor(path);
    FAIL() << "no error for a missing predictor";
  } catch (const FormatError& e) {
    const std::string what = OneLine(e);
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(what.find("libdlib-data"), std::string::npos) << what;
    EXPECT_EQ(e.found(), "no such file");
  }
}

TEST(ShapePredictor68, DamagedFilesAreFormatErrors) {
  const std::string dir = testing::TempDir("landmarks-damaged");
  // Not a dlib file at all.
  const std::string text = dir + "/text.dat";
  std::ofstream(text) << "version: 1\nn_points: 68\n{\n}\n";
  EXPECT_THROW(ShapePredictor68{text}, FormatError);
  try {
    ShapePredictor68 p(text);
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), text);
    OneLine(e);
  }
  // The real model cut after its first megabyte: the stream ends inside the forests.
  if (std::filesystem::exists(kDefaultShapePredictorPath)) {
    const std::string cut = dir + "/cut.dat";
    std::ifstream in(kDefaultShapePredictorPath, std::ios::binary);
    std::vector<char> head(1 << 20);
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    std::ofstream(cut, std::ios::binary).write(head.data(), in.gcount());
    try {
      ShapePredictor68 p(cut);
      FAIL() << "no error for a truncated predictor";
    } catch (const FormatError& e) {
      EXPECT_EQ(e.file(), cut);
      OneLine(e);
    }
  }
  std::filesystem::remove_all(dir);
}

TEST(FaceDetector, BadImagesAreFormatErrorsNamingTheImage) {
  FaceDetector detector;
  try {
    detector.Detect(cv::Mat(), "empty.png");
    FAIL() << "no error for an empty image";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), "empty.png");
    OneLine(e);
  }
  try {
    detector.Detect(cv::Mat(48, 64, CV_16UC3, cv::Scalar::all(0)), "deep.png");
    FAIL() << "no error for a 16-bit image";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), "deep.png");
    EXPECT_EQ(e.found(), "CV_16UC3");
  }
  EXPECT_TRUE(detector.Detect(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)), "grey.png").empty());
  EXPECT_TRUE(detector.Detect(cv::Mat(480, 640, CV_8UC4, cv::Scalar(10, 200, 30, 255)), "bgra.png").empty());
}

TEST(LandmarkDetector, NoFaceIsAOneLineErrorNamingTheImage) {
  cv::Mat noise(480, 640, CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(255));
  try {
    SharedDetector().Detect(noise, "noise.png");
    FAIL() << "a face found in uniform noise";
  } catch (const FormatError& e) {
    const std::string what = OneLine(e);
    EXPECT_EQ(e.file(), "noise.png");
    EXPECT_EQ(e.item(), "face");
    EXPECT_EQ(e.found(), "none");
  }
}

// ---- the real inputs ----

// No face in scikit-image's photographs without people (the backgrounds of the synthetic renders): a
// false face there would also be a false face behind every synthetic test render.
TEST(FaceDetector, NoFaceInTheBackgroundPhotographs) {
  FaceDetector detector;
  int checked = 0;
  for (const char* name : {"coffee.png", "rocket.jpg", "motorcycle_left.png", "hubble_deep_field.jpg", "brick.png",
                           "grass.png", "gravel.png"}) {
    const std::string path = testing::RealInputPath(std::string("backgrounds/") + name);
    if (path.empty()) continue;
    const cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(image.empty()) << path;
    const std::vector<FaceBox> faces = detector.Detect(image, path);
    EXPECT_TRUE(faces.empty()) << path << ": " << faces.size() << " faces, the first at " << faces[0].box_px;
    ++checked;
  }
  if (checked == 0) GTEST_SKIP() << testing::RealInputMissing("backgrounds/");
}

struct Portrait {
  const char* file;
  int channels;  // as stored: Marie Curie's photograph is grey
};

void PrintTo(const Portrait& portrait, std::ostream* out) { *out << portrait.file; }  // stable ctest names

class RealPortrait : public ::testing::TestWithParam<Portrait> {};

// One face (the largest), all 68 points on it, in anatomical order.
TEST_P(RealPortrait, OneFaceAndSixtyEightPlausiblePoints) {
  MM_LOAD_REAL_INPUT_OR_SKIP(image, GetParam().file);
  ASSERT_EQ(image.channels(), GetParam().channels) << image_path;
  const auto start = Clock::now();
  const DetectedFace found = SharedDetector().Detect(image, image_path);
  std::printf("[ measured ] %s (%d x %d): %d face(s), box %.0f x %.0f px at (%.1f, %.1f), score %.2f, %.3f s\n",
              GetParam().file, image.cols, image.rows, found.faces_found, found.face.box_px.width,
              found.face.box_px.height, found.face.box_px.x, found.face.box_px.y, found.face.score, Seconds(start));
  EXPECT_EQ(found.faces_found, 1);
  const Landmarks2D& l = found.landmarks;
  ASSERT_EQ(l.points.size(), 68u);
  EXPECT_EQ(l.image_path, image_path);
  EXPECT_NO_THROW(ValidateLandmarks(l, image_path));

  // dlib's box is tight (brows to chin): grown by 30 % of its size on every side it holds the whole face.
  const cv::Rect2d& b = found.face.box_px;
  const cv::Rect2d grown(b.x - 0.3 * b.width, b.y - 0.3 * b.height, 1.6 * b.width, 1.6 * b.height);
  for (int i = 0; i < 68; ++i) {
    const Eigen::Vector2d& p = l.points[i];
    EXPECT_TRUE(p.x() >= -0.5 && p.x() <= image.cols - 0.5 && p.y() >= -0.5 && p.y() <= image.rows - 0.5)
        << "point " << i << " (" << p.transpose() << ") outside the image";
    EXPECT_TRUE(p.x() >= grown.x && p.x() <= grown.x + grown.width && p.y() >= grown.y &&
                p.y() <= grown.y + grown.height)
        << "point " << i << " (" << p.transpose() << ") outside the grown box " << grown;
  }

  // Anatomical order in an upright, roughly frontal face (the person's right on the image's left).
  const auto& P = l.points;
  EXPECT_LT(P[36].x(), P[39].x());  // right eye: outer corner left of inner corner
  EXPECT_LT(P[39].x(), P[42].x());  // inner corners in order
  EXPECT_LT(P[42].x(), P[45].x());  // left eye: inner corner left of outer corner
  EXPECT_LT(P[0].x(), P[ibug68::kChin].x());
  EXPECT_LT(P[ibug68::kChin].x(), P[16].x());
  EXPECT_LT(P[48].x(), P[54].x());  // mouth corners
  const Eigen::Vector2d right_eye = Mean(l, ibug68::kRightEyeFirst, ibug68::kRightEyeLast);
  const Eigen::Vector2d left_eye = Mean(l, ibug68::kLeftEyeFirst, ibug68::kLeftEyeLast);
  const Eigen::Vector2d mouth = Mean(l, ibug68::kOuterLipsFirst, ibug68::kOuterLipsLast);
  EXPECT_LT(Mean(l, ibug68::kRightBrowFirst, ibug68::kRightBrowLast).y(), right_eye.y());  // brows above eyes
  EXPECT_LT(Mean(l, ibug68::kLeftBrowFirst, ibug68::kLeftBrowLast).y(), left_eye.y());
  const Eigen::Vector2d tip = P[ibug68::kNoseTip];
  EXPECT_GT(tip.y(), std::max(right_eye.y(), left_eye.y()));  // nose tip below the eyes ...
  EXPECT_LT(tip.y(), mouth.y());                              // ... above the mouth ...
  EXPECT_GT(tip.x(), P[36].x());                              // ... and between the outer eye corners
  EXPECT_LT(tip.x(), P[45].x());
  EXPECT_LT(P[51].y(), P[57].y());             // upper lip above lower lip
  EXPECT_GT(P[ibug68::kChin].y(), P[57].y());  // chin below the mouth
  // Eye centres about 0.45 of the face's width apart (interpupillary ~63 mm over a face ~140 mm wide);
  // dlib's box is about the face's width, so the ratio lies within 0.3..0.6 for any adult face.
  const double eye_distance_px = (left_eye - right_eye).norm();
  std::printf("[ measured ] %s: eye-centre distance %.1f px = %.3f of the box width\n", GetParam().file,
              eye_distance_px, eye_distance_px / b.width);
  EXPECT_GT(eye_distance_px / b.width, 0.3);
  EXPECT_LT(eye_distance_px / b.width, 0.6);
}

Landmarks2D MirrorBack(const Landmarks2D& flipped, int width) {
  Landmarks2D back = flipped;
  for (int i = 0; i < 68; ++i) {
    const Eigen::Vector2d& p = flipped.points[ibug68::kMirror[i]];
    back.points[i] = Eigen::Vector2d(width - 1 - p.x(), p.y());  // pixel centres at integers: x -> W - 1 - x
  }
  return back;
}

// Edges map like points, x -> W - 1 - x: the box of columns l..r (edges l - 0.5, r + 0.5) becomes the box
// of columns W - 1 - r .. W - 1 - l.
cv::Rect2d MirrorBox(const cv::Rect2d& box_px, int width) {
  return cv::Rect2d((width - 1) - (box_px.x + box_px.width), box_px.y, box_px.width, box_px.height);
}

cv::Point2d Centre(const cv::Rect2d& box_px) { return (box_px.tl() + box_px.br()) * 0.5; }

struct FlipError {
  double mean_px = 0;     // mean distance between the points and the mirrored points of the mirrored image
  double mean_dx_px = 0;  // their mean signed difference in x
};

FlipError Compare(const Landmarks2D& a, const Landmarks2D& b) {
  FlipError e;
  for (int i = 0; i < 68; ++i) {
    e.mean_px += (a.points[i] - b.points[i]).norm() / 68;
    e.mean_dx_px += (b.points[i].x() - a.points[i].x()) / 68;
  }
  return e;
}

double EyeDistancePx(const Landmarks2D& l) {
  return (Mean(l, ibug68::kLeftEyeFirst, ibug68::kLeftEyeLast) - Mean(l, ibug68::kRightEyeFirst, ibug68::kRightEyeLast))
      .norm();
}

// The mirrored image gives the mirrored points, first with the mirrored box (the predictor alone), then
// detector and predictor together. dlib's trees are not exactly mirror-symmetric, so the two runs differ by
// up to about the model's own error (a few per cent of the eye distance on 300-W): the bound is 5 % of the
// eye-centre distance. A left-right mix-up (the eyes' or the mouth's ids not swapped) moves those points by
// about the eye distance. A half-pixel error shows on the many faces of the Solvay test below.
TEST_P(RealPortrait, MirroredImageGivesMirroredPoints) {
  MM_LOAD_REAL_INPUT_OR_SKIP(image, GetParam().file);
  LandmarkDetector& detector = SharedDetector();
  const DetectedFace found = detector.Detect(image, image_path);
  cv::Mat flipped;
  cv::flip(image, flipped, 1);

  FaceBox mirrored_box = found.face;
  mirrored_box.box_px = MirrorBox(found.face.box_px, image.cols);
  const FlipError predictor =
      Compare(found.landmarks, MirrorBack(detector.predictor().Predict(flipped, mirrored_box, "flipped"), image.cols));

  const DetectedFace found_flipped = detector.Detect(flipped, "flipped");
  const FlipError both = Compare(found.landmarks, MirrorBack(found_flipped.landmarks, image.cols));
  const double eye_px = EyeDistancePx(found.landmarks);
  std::printf(
      "[ measured ] %s flip consistency (eye distance %.1f px): mirrored box: mean %.2f px, mean x shift %+.2f px; "
      "detected again (box moved %.1f px): mean %.2f px, mean x shift %+.2f px\n",
      GetParam().file, eye_px, predictor.mean_px, predictor.mean_dx_px,
      std::abs(found_flipped.face.box_px.x - mirrored_box.box_px.x), both.mean_px, both.mean_dx_px);
  EXPECT_LT(predictor.mean_px, 0.05 * eye_px);
  EXPECT_LT(both.mean_px, 0.05 * eye_px);
}

INSTANTIATE_TEST_SUITE_P(RealInputs, RealPortrait,
                         ::testing::Values(Portrait{"mona.png", 3}, Portrait{"astronaut.png", 3},
                                           Portrait{"grace_hopper.jpg", 3}, Portrait{"Marie_Curie.jpg", 1}),
                         [](const ::testing::TestParamInfo<Portrait>& param) {
                           std::string name = param.param.file;
                           return name.substr(0, name.find('.'));
                         });

}  // namespace
}  // namespace mm

namespace mm {
namespace {

// The 1927 Solvay conference photograph: 29 people, all facing the camera, faces of 15 to 22 px.
constexpr int kSolvayPeople = 29;

double Overlap(const cv::Rect2d& a, const cv::Rect2d& b) { return (a & b).area() / std::min(a.area(), b.area()); }

// Doubled twice (faces down to about 20 px) the detector finds every one of them, once.
TEST(Solvay1927, EveryPersonFoundOnceAtTwoDoublings) {
  MM_LOAD_REAL_INPUT_OR_SKIP(image, "solvay_1927.png");
  ASSERT_EQ(image.channels(), 1);
  FaceDetectorOptions options;
  options.upsample_steps = 2;
  FaceDetector detector(options);
  const auto start = Clock::now();
  const std::vector<FaceBox> faces = detector.Detect(image, image_path);
  std::printf("[ measured ] solvay_1927.png (%d x %d), doubled twice: %zu faces in %.2f s, boxes %.1f to %.1f px\n",
              image.cols, image.rows, faces.size(), Seconds(start), faces.empty() ? 0 : faces.back().box_px.width,
              faces.empty() ? 0 : faces.front().box_px.width);
  EXPECT_EQ(static_cast<int>(faces.size()), kSolvayPeople);
  for (std::size_t a = 0; a < faces.size(); ++a) {
    for (std::size_t b = a + 1; b < faces.size(); ++b) {
      EXPECT_LT(Overlap(faces[a].box_px, faces[b].box_px), 0.3) << "faces " << a << " and " << b << " overlap";
    }
  }
}

// Doubled once, end to end (boxes and points mapped back from the doubled image): most people found (faces
// under about 40 px may be missed, none found twice), and the mirrored photograph gives the mirrored points
// with no systematic shift in x. A half-pixel error (x -> W - x instead of W - 1 - x, pixel corners taken
// for centres, or a wrong map back from the doubled image) would shift every face by 0.5 to 1 px; dlib's own
// asymmetry varies in sign from face to face, so the median over the faces stays near 0.
TEST(Solvay1927, OneDoublingFindsMostAndMirrorsWithoutShift) {
  MM_LOAD_REAL_INPUT_OR_SKIP(image, "solvay_1927.png");
  FaceDetectorOptions options;
  options.upsample_steps = 1;
  LandmarkDetector detector(SharedDetector().shared_predictor(), options);
  const auto start = Clock::now();
  const std::vector<DetectedFace> faces = detector.DetectAll(image, image_path);
  const double seconds = Seconds(start);
  cv::Mat flipped;
  cv::flip(image, flipped, 1);
  const std::vector<DetectedFace> faces_flipped = detector.DetectAll(flipped, "flipped");
  EXPECT_GE(static_cast<int>(faces.size()), 2 * kSolvayPeople / 3);
  EXPECT_LE(static_cast<int>(faces.size()), kSolvayPeople);
  EXPECT_EQ(faces.size(), faces_flipped.size());

  std::vector<double> shifts_px, relative;
  for (const DetectedFace& f : faces) {
    EXPECT_EQ(f.landmarks.points.size(), 68u);
    for (const DetectedFace& g : faces_flipped) {  // the same person: mirrored box centres within 1/4 box
      const cv::Point2d offset = Centre(MirrorBox(g.face.box_px, image.cols)) - Centre(f.face.box_px);
      if (cv::norm(offset) > 0.25 * f.face.box_px.width) continue;
      const FlipError e = Compare(f.landmarks, MirrorBack(g.landmarks, image.cols));
      shifts_px.push_back(e.mean_dx_px);
      relative.push_back(e.mean_px / EyeDistancePx(f.landmarks));
    }
  }
  ASSERT_EQ(shifts_px.size(), faces.size()) << "faces without a mirrored partner";
  std::sort(shifts_px.begin(), shifts_px.end());
  std::sort(relative.begin(), relative.end());
  const double median_shift_px = shifts_px[shifts_px.size() / 2];
  std::printf(
      "[ measured ] solvay_1927.png, doubled once: %zu faces in %.2f s (with points); mirrored: median x shift "
      "%+.3f px (range %+.2f..%+.2f), median flip error %.3f of the eye distance (max %.3f)\n",
      faces.size(), seconds, median_shift_px, shifts_px.front(), shifts_px.back(), relative[relative.size() / 2],
      relative.back());
  EXPECT_LT(std::abs(median_shift_px), 0.25);
  EXPECT_LT(relative[relative.size() / 2], 0.05);
}

// Time to find the face and place the points in a 640 x 480 image (the size of the fitting benchmark):
// the astronaut's portrait, scaled to 480 x 480, in the middle of the coffee photograph.
TEST(LandmarkDetector, Timing640x480) {
  MM_LOAD_REAL_INPUT_OR_SKIP(portrait, "astronaut.png");
  MM_LOAD_REAL_INPUT_OR_SKIP(background, "backgrounds/coffee.png");
  cv::Mat image;
  cv::resize(background, image, cv::Size(640, 480));
  cv::Mat face;
  cv::resize(portrait, face, cv::Size(480, 480), 0, 0, cv::INTER_AREA);
  face.copyTo(image(cv::Rect(80, 0, 480, 480)));
  LandmarkDetector& detector = SharedDetector();
  std::vector<double> detect_s, predict_s;
  for (int run = 0; run < 5; ++run) {
    auto start = Clock::now();
    const std::vector<FaceBox> faces = detector.faces().Detect(image, "640x480");
    detect_s.push_back(Seconds(start));
    // The astronaut's face (box centre (222.5, 126.5) px in the 512 x 512 original) comes first. (At this
    // scale dlib also fires weakly, score 0.16, on the mission patch: an equally large box, ranked second.)
    ASSERT_FALSE(faces.empty());
    const cv::Point2d expected(80 + (222.5 + 0.5) * 480 / 512 - 0.5, (126.5 + 0.5) * 480 / 512 - 0.5);
    EXPECT_LT(cv::norm(Centre(faces[0].box_px) - expected), 10.0) << faces[0].box_px;
    start = Clock::now();
    const Landmarks2D l = detector.predictor().Predict(image, faces[0], "640x480");
    predict_s.push_back(Seconds(start));
    EXPECT_EQ(l.points.size(), 68u);
  }
  std::sort(detect_s.begin(), detect_s.end());
  std::sort(predict_s.begin(), predict_s.end());
  std::printf("[ measured ] 640 x 480, median of 5: face detection %.1f ms, 68 points %.2f ms\n", 1e3 * detect_s[2],
              1e3 * predict_s[2]);
}

}  // namespace
}  // namespace mm
