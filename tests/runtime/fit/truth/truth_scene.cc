#include "tests/runtime/fit/truth/truth_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "builder/synth/synth_random.h"
#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/model_file.h"
#include "formats/options.h"
#include "formats/units.h"
#include "runtime/render/camera.h"

namespace mm::fit_truth {

namespace {

// Independent random streams of a scene (DeriveSeed labels), so that one option never shifts another's draws.
enum Stream : std::uint64_t { kIdentity = 11, kExpression, kCamera, kLight, kBackground, kNoise };

double Uniform(Rng* rng, double lo, double hi) { return lo + (hi - lo) * rng->Uniform(); }

// Piecewise-linear copies of the mean head's profiles in builder/synth/head_model.cc (Profiles): the lower
// border of the mandible and the edge of the bathing cap, canonical height (mm) by |azimuth| (rad). Region
// borders only, so linear interpolation of the generator's knots is close enough.
double Interpolate(const std::vector<double>& x, const std::vector<double>& y, double at) {
  if (at <= x.front()) return y.front();
  for (size_t i = 1; i < x.size(); ++i) {
    if (at <= x[i]) return y[i - 1] + (y[i] - y[i - 1]) * (at - x[i - 1]) / (x[i] - x[i - 1]);
  }
  return y.back();
}
double JawLine(double azimuth) {
  return Interpolate({0, 0.45, 0.9, 1.2, 1.45, 1.7, 2.1, kPi}, {-86, -83, -73, -64, -48, -38, -39, -44}, azimuth);
}
double CapEdge(double azimuth) {
  return Interpolate({0, 0.55, 0.95, 1.3, 1.6, 1.9, 2.4, kPi}, {93, 89, 76, 58, 52, 40, 12, -4}, azimuth);
}

bool SameIdentity(const HeadIdentity& a, const HeadIdentity& b) {
  return a.shape_z == b.shape_z && a.texture_z == b.texture_z;
}

// An identity drawn by the scanner's generator from a seed the dataset did not use.
std::uint64_t ChooseIdentity(const TruthModel& truth, std::uint64_t seed, HeadIdentity* identity) {
  std::uint64_t identity_seed = DeriveSeed(seed, kIdentity);
  for (;;) {
    *identity = SampleIdentity(identity_seed);
    const auto& used = truth.dataset_identities();
    if (std::none_of(used.begin(), used.end(), [&](const HeadIdentity& u) { return SameIdentity(u, *identity); }))
      return identity_seed;
    identity_seed = DeriveSeed(identity_seed, 1);
  }
}

HeadExpression Clamped(HeadExpression e) {
  auto clamp = [](double* x, double lo, double hi) { *x = std::clamp(*x, lo, hi); };
  clamp(&e.jaw_deg, 0, 28);
  clamp(&e.lip_part_mm, 0, 10);
  for (double* x : {&e.round, &e.funnel, &e.press, &e.smile, &e.lower_tuck, &e.tongue_out, &e.tongue_up})
    clamp(x, 0, 1);
  clamp(&e.stretch, -1, 1);
  clamp(&e.upper_raise_mm, 0, 10);
  clamp(&e.lower_down_mm, 0, 10);
  return e;
}

// A random viseme of the rig (scaled), or a random opening of the mouth.
HeadExpression ChooseExpression(const TruthSceneOptions& options, std::string* label) {
  Rng rng(DeriveSeed(options.seed, kExpression));
  std::ostringstream name;
  name.precision(2);
  name << std::fixed;
  HeadExpression e;
  if (rng.Uniform() < options.open_probability) {
    e.jaw_deg = Uniform(&rng, 2, 22);
    e.lip_part_mm = Uniform(&rng, 0, 5);
    e.stretch = Uniform(&rng, -0.3, 0.3);
    e.smile = Uniform(&rng, 0, 0.3);
    name << "open jaw " << e.jaw_deg << " deg";
  } else {
    std::vector<const LabelledExpression*> visemes;
    for (const LabelledExpression& x : StandardExpressions()) {
      if (x.kind == "viseme") visemes.push_back(&x);
    }
    const LabelledExpression& pick = *visemes[rng.Next() % visemes.size()];
    const double s = Uniform(&rng, 0.7, 1.15);
    e = pick.expression;
    for (double* x : {&e.jaw_deg, &e.lip_part_mm, &e.round, &e.funnel, &e.stretch, &e.press, &e.smile,
                      &e.upper_raise_mm, &e.lower_down_mm, &e.lower_tuck, &e.tongue_out, &e.tongue_up})
      *x *= s;
    name << "viseme " << pick.label << " x" << s;
  }
  *label = name.str();
  return Clamped(e);
}

struct Regions {
  std::vector<std::uint8_t> face, mouth, contour;
};

// Where the inner face's own outlines are (the lips', the nose's, the lids'), which are no annotator's jaw
// line: the mouth region, within 28 mm of the nose tip and within 20 mm of the middle of each eye's corners
// (true neutral face, model frame).
struct InnerFeatures {
  Eigen::Vector3d mouth, nose, eyes[2];
  double mouth_radius_mm = 25;
  bool Near(const Eigen::Vector3d& p) const {
    return (p - mouth).norm() <= mouth_radius_mm || (p - nose).norm() <= 28 || (p - eyes[0]).norm() <= 20 ||
           (p - eyes[1]).norm() <= 20;
  }
};

Regions MakeRegions(const TruthModel& truth, const Eigen::Matrix3Xd& neutral, const InnerFeatures& features) {
  const int n = truth.model().num_vertices();
  Regions r;
  r.face.assign(static_cast<size_t>(n), 0);
  r.mouth = r.contour = r.face;
  const std::vector<std::uint8_t>& seg = truth.model().vertex_segments();
  for (int v = 0; v < n; ++v) {
    const size_t i = static_cast<size_t>(v);
    const bool face_segment =
        seg[i] == static_cast<std::uint8_t>(Segment::kSkin) || seg[i] == static_cast<std::uint8_t>(Segment::kLips);
    const SurfacePart part = truth.part()[i];
    if (!face_segment) continue;
    if (part == SurfacePart::kEyeLeft || part == SurfacePart::kEyeRight) {
      r.face[i] = 1;
      continue;
    }
    if (part != SurfacePart::kSkin) continue;  // the lips' inner side (mouth interior band), teeth
    const double a = std::abs(truth.uv()(0, v)), b = CanonicalHeight(truth.uv()(1, v));
    if (a <= 1.1 && b >= JawLine(a) + 2 && b <= CapEdge(a) - 5) {
      r.face[i] = 1;
      r.mouth[i] = (neutral.col(v) - features.mouth).norm() <= features.mouth_radius_mm;
    }
    // Jaw-line candidates: the face's outline from ear to ear below eye level, the skin beneath the jaw
    // included, not the ears nor the inner face's features.
    const bool ear = a > 1.38 && b > -22 && b < 48;
    if (a <= 1.6 && b <= 45 && b >= JawLine(a) - 35 && !ear && !features.Near(neutral.col(v))) r.contour[i] = 1;
  }
  return r;
}

RenderParameters ChooseRenderParameters(const TruthSceneOptions& o, const Eigen::Matrix3Xd& vertices,
                                        const std::vector<std::uint8_t>& face_region) {
  Rng camera(DeriveSeed(o.seed, kCamera));
  RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(DegreesToRadians(Uniform(&camera, -o.max_pitch_deg, o.max_pitch_deg)),
                                   DegreesToRadians(Uniform(&camera, -o.max_yaw_deg, o.max_yaw_deg)),
                                   DegreesToRadians(Uniform(&camera, -o.max_roll_deg, o.max_roll_deg)));
  p.focal_length_px = Uniform(&camera, o.min_focal_px, o.max_focal_px);
  const double fill = Uniform(&camera, o.min_face_fill, o.max_face_fill);
  const Eigen::Vector2d offset_px(Uniform(&camera, -o.max_center_offset, o.max_center_offset) * o.width,
                                  Uniform(&camera, -o.max_center_offset, o.max_center_offset) * o.height);
  const Eigen::Matrix3d rotation = RotationFromAngles<double>(p.rotation_rad);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  int count = 0;
  for (int v = 0; v < vertices.cols(); ++v) {
    if (!face_region[static_cast<size_t>(v)]) continue;
    centre += vertices.col(v);
    ++count;
  }
  centre /= std::max(1, count);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int v = 0; v < vertices.cols(); ++v) {
    if (!face_region[static_cast<size_t>(v)]) continue;
    const double y = (rotation * (vertices.col(v) - centre)).y();
    lo = std::min(lo, y);
    hi = std::max(hi, y);
  }
  // The face's height (mm) fills `fill` of the image height at distance d = f h / (fill H).
  const double distance = p.focal_length_px * (hi - lo) / (fill * o.height);
  const Eigen::Vector3d at(offset_px.x() * distance / p.focal_length_px, -offset_px.y() * distance / p.focal_length_px,
                           -distance);
  p.translation_mm = at - rotation * centre;

  Rng light(DeriveSeed(o.seed, kLight));
  const double azimuth = DegreesToRadians(Uniform(&light, -o.max_light_azimuth_deg, o.max_light_azimuth_deg));
  const double elevation = DegreesToRadians(Uniform(&light, o.min_light_elevation_deg, o.max_light_elevation_deg));
  p.light_direction = Eigen::Vector3d(std::sin(azimuth) * std::cos(elevation), std::sin(elevation),
                                      std::cos(azimuth) * std::cos(elevation));
  const double ambient = Uniform(&light, o.min_ambient, o.max_ambient);
  const double directional = Uniform(&light, o.min_directional, o.max_directional);
  for (int c = 0; c < 3; ++c) {
    p.ambient_rgb[c] = ambient * (1 + Uniform(&light, -o.light_tint, o.light_tint));
    p.directional_rgb[c] = directional * (1 + Uniform(&light, -o.light_tint, o.light_tint));
    p.gains[c] = 1 + Uniform(&light, -o.gain_spread, o.gain_spread);
    p.offsets[c] = Uniform(&light, -o.offset_spread, o.offset_spread);
  }
  p.color_contrast = 1 + Uniform(&light, -o.contrast_spread, o.contrast_spread);
  return p;  // specular and shininess keep RenderParameters' defaults
}

// A photograph scaled to cover the image and cropped at random (RGB, [0, 1]).
cv::Mat PhotoBackground(const std::string& path, int width, int height, Rng* rng) {
  const cv::Mat photo = cv::imread(path, cv::IMREAD_COLOR);
  if (photo.empty()) throw FormatError(path, "image", "a picture OpenCV can read", "none");
  const double scale = std::max(static_cast<double>(width) / photo.cols, static_cast<double>(height) / photo.rows) *
                       Uniform(rng, 1.0, 1.4);
  cv::Mat scaled;
  cv::resize(photo, scaled,
             cv::Size(std::max(width, static_cast<int>(std::ceil(photo.cols * scale))),
                      std::max(height, static_cast<int>(std::ceil(photo.rows * scale)))),
             0, 0, scale < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  const int x0 = static_cast<int>(rng->Uniform() * (scaled.cols - width + 1));
  const int y0 = static_cast<int>(rng->Uniform() * (scaled.rows - height + 1));
  cv::Mat crop = scaled(cv::Rect(x0, y0, width, height)).clone();
  if (rng->Uniform() < 0.5) cv::flip(crop, crop, 1);
  cv::Mat rgb;
  cv::cvtColor(crop, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(rgb, CV_32FC3, 1.0 / 255.0);
  return rgb;
}

// Smooth colour fields, a few blurred shapes and fine grain: something with edges and texture, so that
// the background is not trivially separable from the face.
cv::Mat ProceduralBackground(int width, int height, Rng* rng) {
  cv::Mat coarse(6, 8, CV_32FC3);
  for (int y = 0; y < coarse.rows; ++y) {
    for (int x = 0; x < coarse.cols; ++x) {
      coarse.at<cv::Vec3f>(y, x) =
          cv::Vec3f(static_cast<float>(Uniform(rng, 0.1, 0.85)), static_cast<float>(Uniform(rng, 0.1, 0.85)),
                    static_cast<float>(Uniform(rng, 0.1, 0.85)));
    }
  }
  cv::Mat bg;
  cv::resize(coarse, bg, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  cv::Mat shapes = bg.clone();
  for (int k = 0; k < 14; ++k) {
    const cv::Scalar colour(Uniform(rng, 0, 1), Uniform(rng, 0, 1), Uniform(rng, 0, 1));
    const cv::Point centre(static_cast<int>(Uniform(rng, 0, width)), static_cast<int>(Uniform(rng, 0, height)));
    const cv::Size axes(static_cast<int>(Uniform(rng, 10, width / 4.0)),
                        static_cast<int>(Uniform(rng, 10, height / 4.0)));
    if (k % 2 == 0) {
      cv::rectangle(shapes, centre - cv::Point(axes.width, axes.height), centre + cv::Point(axes.width, axes.height),
                    colour, cv::FILLED);
    } else {
      cv::ellipse(shapes, centre, axes, Uniform(rng, 0, 180), 0, 360, colour, cv::FILLED, cv::LINE_AA);
    }
  }
  cv::GaussianBlur(shapes, shapes, cv::Size(0, 0), 1.5);
  cv::addWeighted(bg, 0.4, shapes, 0.6, 0, bg);
  cv::Mat grain(height / 3 + 1, width / 3 + 1, CV_32FC1);
  for (int y = 0; y < grain.rows; ++y) {
    for (int x = 0; x < grain.cols; ++x) grain.at<float>(y, x) = static_cast<float>(Uniform(rng, -0.06, 0.06));
  }
  cv::resize(grain, grain, cv::Size(width, height), 0, 0, cv::INTER_LINEAR);
  cv::Mat grain3;
  cv::cvtColor(grain, grain3, cv::COLOR_GRAY2RGB);
  bg += grain3;
  cv::min(cv::max(bg, 0.0), 1.0, bg);
  return bg;
}

// The face over the background (the anti-aliased colour is the mean of the samples with black where
// uncovered, so the background adds with weight 1 - coverage), plus noise, quantised to 8 bits.
void Composite(const RenderedImage& face, const cv::Mat& background_rgb, const TruthSceneOptions& o, TruthScene* s) {
  Rng noise(DeriveSeed(o.seed, kNoise));
  s->image_bgr8.create(face.height, face.width, CV_8UC3);
  s->image_rgb.create(face.height, face.width, CV_32FC3);
  for (int y = 0; y < face.height; ++y) {
    for (int x = 0; x < face.width; ++x) {
      const Eigen::Vector3f c = face.Color(x, y);
      const float uncovered = 1.0f - face.coverage[static_cast<size_t>(y) * face.width + x];
      const cv::Vec3f& bg = background_rgb.at<cv::Vec3f>(y, x);
      cv::Vec3b& out = s->image_bgr8.at<cv::Vec3b>(y, x);
      cv::Vec3f& out_rgb = s->image_rgb.at<cv::Vec3f>(y, x);
      for (int ch = 0; ch < 3; ++ch) {
        const double value = 255.0 * (c[ch] + uncovered * bg[ch]) + o.noise_sigma * noise.Normal();
        const int level = static_cast<int>(std::lround(std::clamp(value, 0.0, 255.0)));
        out[2 - ch] = static_cast<std::uint8_t>(level);
        out_rgb[ch] = static_cast<float>(level / 255.0);
      }
    }
  }
}

void PlaceLandmarks(const TruthModel& truth, TruthScene* s) {
  const int w = s->options.width, h = s->options.height;
  const std::vector<std::uint8_t> contour_visible = ContourVisibility(s->rendered);
  const std::vector<int> contour =
      OccludingContourVertices(truth.model(), s->vertices, s->render, s->contour_candidates, contour_visible);
  std::vector<Eigen::Vector2d> contour_px;
  contour_px.reserve(contour.size());
  for (int v : contour) contour_px.push_back(ProjectPoint(s->render, w, h, s->vertices.col(v).cast<double>()));
  const std::vector<std::int32_t>& ibug = truth.ibug68_vertices();
  for (int id = 0; id < static_cast<int>(ibug.size()); ++id) {
    TruthLandmark l;
    l.ibug_id = id;
    l.vertex_id = ibug[static_cast<size_t>(id)];
    if (l.vertex_id < 0) continue;
    l.image_vertex = l.vertex_id;
    l.image_px = ProjectPoint(s->render, w, h, s->vertices.col(l.vertex_id).cast<double>());
    if (id <= 16 && (id != 8 || s->options.chin_on_contour)) {  // the visible outline an annotator clicks
      const int k =
          NearestContourVertex(contour, contour_px, s->vertices, l.vertex_id, l.image_px, s->options.contour_radius_mm);
      if (k >= 0) {
        l.contour = true;
        l.image_vertex = contour[static_cast<size_t>(k)];
        l.image_px = contour_px[static_cast<size_t>(k)];
      }
    }
    l.visible = (l.contour ? contour_visible : s->rendered.vertex_visible)[static_cast<size_t>(l.image_vertex)] != 0;
    s->landmarks.push_back(l);
  }
}

}  // namespace

int NearestContourVertex(const std::vector<int>& contour, const std::vector<Eigen::Vector2d>& contour_px,
                         const Eigen::Matrix3Xf& vertices, int anatomical_vertex, const Eigen::Vector2d& image_px,
                         double radius_mm) {
  int best = -1;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < contour.size(); ++k) {
    if ((vertices.col(contour[k]) - vertices.col(anatomical_vertex)).norm() > radius_mm) continue;
    const double d2 = (contour_px[k] - image_px).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = static_cast<int>(k);
    }
  }
  return best;
}

void TruthSceneOptions::Check() const {
  const OptionChecker check("TruthSceneOptions");
  check.Require(width >= 16 && width <= 4096, "width", width, "must be in 16..4096");
  check.Require(height >= 16 && height <= 4096, "height", height, "must be in 16..4096");
  check.Require(antialias == 1 || antialias == 3 || antialias == 5 || antialias == 7, "antialias", antialias,
                "must be 1, 3, 5 or 7");
  check.Require(max_yaw_deg >= 0 && max_yaw_deg <= 89, "max_yaw_deg", max_yaw_deg, "must be in [0, 89]");
  check.Require(max_pitch_deg >= 0 && max_pitch_deg <= 89, "max_pitch_deg", max_pitch_deg, "must be in [0, 89]");
  check.Require(max_roll_deg >= 0 && max_roll_deg <= 89, "max_roll_deg", max_roll_deg, "must be in [0, 89]");
  check.Require(min_focal_px > 0 && min_focal_px <= max_focal_px, "min_focal_px", min_focal_px,
                "must be > 0 and <= max_focal_px");
  check.Require(min_face_fill > 0 && min_face_fill <= max_face_fill && max_face_fill <= 1, "min_face_fill",
                min_face_fill, "must be > 0, <= max_face_fill, which must be <= 1");
  check.Require(max_center_offset >= 0 && max_center_offset <= 0.3, "max_center_offset", max_center_offset,
                "must be in [0, 0.3]");
  check.Require(max_light_azimuth_deg >= 0 && max_light_azimuth_deg <= 89, "max_light_azimuth_deg",
                max_light_azimuth_deg, "must be in [0, 89]");
  check.Require(min_light_elevation_deg >= -89 && min_light_elevation_deg <= max_light_elevation_deg &&
                    max_light_elevation_deg <= 89,
                "min_light_elevation_deg", min_light_elevation_deg,
                "must be >= -89 and <= max_light_elevation_deg, which must be <= 89");
  check.Require(min_ambient >= 0 && min_ambient <= max_ambient, "min_ambient", min_ambient,
                "must be >= 0 and <= max_ambient");
  check.Require(min_directional >= 0 && min_directional <= max_directional, "min_directional", min_directional,
                "must be >= 0 and <= max_directional");
  for (const auto& [name, value] : {std::pair<const char*, double>{"light_tint", light_tint},
                                    {"gain_spread", gain_spread},
                                    {"offset_spread", offset_spread},
                                    {"contrast_spread", contrast_spread}}) {
    check.Require(value >= 0 && value <= 0.5, name, value, "must be in [0, 0.5]");
  }
  check.Require(open_probability >= 0 && open_probability <= 1, "open_probability", open_probability,
                "must be in [0, 1]");
  check.Require(noise_sigma >= 0 && noise_sigma <= 50, "noise_sigma", noise_sigma, "must be in [0, 50]");
  check.Require(mouth_radius_mm > 0, "mouth_radius_mm", mouth_radius_mm, "must be > 0");
  check.Require(contour_radius_mm > 0, "contour_radius_mm", contour_radius_mm, "must be > 0");
}

TruthScene MakeTruthScene(const TruthModel& truth, const TruthSceneOptions& options) {
  options.Check();
  TruthScene s;
  s.options = options;
  s.identity_seed = ChooseIdentity(truth, options.seed, &s.identity);
  s.expression = ChooseExpression(options, &s.expression_label);
  const HeadModel neutral_head(s.identity, HeadExpression());
  const HeadModel head(s.identity, s.expression);

  // The model frame: the true neutral face rigidly aligned to the model mean over the upper face (the
  // model's examples are aligned so, section 2.4); the expressive face moves with it.
  const Eigen::Matrix3Xd neutral_surface = truth.SurfaceAtVertices(neutral_head);
  s.model_from_generator = truth.AlignToModelMean(neutral_surface);
  {
    Eigen::Matrix3Xd source(3, static_cast<Eigen::Index>(truth.upper_face().size())), target(3, source.cols());
    for (size_t i = 0; i < truth.upper_face().size(); ++i) {
      source.col(static_cast<Eigen::Index>(i)) = neutral_surface.col(truth.upper_face()[i]);
      target.col(static_cast<Eigen::Index>(i)) = truth.mean_vertices().col(truth.upper_face()[i]);
    }
    s.alignment_rms_mm = RmsResidual(s.model_from_generator, source, target);
  }
  Eigen::Matrix3Xd neutral = s.model_from_generator.Apply(neutral_surface);
  truth.inner_mouth().Apply(&neutral);
  const Eigen::Matrix3Xd vertices = truth.VerticesInModelFrame(head, s.model_from_generator);
  s.vertices = vertices.cast<float>();
  s.neutral_vertices = neutral.cast<float>();
  s.albedo = truth.AlbedoAtVertices(head).cast<float>();

  auto landmark = [&](const char* name) {
    const Eigen::Vector2d uv = HeadModel::Landmark(name);
    return s.model_from_generator.Apply(neutral_head.SurfacePoint(SurfacePart::kSkin, uv.x(), uv.y()));
  };
  InnerFeatures features;
  features.mouth = (landmark("mouth_corner_left") + landmark("mouth_corner_right") + landmark("stomion_upper")) / 3;
  features.mouth_radius_mm = options.mouth_radius_mm;
  features.nose = landmark("nose_tip");
  features.eyes[0] = (landmark("eye_inner_left") + landmark("eye_outer_left")) / 2;
  features.eyes[1] = (landmark("eye_inner_right") + landmark("eye_outer_right")) / 2;
  s.mouth_centre_mm = features.mouth;
  Regions regions = MakeRegions(truth, neutral, features);
  s.face_region = std::move(regions.face);
  s.mouth_region = std::move(regions.mouth);
  s.contour_candidates = std::move(regions.contour);

  s.render = ChooseRenderParameters(options, vertices, s.face_region);
  RenderOptions render_options;
  render_options.width = options.width;
  render_options.height = options.height;
  render_options.antialias = options.antialias;
  Renderer renderer;
  renderer.Render(s.vertices, s.albedo, truth.model().triangles(), truth.model().vertex_segments(), s.render,
                  render_options, &s.rendered);

  Rng background(DeriveSeed(options.seed, kBackground));
  cv::Mat background_rgb;
  if (options.background_paths.empty()) {
    s.background = "procedural";
    background_rgb = ProceduralBackground(options.width, options.height, &background);
  } else {
    s.background = options.background_paths[background.Next() % options.background_paths.size()];
    background_rgb = PhotoBackground(s.background, options.width, options.height, &background);
  }
  Composite(s.rendered, background_rgb, options, &s);
  PlaceLandmarks(truth, &s);
  return s;
}

Eigen::Vector2d ProjectPoint(const RenderParameters& params, int width, int height, const Eigen::Vector3d& point) {
  const Eigen::Vector3d q = RotationFromAngles<double>(params.rotation_rad) * point + params.translation_mm;
  const Eigen::Vector2d centre = ImageCenter(params, width, height);
  const Eigen::Vector3d uvw = ProjectToImage<double>(q, params.focal_length_px, centre.x(), centre.y());
  return uvw.head<2>();
}

std::vector<int> OccludingContourVertices(const MorphableModel& model, const Eigen::Matrix3Xf& vertices,
                                          const RenderParameters& params, const std::vector<std::uint8_t>& candidates,
                                          const std::vector<std::uint8_t>& visible) {
  // The camera centre in the model frame: q = R p + t = 0.
  const Eigen::Matrix3d rotation = RotationFromAngles<double>(params.rotation_rad);
  const Eigen::Vector3d eye = -rotation.transpose() * params.translation_mm;
  const Eigen::Matrix3Xi& tris = model.triangles();
  std::vector<std::int8_t> facing(static_cast<size_t>(tris.cols()), 0);  // +1 towards the camera, -1 away
  for (int t = 0; t < tris.cols(); ++t) {
    const Eigen::Vector3d a = vertices.col(tris(0, t)).cast<double>(), b = vertices.col(tris(1, t)).cast<double>(),
                          c = vertices.col(tris(2, t)).cast<double>();
    const double side = (b - a).cross(c - a).dot(eye - (a + b + c) / 3.0);
    facing[static_cast<size_t>(t)] = side > 0 ? 1 : (side < 0 ? -1 : 0);
  }
  const std::vector<int>& offsets = model.vertex_triangle_offsets();
  const std::vector<int>& around = model.vertex_triangles();
  std::vector<int> out;
  for (int v = 0; v < model.num_vertices(); ++v) {
    if (!candidates.empty() && !candidates[static_cast<size_t>(v)]) continue;
    if (!visible.empty() && !visible[static_cast<size_t>(v)]) continue;
    bool front = false, back = false;
    for (int k = offsets[static_cast<size_t>(v)]; k < offsets[static_cast<size_t>(v) + 1]; ++k) {
      const std::int8_t f = facing[static_cast<size_t>(around[static_cast<size_t>(k)])];
      front = front || f > 0;
      back = back || f < 0;
    }
    if (front && back) out.push_back(v);
  }
  return out;
}

std::vector<std::uint8_t> ContourVisibility(const RenderedImage& image, double tolerance_mm) {
  const int n = static_cast<int>(image.vertex_image.cols());
  std::vector<std::uint8_t> visible(static_cast<size_t>(n), 0);
  for (int v = 0; v < n; ++v) {
    const float u = image.vertex_image(0, v), w = image.vertex_image(1, v);
    if (!(std::isfinite(u) && std::isfinite(w))) continue;
    const long px = std::lround(u), py = std::lround(w);
    if (px < 0 || py < 0 || px >= image.width || py >= image.height) continue;
    for (long y = std::max(0L, py - 1);
         y <= std::min<long>(image.height - 1, py + 1) && !visible[static_cast<size_t>(v)]; ++y) {
      for (long x = std::max(0L, px - 1); x <= std::min<long>(image.width - 1, px + 1); ++x) {
        // Uncovered pixels have depth +infinity.
        if (image.depth[static_cast<size_t>(y * image.width + x)] >= image.vertex_depth[v] - tolerance_mm) {
          visible[static_cast<size_t>(v)] = 1;
          break;
        }
      }
    }
  }
  return visible;
}

cv::Mat DrawTruthScene(const TruthScene& scene) {
  cv::Mat out = scene.image_bgr8.clone();
  const int w = scene.options.width, h = scene.options.height;
  for (const TruthLandmark& l : scene.landmarks) {
    const cv::Point2d p(l.image_px.x(), l.image_px.y());
    if (l.contour) {  // where the anatomical jaw point projects, joined to its contour point
      const Eigen::Vector2d a = ProjectPoint(scene.render, w, h, scene.vertices.col(l.vertex_id).cast<double>());
      cv::line(out, cv::Point2d(a.x(), a.y()), p, cv::Scalar(160, 160, 160), 1, cv::LINE_AA);
    }
    const cv::Scalar colour =
        !l.visible ? cv::Scalar(0, 0, 255) : (l.contour ? cv::Scalar(0, 255, 255) : cv::Scalar(0, 255, 0));
    cv::circle(out, p, 3, colour, 1, cv::LINE_AA);
    cv::putText(out, std::to_string(l.ibug_id), p + cv::Point2d(4, -4), cv::FONT_HERSHEY_PLAIN, 0.8, colour, 1,
                cv::LINE_AA);
  }
  return out;
}

void WritePng(const cv::Mat& image, const std::string& path) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", image, bytes)) throw FormatError(path, "PNG", "an encodable 8-bit image", "failure");
  WriteFileAtomically(path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace mm::fit_truth
