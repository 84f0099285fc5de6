// Tracking one frame (seed paper section 4.1) against renders with known parameters: the ICT-FaceKit face
// as the person, its pose and mouth known, the tracker started from another pose.
#include "runtime/track/frame_tracker.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <memory>

#include "formats/error.h"
#include "formats/units.h"
#include "runtime/render/camera.h"
#include "tests/runtime/fit/fit_scene.h"
#include "tests/runtime/ict_facekit.h"

namespace mm {
namespace {

const MorphableModel& Ict() {
  static std::unique_ptr<MorphableModel> model;
  if (!model) {
    ModelFile f = ict::MakeModel(10, {"jawOpen", "mouthClose", "mouthSmile_L", "mouthSmile_R", "mouthFunnel"});
    model = std::make_unique<MorphableModel>(f, "ict");
  }
  return *model;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Matrix3d r = RotationFromAngles<double>(a) * RotationFromAngles<double>(b).transpose();
  return Eigen::AngleAxisd(r).angle() * 180 / kPi;
}

// The camera-frame position of the face's centre (the mean of the iBUG vertices, of all vertices when the
// model knows none) under two poses, mm.
double CentreErrorMm(const MorphableModel& person, const TrackPose& a, const TrackPose& b) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  int n = 0;
  for (int v : person.ibug68_vertices()) {
    if (v < 0) continue;
    c += person.shape_mean().segment<3>(3 * v).cast<double>();
    ++n;
  }
  if (n == 0) {
    for (int v = 0; v < person.num_vertices(); ++v) c += person.shape_mean().segment<3>(3 * v).cast<double>();
    n = person.num_vertices();
  }
  c /= n;
  const Eigen::Vector3d pa = RotationFromAngles<double>(a.rotation_rad) * c + a.translation_mm;
  const Eigen::Vector3d pb = RotationFromAngles<double>(b.rotation_rad) * c + b.translation_mm;
  return (pa - pb).norm();
}

struct Frame {
  cv::Mat image;
  TrackPose truth;
};

Frame MakeFrame(const MorphableModel& person, const RenderParameters& camera, const TrackPose& truth, unsigned seed) {
  Coefficients c;
  c.expression = truth.mouth.cast<float>();
  const Instance instance = person.ComputeInstance(c);
  RenderParameters p = camera;
  p.rotation_rad = truth.rotation_rad;
  p.translation_mm = truth.translation_mm;
  const cv::Mat background = testing::TexturedBackground(640, 480, seed);
  Frame f;
  f.image = testing::RenderScene(person, instance.vertices, instance.albedo, p, background, 0.02, seed).image;
  f.truth = truth;
  return f;
}

class FrameTrackerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const Coefficients identity = Ict().RandomCoefficients(5, 0.8f, false);
    person_ = std::make_unique<MorphableModel>(Ict().Personalized(identity, nullptr, 4));
    camera_.focal_length_px = 900;
    testing::SetSceneLight(&camera_);
  }
  std::unique_ptr<MorphableModel> person_;
  RenderParameters camera_;
};

TEST_F(FrameTrackerTest, PersonalizedModelIsTheIdentityWithItsMouth) {
  const Coefficients identity = Ict().RandomCoefficients(5, 0.8f, false);
  Coefficients full = identity;
  full.expression = Eigen::VectorXf::Zero(Ict().num_expression());
  full.expression.head(4) << 0.5f, -0.3f, 0.2f, 0.1f;
  Coefficients mouth;
  mouth.expression = full.expression.head(4);
  const Instance a = Ict().ComputeInstance(full);
  const Instance b = person_->ComputeInstance(mouth);
  EXPECT_LT((a.vertices - b.vertices).cwiseAbs().maxCoeff(), 1e-3);  // mm
  EXPECT_LT((a.albedo - b.albedo).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_EQ(person_->num_shape(), 0);
  EXPECT_EQ(person_->num_expression(), 4);
  EXPECT_EQ(person_->ibug68_vertices(), Ict().ibug68_vertices());
}

TEST_F(FrameTrackerTest, RecoversPoseAndMouthFromTheNeighbouringFramesPose) {
  FrameTracker tracker(*person_, camera_, FrameTrackerOptions());
  TrackPose truth;
  truth.rotation_rad = Eigen::Vector3d(-5, 20, 3) * kPi / 180;
  truth.translation_mm = Eigen::Vector3d(12, -8, -680);
  truth.mouth = Eigen::VectorXd::Zero(4);
  truth.mouth[0] = 0.8 * person_->expression_stddev()[0];
  truth.mouth[1] = -0.5 * person_->expression_stddev()[1];
  const Frame frame = MakeFrame(*person_, camera_, truth, 3);
  // The previous frame: 3 degrees and 6 mm away, mouth at rest.
  TrackPose start = truth;
  start.rotation_rad += Eigen::Vector3d(1.5, -2.5, 0.5) * kPi / 180;
  start.translation_mm += Eigen::Vector3d(-5, 3, 10);
  start.mouth.setZero();
  const FrameTrackResult r = tracker.Track(frame.image, start);
  const double angle = AngleDeg(r.pose.rotation_rad, truth.rotation_rad);
  const double centre = CentreErrorMm(*person_, r.pose, truth);
  EXPECT_LT(angle, 0.5) << "start was " << AngleDeg(start.rotation_rad, truth.rotation_rad) << " deg";
  EXPECT_LT(centre, 2.0);
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(r.pose.mouth[i] / person_->expression_stddev()[i], truth.mouth[i] / person_->expression_stddev()[i],
                0.25)
        << "component " << i;
  }
  EXPECT_GT(r.visible_face_pixels, 5000);
  EXPECT_GT(r.image_cost, 0);
  // The truth itself: a lower image cost than a start 3 degrees off, tracked with no iterations to speak of.
  FrameTrackerOptions one;
  one.stages = {{0, 1, 1000}};
  FrameTracker still(*person_, camera_, one);
  const double at_truth = still.Track(frame.image, truth).image_cost;
  EXPECT_LT(at_truth, 0.01);  // noise 0.02 per channel and anti-aliased edges
}

TEST_F(FrameTrackerTest, LosesNothingOverAShortSequence) {
  // Ten frames of a turning head: each tracked from the previous result, the error does not grow.
  FrameTracker tracker(*person_, camera_, FrameTrackerOptions());
  TrackPose truth;
  truth.translation_mm = Eigen::Vector3d(0, 0, -700);
  truth.mouth = Eigen::VectorXd::Zero(4);
  TrackPose previous = truth;
  double worst = 0;
  for (int f = 0; f < 10; ++f) {
    truth.rotation_rad = Eigen::Vector3d(-2.0 * std::sin(0.3 * f), 2.0 * f, 0) * kPi / 180;
    truth.translation_mm.x() = 3.0 * f;
    truth.mouth[0] = 0.6 * std::sin(0.6 * f) * person_->expression_stddev()[0];
    const Frame frame = MakeFrame(*person_, camera_, truth, 10 + f);
    const FrameTrackResult r = tracker.Track(frame.image, previous);
    worst = std::max(worst, AngleDeg(r.pose.rotation_rad, truth.rotation_rad));
    // Across the image within a millimetre; in depth within 1 % of the distance: this face is untextured
    // (shading alone), and only face pixels are compared, so a face drawn slightly too small costs little.
    const Eigen::Vector3d error = r.pose.translation_mm - truth.translation_mm;
    EXPECT_LT(error.head<2>().norm(), 1.0) << "frame " << f << ": translation error " << error.transpose();
    EXPECT_LT(std::abs(error.z()), 7.0) << "frame " << f;
    previous = r.pose;
  }
  EXPECT_LT(worst, 0.5);
}

TEST_F(FrameTrackerTest, RejectsBadOptionsAndAFullModel) {
  FrameTrackerOptions o;
  o.stages.clear();
  EXPECT_THROW(FrameTracker(*person_, camera_, o), OptionsError);
  o = FrameTrackerOptions();
  o.sigma_rotation_rad = 0;
  EXPECT_THROW(FrameTracker(*person_, camera_, o), OptionsError);
  EXPECT_THROW(FrameTracker(Ict(), camera_, FrameTrackerOptions()), OptionsError);
  FrameTracker tracker(*person_, camera_, FrameTrackerOptions());
  TrackPose bad;
  bad.rotation_rad.x() = std::nan("");
  EXPECT_THROW(tracker.Track(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0, 0, 0)), bad), OptionsError);
}

}  // namespace
}  // namespace mm
