#include "runtime/reanimate/video_reanimator.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <string>
#include <unordered_map>

#include "formats/error.h"
#include "formats/options.h"
#include "runtime/composite/background_continuation.h"
#include "runtime/composite/composite.h"
#include "runtime/reanimate/image_detail.h"
#include "runtime/render/camera.h"

namespace mm {
namespace {

// The calling thread's CPU time (s): the stage timings stay meaningful on a machine shared with other work.
struct Clock {
  using time_point = double;
  static double now() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  }
};
double Seconds(double a, double b) { return b - a; }

std::string Size(int width, int height) { return std::to_string(width) + " x " + std::to_string(height) + " px"; }

// Per vertex, how much of a new mouth's motion it takes: 1, except for skin within `damping_mm` of the
// mesh's open border (the neck's cut), where it falls smoothly to 0. The mouth components of a model move
// the neck a little too, and its cut edge, drawn over the clothes, would flicker where it moved; the
// paper's face ends above it.
std::vector<float> NeckWeights(const MorphableModel& model, const Eigen::Matrix3Xf& neutral, double damping_mm) {
  const int n = model.num_vertices();
  std::vector<float> weight(static_cast<std::size_t>(n), 1.0f);
  if (damping_mm <= 0) return weight;
  const std::vector<std::uint8_t>& segments = model.vertex_segments();
  auto skin = [&](int v) {
    return segments.empty() || segments[static_cast<std::size_t>(v)] == static_cast<std::uint8_t>(Segment::kSkin);
  };
  std::unordered_map<std::uint64_t, int> edges;
  const Eigen::Matrix3Xi& triangles = model.triangles();
  for (int t = 0; t < triangles.cols(); ++t) {
    for (int e = 0; e < 3; ++e) {
      const auto a = static_cast<std::uint32_t>(triangles(e, t)),
                 b = static_cast<std::uint32_t>(triangles((e + 1) % 3, t));
      ++edges[(static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b)];
    }
  }
  std::vector<int> border;
  std::vector<std::uint8_t> on_border(static_cast<std::size_t>(n), 0);
  for (const auto& [key, count] : edges) {
    if (count != 1) continue;
    for (const int v : {static_cast<int>(key >> 32), static_cast<int>(key & 0xffffffffu)}) {
      if (skin(v) && !on_border[static_cast<std::size_t>(v)])
        on_border[static_cast<std::size_t>(v)] = 1, border.push_back(v);
    }
  }
  if (border.empty()) return weight;
  const auto d = static_cast<float>(damping_mm);
  for (int v = 0; v < n; ++v) {
    if (!skin(v)) continue;
    float nearest = std::numeric_limits<float>::infinity();
    for (const int b : border) nearest = std::min(nearest, (neutral.col(v) - neutral.col(b)).squaredNorm());
    const float x = std::min(1.0f, std::sqrt(nearest) / d);
    weight[static_cast<std::size_t>(v)] = x * x * (3 - 2 * x);
  }
  return weight;
}

// Fills the holes of a rasterized face (pixels its triangles leave open inside the outline, cracks at
// grazing triangles) over `box` of the full-frame mask: only what the box's border reaches outside the face
// is background (section 3.3's segmentation, as StillReanimator does).
void FillHoles(const cv::Rect& box, cv::Mat* mask) {
  cv::Mat outside(box.height + 2, box.width + 2, CV_8U, cv::Scalar(0));
  (*mask)(box).copyTo(outside(cv::Rect(1, 1, box.width, box.height)));
  cv::floodFill(outside, cv::Point(0, 0), cv::Scalar(128));
  cv::Mat filled = outside(cv::Rect(1, 1, box.width, box.height)) != 128;
  filled.copyTo((*mask)(box));
}

}  // namespace

void VideoReanimationOptions::Check() const {
  const OptionChecker check("VideoReanimationOptions");
  check.Nested("still", still);
  check.Require(background_window_frames >= 0 && background_window_frames <= 60, "background_window_frames",
                background_window_frames, "must be in 0..60");
  check.Require(background_margin_px >= 0 && background_margin_px <= 8, "background_margin_px", background_margin_px,
                "must be in 0..8");
  check.Require(std::isfinite(neck_damping_mm) && neck_damping_mm >= 0 && neck_damping_mm <= 500, "neck_damping_mm",
                neck_damping_mm, "must be in [0, 500]");
}

VideoReanimator::VideoReanimator(const MorphableModel& model, const TrackFile& track,
                                 const VideoReanimationOptions& options)
    : model_(model), track_(track), options_(options) {
  options_.Check();
  CheckRenderParameters(track_.render);
  if (track_.width < 1 || track_.height < 1 || track_.width > 16384 || track_.height > 16384) {
    throw OptionsError("VideoReanimator: the track's frame size " + Size(track_.width, track_.height) +
                       " must be 1..16384 px each way");
  }
  if (track_.frames.empty()) throw OptionsError("VideoReanimator: the track has no frames");
  Coefficients person;
  person.shape = track_.shape_coefficients.cast<float>();
  person.color = track_.color_coefficients.cast<float>();
  model_.CheckCoefficients(person);  // throws OptionsError for a track of another model's size
  for (std::size_t f = 0; f < track_.frames.size(); ++f) {
    const Eigen::VectorXd& gamma = track_.frames[f].expression;
    if (gamma.size() != model_.num_expression() || !gamma.allFinite()) {
      throw OptionsError("VideoReanimator: the track's frame " + std::to_string(f) + " has " +
                         std::to_string(gamma.size()) + " expression coefficients (or a non-finite one), the model " +
                         std::to_string(model_.num_expression()));
    }
    if (!track_.frames[f].rotation_rad.allFinite() || !track_.frames[f].translation_mm.allFinite()) {
      throw OptionsError("VideoReanimator: the track's frame " + std::to_string(f) + " has a non-finite pose");
    }
  }
  const auto n = model_.num_vertices();
  if (track_.extracted_texture.size() != 0 && track_.extracted_texture.size() != 3 * static_cast<Eigen::Index>(n)) {
    throw OptionsError("VideoReanimator: the track's texture has " + std::to_string(track_.extracted_texture.size()) +
                       " values, the model's 3 x " + std::to_string(n) + " vertices need " + std::to_string(3 * n));
  }

  // The person without gamma (eq. 5 with gamma = 0), and the texture.
  const Instance base = model_.ComputeInstance(person);
  Eigen::Matrix3Xf albedo = base.albedo;
  if (track_.extracted_texture.size() != 0) {
    albedo = Eigen::Map<const Eigen::Matrix3Xf>(track_.extracted_texture.data(), 3, n);
  }
  SelectVisibleMesh(base.vertices, albedo);
  // Sub-frame selection: the basis rows (3 per vertex) of the 2,048 vertices that move most per unit of
  // gamma, and the largest gain of the others (a bound of their motion).
  const RowMatrixXf& basis = model_.expression_basis();
  std::vector<std::pair<float, int>> gains;
  gains.reserve(static_cast<std::size_t>(n));
  for (int v = 0; v < n; ++v) gains.emplace_back(basis.middleRows(3 * v, 3).norm(), v);
  const std::size_t followed = std::min<std::size_t>(gains.size(), 2048);
  std::partial_sort(gains.begin(), gains.begin() + static_cast<std::ptrdiff_t>(followed), gains.end(),
                    [](const auto& a, const auto& b) { return a.first > b.first; });
  rest_vertex_gain_ = followed < gains.size() ? gains[followed].first : 0.0f;
  followed_rows_.resize(static_cast<Eigen::Index>(3 * followed), basis.cols());
  for (std::size_t k = 0; k < followed; ++k) {
    followed_rows_.middleRows(static_cast<Eigen::Index>(3 * k), 3) = basis.middleRows(3 * gains[k].second, 3);
  }
}

void VideoReanimator::SelectVisibleMesh(const Eigen::Matrix3Xf& neutral, const Eigen::Matrix3Xf& albedo) {
  // The camera's position in the model frame, per frame (the model point v is at R v + t in the camera
  // frame, the camera at its origin: at -R^T t), rounded to 5 mm (a fraction of a degree at the face's
  // distance): a clip has few distinct ones.
  std::vector<Eigen::Vector3f> cameras;
  for (const TrackFrame& frame : track_.frames) {
    const Eigen::Matrix3d r = RotationFromAngles<double>(frame.rotation_rad);
    const Eigen::Vector3f c = (-(r.transpose() * frame.translation_mm)).cast<float>();
    const Eigen::Vector3f rounded = (c / 5.0f).array().round() * 5.0f;
    if (std::find(cameras.begin(), cameras.end(), rounded) == cameras.end()) cameras.push_back(rounded);
  }
  // A triangle is kept when it faces the camera in some frame: the cosine between its normal (the neutral
  // face's) and the direction to the camera above -back_face_cosine (the margin covers what a mouth
  // movement turns it by); the mouth's inside always. The rest (the back of the head) is never seen.
  const Eigen::Matrix3Xi& triangles = model_.triangles();
  const auto cosine = static_cast<float>(options_.still.back_face_cosine);
  const bool has_segments = !model_.vertex_segments().empty();
  std::vector<int> kept_triangles;
  for (int t = 0; t < triangles.cols(); ++t) {
    const Eigen::Vector3f v0 = neutral.col(triangles(0, t));
    const Eigen::Vector3f normal = (neutral.col(triangles(1, t)) - v0).cross(neutral.col(triangles(2, t)) - v0);
    bool keep =
        has_segments && detail::InsideMouth(model_.vertex_segments()[static_cast<std::size_t>(triangles(0, t))]);
    for (std::size_t c = 0; c < cameras.size() && !keep; ++c) {
      const Eigen::Vector3f to_camera = cameras[c] - v0;
      keep = normal.dot(to_camera) >= -cosine * normal.norm() * to_camera.norm();
    }
    if (keep) kept_triangles.push_back(t);
  }
  const int n = model_.num_vertices();
  std::vector<int> compact(static_cast<std::size_t>(n), -1);
  mesh_vertex_ids_.clear();
  mesh_triangles_.resize(3, static_cast<Eigen::Index>(kept_triangles.size()));
  for (std::size_t i = 0; i < kept_triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const int v = triangles(k, kept_triangles[i]);
      if (compact[static_cast<std::size_t>(v)] < 0) {
        compact[static_cast<std::size_t>(v)] = static_cast<int>(mesh_vertex_ids_.size());
        mesh_vertex_ids_.push_back(v);
      }
      mesh_triangles_(k, static_cast<Eigen::Index>(i)) = compact[static_cast<std::size_t>(v)];
    }
  }
  const auto m = static_cast<Eigen::Index>(mesh_vertex_ids_.size());
  mesh_segments_.assign(has_segments ? static_cast<std::size_t>(m) : 0, 0);
  mesh_albedo_.resize(3, m);
  mesh_neutral_.resize(3 * m);
  mesh_basis_.resize(3 * m, model_.num_expression());
  mesh_rest_basis_.resize(3 * m, model_.num_expression());
  const std::vector<float> weight = NeckWeights(model_, neutral, options_.neck_damping_mm);
  for (Eigen::Index i = 0; i < m; ++i) {
    const int v = mesh_vertex_ids_[static_cast<std::size_t>(i)];
    if (has_segments)
      mesh_segments_[static_cast<std::size_t>(i)] = model_.vertex_segments()[static_cast<std::size_t>(v)];
    mesh_albedo_.col(i) = albedo.col(v);
    mesh_neutral_.segment<3>(3 * i) = neutral.col(v);
    const float w = weight[static_cast<std::size_t>(v)];
    mesh_basis_.middleRows(3 * i, 3) = w * model_.expression_basis().middleRows(3 * v, 3);
    mesh_rest_basis_.middleRows(3 * i, 3) = (1 - w) * model_.expression_basis().middleRows(3 * v, 3);
  }
}

RenderParameters VideoReanimator::FrameParameters(int frame) const { return track_.FrameRender(frame); }

Eigen::VectorXf VideoReanimator::TrackedGamma(int frame) const {
  if (frame < 0 || frame >= static_cast<int>(track_.frames.size())) {
    throw OptionsError("VideoReanimator: frame " + std::to_string(frame) + " is not in the track (" +
                       std::to_string(track_.frames.size()) + " frames)");
  }
  return track_.frames[static_cast<std::size_t>(frame)].expression.cast<float>();
}

void VideoReanimator::Vertices(const Eigen::VectorXf& gamma, Eigen::Matrix3Xf* vertices) const {
  vertices->resize(3, static_cast<Eigen::Index>(mesh_vertex_ids_.size()));
  Eigen::Map<Eigen::VectorXf> flat(vertices->data(), vertices->size());
  flat.noalias() = mesh_neutral_;
  // Only up to the last non-zero coefficient: a tracked mouth has 4 (section 4.1), not the model's all.
  Eigen::Index used = gamma.size();
  while (used > 0 && gamma[used - 1] == 0) --used;
  if (used > 0) {
    flat.noalias() += mesh_basis_.leftCols(used) * gamma.head(used);
    flat.noalias() += mesh_rest_basis_.leftCols(used) * gamma.head(used);
  }
}

void VideoReanimator::SubframeVertices(const std::vector<Eigen::VectorXf>& gammas, const Eigen::VectorXf& tracked) {
  // All sub-frames in one product: the basis (the largest array of a frame) is read once, not per
  // sub-frame.
  const auto k = static_cast<Eigen::Index>(gammas.size());
  Eigen::MatrixXf g(model_.num_expression(), k);
  for (Eigen::Index s = 0; s < k; ++s) g.col(s) = gammas[static_cast<std::size_t>(s)];
  Eigen::Index used = g.rows();
  while (used > 0 && g.row(used - 1).isZero(0)) --used;
  if (subframe_vertices_.size() < gammas.size()) subframe_vertices_.resize(gammas.size());
  if (used > 0) subframe_flat_.noalias() = mesh_basis_.leftCols(used) * g.topRows(used);
  const auto m = static_cast<Eigen::Index>(mesh_vertex_ids_.size());
  // The neck's share stays where the tracked mouth put it.
  Eigen::Index tracked_used = tracked.size();
  while (tracked_used > 0 && tracked[tracked_used - 1] == 0) --tracked_used;
  rest_flat_ = mesh_neutral_;
  if (tracked_used > 0) rest_flat_.noalias() += mesh_rest_basis_.leftCols(tracked_used) * tracked.head(tracked_used);
  for (Eigen::Index s = 0; s < k; ++s) {
    Eigen::Matrix3Xf& v = subframe_vertices_[static_cast<std::size_t>(s)];
    v.resize(3, m);
    Eigen::Map<Eigen::VectorXf> flat(v.data(), v.size());
    flat = rest_flat_;
    if (used > 0) flat += subframe_flat_.col(s);
  }
}

cv::Rect VideoReanimator::ProjectedBox(const Eigen::Matrix3Xf& vertices, const RenderParameters& params) const {
  const Eigen::Matrix3f rotation = RotationFromAngles<double>(params.rotation_rad).cast<float>();
  const Eigen::Vector3f translation = params.translation_mm.cast<float>();
  const Eigen::Vector2d centre = ImageCenter(params, track_.width, track_.height);
  const auto focal = static_cast<float>(params.focal_length_px);
  const auto cx = static_cast<float>(centre.x()), cy = static_cast<float>(centre.y());
  constexpr float kNearMm = 1.0f;  // RenderOptions::near_mm's default
  float x0 = std::numeric_limits<float>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (Eigen::Index v = 0; v < vertices.cols(); ++v) {
    const Eigen::Vector3f q = rotation * vertices.col(v) + translation;
    const float w = -q.z();
    if (w <= kNearMm) continue;
    const float u = cx + focal * q.x() / w, vv = cy - focal * q.y() / w;
    x0 = std::min(x0, u), x1 = std::max(x1, u), y0 = std::min(y0, vv), y1 = std::max(y1, vv);
  }
  if (!(x1 >= x0)) return {};
  // 3 px more for rounding and the soft edge; clipped to the frame (far outside: empty).
  const double bx0 = std::max(-1.0, std::floor(static_cast<double>(x0)) - 3);
  const double by0 = std::max(-1.0, std::floor(static_cast<double>(y0)) - 3);
  const double bx1 = std::min(track_.width + 1.0, std::ceil(static_cast<double>(x1)) + 4);
  const double by1 = std::min(track_.height + 1.0, std::ceil(static_cast<double>(y1)) + 4);
  if (bx1 <= bx0 || by1 <= by0) return {};
  const cv::Rect box(static_cast<int>(bx0), static_cast<int>(by0), static_cast<int>(bx1 - bx0),
                     static_cast<int>(by1 - by0));
  return box & cv::Rect(0, 0, track_.width, track_.height);
}

void VideoReanimator::RenderRegion(const Eigen::Matrix3Xf& vertices, const RenderParameters& params,
                                   const cv::Rect& region, RenderedImage* out) {
  // The same projection with the principal point moved to the region.
  RenderParameters p = params;
  p.principal_point_px.x() += 0.5 * (track_.width - region.width) - region.x;
  p.principal_point_px.y() += 0.5 * (track_.height - region.height) - region.y;
  RenderOptions ro;
  ro.width = region.width;
  ro.height = region.height;
  ro.compute_visibility = false;
  ro.cull_backfaces = options_.cull_backfaces;
  renderer_.Render(vertices, mesh_albedo_, mesh_triangles_, mesh_segments_, p, ro, out);
}

void VideoReanimator::AddFrame(const cv::Mat& bgr8) {
  const int f = frames_added_;
  if (ended_) throw OptionsError("VideoReanimator::AddFrame: the video has ended (EndOfVideo)");
  if (f >= static_cast<int>(track_.frames.size())) {
    throw OptionsError("VideoReanimator::AddFrame: frame " + std::to_string(f) + " is beyond the track's " +
                       std::to_string(track_.frames.size()) + " frames");
  }
  if (bgr8.type() != CV_8UC3 || bgr8.cols != track_.width || bgr8.rows != track_.height) {
    throw OptionsError("VideoReanimator::AddFrame: frame " + std::to_string(f) + " is " + Size(bgr8.cols, bgr8.rows) +
                       " of type " + cv::typeToString(bgr8.type()) + ", the track's frames are " +
                       Size(track_.width, track_.height) + " 8-bit BGR (CV_8UC3)");
  }
  const auto t0 = Clock::now();
  Kept k;
  if (!render_pool_.empty()) {
    // A dropped frame's buffers: rendering into them allocates nothing (and touches no new pages).
    k.render = std::move(render_pool_.back());
    render_pool_.pop_back();
  }
  k.frame = f;
  k.image = bgr8.clone();
  k.lost = track_.frames[static_cast<std::size_t>(f)].status == TrackStatus::kLost;
  if (!k.lost) {
    const RenderParameters params = FrameParameters(f);
    Vertices(TrackedGamma(f), &vertices_);
    k.region = ProjectedBox(vertices_, params);
    if (k.region.empty()) {
      k.lost = true;  // the face is outside the frame
    } else {
      RenderRegion(vertices_, params, k.region, &k.render);
      k.face_mask = cv::Mat(track_.height, track_.width, CV_8U, cv::Scalar(0));
      float nearest = std::numeric_limits<float>::infinity();
      for (int ry = 0; ry < k.region.height; ++ry) {
        auto* m = k.face_mask.ptr<std::uint8_t>(ry + k.region.y) + k.region.x;
        for (int rx = 0; rx < k.region.width; ++rx) {
          const std::size_t i = static_cast<std::size_t>(ry) * k.region.width + rx;
          if (k.render.mask[i] == 0) continue;
          m[rx] = 255;
          nearest = std::min(nearest, k.render.depth[i]);
        }
      }
      if (!std::isfinite(nearest)) {
        k.lost = true;  // covers no pixel centre
      } else {
        FillHoles(k.region, &k.face_mask);
        k.nearest_depth_mm = nearest;
        if (options_.background_margin_px > 0) {
          const int side = 2 * options_.background_margin_px + 1;
          cv::dilate(k.face_mask, k.background_mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(side, side)));
        } else {
          k.background_mask = k.face_mask;
        }
      }
    }
    if (k.lost) k.face_mask.release(), k.background_mask.release();
  }
  kept_.push_back(std::move(k));
  ++frames_added_;
  ++timings_.frames_added;
  timings_.tracked_render_s += Seconds(t0, Clock::now());
}

const VideoReanimator::Kept* VideoReanimator::Find(int frame) const {
  if (kept_.empty() || frame < kept_.front().frame || frame > kept_.back().frame) return nullptr;
  return &kept_[static_cast<std::size_t>(frame - kept_.front().frame)];
}

bool VideoReanimator::CanRender(int frame) const {
  return Find(frame) != nullptr && (ended_ || frames_added_ > frame + options_.background_window_frames);
}

cv::Mat VideoReanimator::TrackedFaceMask(int frame) const {
  const Kept* k = Find(frame);
  if (k == nullptr) {
    throw OptionsError("VideoReanimator::TrackedFaceMask: frame " + std::to_string(frame) + " is not kept");
  }
  return k->face_mask;
}

std::vector<Eigen::VectorXf> VideoReanimator::ChooseSubframes(const std::vector<Eigen::VectorXf>& gammas,
                                                              float pixels_per_mm) const {
  // As StillReanimator::RenderBlurred: as many sub-frames as keep neighbouring ones within
  // min_blur_motion_px of each other in the image, evenly chosen from those given.
  if (gammas.size() < 2 || options_.still.min_blur_motion_px <= 0) return gammas;
  float path = 0;  // the fastest vertex's path over the frame (mm)
  for (std::size_t k = 1; k < gammas.size(); ++k) {
    const Eigen::VectorXf step = gammas[k] - gammas[k - 1];
    const Eigen::VectorXf moved = followed_rows_ * step;
    float largest = rest_vertex_gain_ * step.norm();
    for (Eigen::Index v = 0; v + 2 < moved.size(); v += 3) largest = std::max(largest, moved.segment<3>(v).norm());
    path += largest;
  }
  const double motion_px = static_cast<double>(path * pixels_per_mm);
  const auto needed = static_cast<std::size_t>(std::ceil(motion_px / options_.still.min_blur_motion_px));
  const std::size_t n = std::clamp<std::size_t>(needed, 1, gammas.size());
  if (n == gammas.size()) return gammas;
  std::vector<Eigen::VectorXf> chosen;
  for (std::size_t k = 0; k < n; ++k)
    chosen.push_back(gammas[std::min(gammas.size() - 1, (2 * k + 1) * gammas.size() / (2 * n))]);
  return chosen;
}

void VideoReanimator::FillBackground(const Kept& k, const cv::Rect& region, const cv::Mat& need, cv::Mat* background) {
  const int window = options_.background_window_frames;
  cv::Mat holes(region.size(), CV_8U, cv::Scalar(0));  // needed and not found in a neighbour
  int from_neighbours = 0, holes_left = 0;
  for (int ry = 0; ry < region.height; ++ry) {
    const auto* n = need.ptr<std::uint8_t>(ry);
    auto* b = background->ptr<cv::Vec3f>(ry);
    for (int rx = 0; rx < region.width; ++rx) {
      if (n[rx] == 0) continue;
      const int x = rx + region.x, y = ry + region.y;
      const Kept* source = nullptr;
      // The nearest frame either way (the earlier first) whose tracked face leaves the pixel to the
      // background; lost frames have no trusted face mask and never serve.
      for (int d = 1; d <= window && source == nullptr; ++d) {
        for (const int g : {k.frame - d, k.frame + d}) {
          const Kept* other = Find(g);
          if (other == nullptr || other->lost || other->background_mask.at<std::uint8_t>(y, x) != 0) continue;
          source = other;
          break;
        }
      }
      if (source != nullptr) {
        const cv::Vec3b& p = source->image.at<cv::Vec3b>(y, x);
        b[rx] = cv::Vec3f(p[0], p[1], p[2]) * (1.0f / 255);
        ++from_neighbours;
      } else {
        holes.at<std::uint8_t>(ry, rx) = 255;
        ++holes_left;
      }
    }
  }
  report_.from_neighbours_px = from_neighbours;
  report_.continued_px = holes_left;
  if (holes_left == 0 || !options_.still.continue_background) return;  // (off: the frame's own pixels stay)

  // Section 3.3 for the rest: the background reflected across the contour of what is still unknown (the
  // tracked face less the pixels found in neighbours), over the holes' box grown by twice the stripe (a
  // hole pixel within the stripe has its nearest background pixel within the stripe, and its mirror point
  // within twice that; the box's border is not a contour).
  const cv::Rect hole_box = cv::boundingRect(holes) + region.tl();
  const int grow = 2 * static_cast<int>(std::ceil(stripe_width_px_)) + 4;
  const cv::Rect roi =
      cv::Rect(hole_box.x - grow, hole_box.y - grow, hole_box.width + 2 * grow, hole_box.height + 2 * grow) &
      cv::Rect(0, 0, track_.width, track_.height);
  cv::Mat image = k.image(roi).clone();
  cv::Mat unknown = k.face_mask(roi).clone();
  // The pixels found in neighbours are background now: written into the image, out of the mask.
  const cv::Rect overlap = region & roi;
  for (int y = overlap.y; y < overlap.y + overlap.height; ++y) {
    for (int x = overlap.x; x < overlap.x + overlap.width; ++x) {
      const int rx = x - region.x, ry = y - region.y;
      if (need.at<std::uint8_t>(ry, rx) == 0 || holes.at<std::uint8_t>(ry, rx) != 0) continue;
      const cv::Vec3f& b = background->at<cv::Vec3f>(ry, rx);
      image.at<cv::Vec3b>(y - roi.y, x - roi.x) =
          cv::Vec3b(cv::saturate_cast<std::uint8_t>(255 * b[0]), cv::saturate_cast<std::uint8_t>(255 * b[1]),
                    cv::saturate_cast<std::uint8_t>(255 * b[2]));
      unknown.at<std::uint8_t>(y - roi.y, x - roi.x) = 0;
    }
  }
  BackgroundContinuationOptions bg;
  bg.stripe_width_px = stripe_width_px_;
  const cv::Mat continued = ContinueBackground(image, unknown, bg).image;
  for (int ry = 0; ry < region.height; ++ry) {
    for (int rx = 0; rx < region.width; ++rx) {
      if (holes.at<std::uint8_t>(ry, rx) == 0) continue;
      const int x = rx + region.x - roi.x, y = ry + region.y - roi.y;
      if (x < 0 || y < 0 || x >= roi.width || y >= roi.height) continue;
      const cv::Vec3b& p = continued.at<cv::Vec3b>(y, x);
      background->at<cv::Vec3f>(ry, rx) = cv::Vec3f(p[0], p[1], p[2]) * (1.0f / 255);
    }
  }
}

void VideoReanimator::CheckRender(int frame, const std::vector<Eigen::VectorXf>& gammas) const {
  if (!CanRender(frame)) {
    throw OptionsError("VideoReanimator::Render: frame " + std::to_string(frame) +
                       (Find(frame) == nullptr
                            ? std::string(" is not kept (added ") + std::to_string(frames_added_) +
                                  " frames; frames before the window are dropped)"
                            : std::string(" needs the ") + std::to_string(options_.background_window_frames) +
                                  " frames after it (or EndOfVideo)"));
  }
  if (gammas.empty()) throw OptionsError("VideoReanimator::Render: no sub-frames");
  for (const Eigen::VectorXf& gamma : gammas) {
    if (gamma.size() != model_.num_expression() || !gamma.allFinite()) {
      throw OptionsError("VideoReanimator::Render: gamma has " + std::to_string(gamma.size()) +
                         " coefficients (or a non-finite one), the model has " +
                         std::to_string(model_.num_expression()));
    }
  }
}

cv::Rect VideoReanimator::RenderNewFaces(const Kept& k, const RenderParameters& params,
                                         const std::vector<Eigen::VectorXf>& subframes) {
  // The new faces' vertices, and the region: the tracked face's box and theirs.
  SubframeVertices(subframes, TrackedGamma(k.frame));
  cv::Rect region = k.region;
  for (std::size_t s = 0; s < subframes.size(); ++s) region |= ProjectedBox(subframe_vertices_[s], params);
  if (renders_.size() < subframes.size()) renders_.resize(subframes.size());
  for (std::size_t s = 0; s < subframes.size(); ++s) {
    RenderRegion(subframe_vertices_[s], params, region, &renders_[s]);
  }
  return region;
}

detail::OriginalView VideoReanimator::TrackedView(const Kept& k, const cv::Rect& region) const {
  detail::OriginalView view;
  view.image_f32 = &image_f32_;
  view.image_origin = region.tl();
  view.render = &k.render;
  view.region = k.region;
  view.triangles = &mesh_triangles_;
  view.image_detail = options_.still.image_detail;
  view.visibility_tolerance_mm = static_cast<float>(options_.still.visibility_tolerance_mm);
  view.max_shading_ratio = static_cast<float>(options_.still.max_shading_ratio);
  view.cavity_light = static_cast<float>(options_.still.cavity_light);
  view.render_moved_unseen = options_.rendered_where_unseen;
  return view;
}

void VideoReanimator::ComposeSubframe(const Kept& k, const cv::Rect& region, const detail::OriginalView& view,
                                      std::size_t s) {
  const RenderedImage& r = renders_[s];
  const Eigen::Matrix3Xi& triangles = mesh_triangles_;
  const cv::Mat& image_f32 = image_f32_;
  cv::Mat& face_f32 = faces_[s];
  face_f32.create(region.size(), CV_32FC3);
  cv::Mat& mask = mask_;
  mask.create(region.size(), CV_8U);
  mask.setTo(cv::Scalar(0));
  for (int ry = 0; ry < region.height; ++ry) {
    auto* face = face_f32.ptr<cv::Vec3f>(ry);
    auto* m = mask.ptr<std::uint8_t>(ry);
    for (int rx = 0; rx < region.width; ++rx) {
      const std::size_t i = static_cast<std::size_t>(ry) * region.width + rx;
      if (r.mask[i] == 0) continue;
      m[rx] = 255;
      const int t = r.triangle[i];
      const float* b = &r.barycentric[3 * i];
      const float* c = &r.color[3 * i];
      // The same surface point in the tracked configuration (same triangle, same barycentrics).
      cv::Vec3f before(0, 0, 0);
      float px = 0, py = 0, depth = 0;
      for (int v = 0; v < 3; ++v) {
        const int id = triangles(v, t);
        before +=
            b[v] * cv::Vec3f(k.render.vertex_color(2, id), k.render.vertex_color(1, id), k.render.vertex_color(0, id));
        px += b[v] * k.render.vertex_image(0, id);
        py += b[v] * k.render.vertex_image(1, id);
        depth += b[v] * k.render.vertex_depth[id];
      }
      // vertex_image is in the tracked render's region: to frame coordinates.
      px += static_cast<float>(k.region.x), py += static_cast<float>(k.region.y);
      // Skin the tracked face hid that now shows: the frame's pixel there.
      face[rx] =
          detail::ImageDetailColor(view, cv::Vec3f(c[2], c[1], c[0]), before, px, py, depth, t, r.segment[i],
                                   rx + region.x, ry + region.y, [&] { return image_f32.at<cv::Vec3f>(ry, rx); });
    }
  }
  // Pixels the rasterized face leaves open inside its outline are face (as the tracked face's): they show
  // the frame's own pixel, and no edge ramp runs around them.
  mask.copyTo(rasterized_);
  FillHoles(cv::Rect(0, 0, region.width, region.height), &mask);
  for (int ry = 0; ry < region.height; ++ry) {
    auto* face = face_f32.ptr<cv::Vec3f>(ry);
    const auto* m = mask.ptr<std::uint8_t>(ry);
    const auto* rm = rasterized_.ptr<std::uint8_t>(ry);
    const auto* im = image_f32.ptr<cv::Vec3f>(ry);
    for (int rx = 0; rx < region.width; ++rx) {
      if (m[rx] != 0 && rm[rx] == 0) face[rx] = im[rx];
    }
  }
  if (s == 0) {
    last_face_mask_ = cv::Mat(track_.height, track_.width, CV_8U, cv::Scalar(0));
    mask.copyTo(last_face_mask_(region));
  }
  alphas_[s] = cv::countNonZero(mask) > 0 ? CoverageFromMask(mask) : cv::Mat(region.size(), CV_32F, cv::Scalar(0));
  // Background is needed where the tracked face was and the new face covers the pixel less than it did:
  // revealed pixels (alpha 0) and the new outline's ramp where it lies inside the tracked one. Where both
  // outlines' ramps agree (what did not move, the neck's outline) the frame already shows the mix of face
  // and background there.
  const cv::Mat tracked = k.face_mask(region);
  needs_[s].create(region.size(), CV_8U);
  needs_[s].setTo(cv::Scalar(0));
  for (int ry = 0; ry < region.height; ++ry) {
    const auto* a = alphas_[s].ptr<float>(ry);
    const auto* tm = tracked.ptr<std::uint8_t>(ry);
    const auto* ti = tracked_inner_.ptr<std::uint8_t>(ry);
    const auto* ta = tracked_alpha_.ptr<float>(ry);
    auto* n = needs_[s].ptr<std::uint8_t>(ry);
    for (int rx = 0; rx < region.width; ++rx) {
      if (tm[rx] == 0 || a[rx] >= 1) continue;
      if (a[rx] > 0 && (ti[rx] == 0 || a[rx] >= ta[rx] - 0.05f)) continue;
      n[rx] = 255;
    }
  }
}

void VideoReanimator::Blend(const cv::Rect& region, std::size_t count, cv::Mat* out_bgr8) {
  // Each sub-frame over its background (the frame, or the revealed background where it needs one),
  // averaged (motion blur).
  sum_f32_.create(region.size(), CV_32FC3);
  sum_f32_.setTo(cv::Scalar::all(0));
  for (std::size_t s = 0; s < count; ++s) {
    for (int ry = 0; ry < region.height; ++ry) {
      const auto* a = alphas_[s].ptr<float>(ry);
      const auto* f = faces_[s].ptr<cv::Vec3f>(ry);
      const auto* n = needs_[s].ptr<std::uint8_t>(ry);
      const auto* g = background_f32_.ptr<cv::Vec3f>(ry);
      const auto* im = image_f32_.ptr<cv::Vec3f>(ry);
      auto* o = sum_f32_.ptr<cv::Vec3f>(ry);
      for (int rx = 0; rx < region.width; ++rx) {
        const cv::Vec3f& under = n[rx] != 0 ? g[rx] : im[rx];
        o[rx] += a[rx] > 0 ? cv::Vec3f(a[rx] * f[rx] + (1 - a[rx]) * under) : under;
      }
    }
  }
  cv::Mat roi = (*out_bgr8)(region);
  sum_f32_.convertTo(roi, CV_8UC3, 255.0 / static_cast<double>(count));
}

void VideoReanimator::Render(int frame, const std::vector<Eigen::VectorXf>& gammas, cv::Mat* out_bgr8) {
  CheckRender(frame, gammas);
  const Kept& k = *Find(frame);
  report_ = VideoFrameReport();
  report_.frame = frame;
  k.image.copyTo(*out_bgr8);
  last_face_mask_.release();
  if (k.lost) {
    report_.passed_through = true;
  } else {
    const auto t0 = Clock::now();
    const RenderParameters params = FrameParameters(frame);
    const auto pixels_per_mm = static_cast<float>(params.focal_length_px) / k.nearest_depth_mm;
    stripe_width_px_ =
        StripeWidthPx(options_.still.stripe_width_mm, params.focal_length_px, static_cast<double>(k.nearest_depth_mm));
    const std::vector<Eigen::VectorXf> subframes = ChooseSubframes(gammas, pixels_per_mm);
    const cv::Rect region = RenderNewFaces(k, params, subframes);
    const auto t1 = Clock::now();
    timings_.render_s += Seconds(t0, t1);
    timings_.subframes += static_cast<int>(subframes.size());
    report_.subframes = static_cast<int>(subframes.size());
    report_.region = region;

    // The frame's pixels over the region (float; the colour transfer reads them at the points' tracked
    // positions, which lie in the tracked face's box or just beyond its outline, inside the region), and
    // the tracked face's inside there (mask pixels whose 8 neighbours are all face; the border of the
    // frame does not count as an outline).
    k.image(region).convertTo(image_f32_, CV_32FC3, 1.0 / 255);
    cv::erode(k.face_mask(region), tracked_inner_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
    tracked_alpha_ = cv::countNonZero(k.face_mask(region)) > 0 ? CoverageFromMask(k.face_mask(region))
                                                               : cv::Mat(region.size(), CV_32F, cv::Scalar(0));
    const detail::OriginalView view = TrackedView(k, region);
    // Per sub-frame: the new face's colour and mask, its edge ramp, and which pixels need background.
    if (faces_.size() < subframes.size()) {
      faces_.resize(subframes.size()), alphas_.resize(subframes.size()), needs_.resize(subframes.size());
    }
    need_any_.create(region.size(), CV_8U);
    need_any_.setTo(cv::Scalar(0));
    for (std::size_t s = 0; s < subframes.size(); ++s) {
      ComposeSubframe(k, region, view, s);
      need_any_ |= needs_[s];
    }
    const auto t2 = Clock::now();
    // The background at those pixels: neighbouring frames first, then continuation.
    image_f32_.copyTo(background_f32_);
    report_.revealed_px = cv::countNonZero(need_any_);
    if (report_.revealed_px > 0) FillBackground(k, region, need_any_, &background_f32_);
    const auto t3 = Clock::now();
    Blend(region, subframes.size(), out_bgr8);
    const auto t4 = Clock::now();
    timings_.compose_s += Seconds(t1, t2) + Seconds(t3, t4);
    timings_.background_s += Seconds(t2, t3);
  }
  ++timings_.frames_rendered;
  // The window before this frame is all a later frame can still need.
  while (!kept_.empty() && kept_.front().frame < frame - options_.background_window_frames) {
    render_pool_.push_back(std::move(kept_.front().render));
    kept_.pop_front();
  }
}

}  // namespace mm
