// Reanimating a face in a still image (seed paper sections 3.2, 3.3 and 4.2): the fitted face with a new
// mouth configuration (eq. 5 with gamma replaced), rendered with the fitted pose, camera and light,
// composited into the original image in front of the continued background.
//
// Colour of the new face, per pixel:
//   - where the surface point was visible in the original image, the image's own pixel at the point's
//     original position, times the ratio of the rendered shading now and then (so the image keeps its
//     full resolution, and a lip that turns to the light brightens): I(p') * Y(R_new(p)) / Y(R_orig(p')),
//     with R the model rendered with the extracted texture (end of section 3.1), Y its luminance, and
//     p' = the projection of
//     the same surface point in the fitted configuration;
//   - teeth, the mouth's interior and the inner lips that the image did not show (a closed mouth): R_new,
//     the extracted texture where the image showed the surface, the model's colour (beta) where it did
//     not, lit by the fitted light;
//   - skin the image did not show (behind an inner silhouette that moved, under a rising chin): the
//     image at that pixel inside the old outline, the continued background beyond it; R_new where the
//     image shows the old mouth at that pixel (a chin rising into where an open mouth was);
//   - a point just beyond the original outline (the silhouette a pixel wider): the image there.
// Where the original fitted face covered the image and the new one does not (a mouth that closes, a chin
// that rises), the pixels come from background continuation (runtime/composite, eq. 9) with a stripe 15 mm
// wide in the scene.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "formats/fit_file.h"
#include "runtime/model/morphable_model.h"
#include "runtime/render/rasterizer.h"

namespace mm {
namespace detail {
struct OriginalView;
}

struct StillReanimationOptions {
  double stripe_width_mm = 15;  // section 3.3: the continued background's stripe, in the scene (mm), > 0
  bool continue_background = true;
  // Take the image's pixels where the surface was visible in the original (see above); false: the
  // paper's per-vertex extracted texture everywhere (R_new).
  bool image_detail = true;
  // A surface point counts as visible in the original when its depth is within this of the original
  // z-buffer there (mm, > 0).
  double visibility_tolerance_mm = 2.0;
  // The shading ratio R_new / R_orig is clamped to [1 / max_shading_ratio, max_shading_ratio] (> 1).
  double max_shading_ratio = 2.0;
  // Teeth and the mouth's interior receive this fraction of the fitted light (0..1]: the imaging model
  // casts no shadows, and without them teeth inside the mouth glow as brightly as the lit face; the
  // lips shade them in reality.
  double cavity_light = 0.6;
  // With a motion range: triangles whose normal makes an angle with the direction to the camera whose
  // cosine is below -back_face_cosine in the fitted configuration are not rendered (0..1).
  double back_face_cosine = 0.3;
  // RenderBlurred renders as many of the sub-frames it is given as keep neighbouring ones within this
  // distance of each other in the image (px, >= 0; 0: always all of them): averaging frames that differ
  // by less is the same picture, so a mouth at rest costs one render, not four.
  double min_blur_motion_px = 0.5;
  void Check() const;
};

class StillReanimator {
 public:
  // `image`: the fitted image (8-bit BGR, BGRA or grey), of the fit's size. The fit's texture is used
  // when it has one (else the model's colour). Throws OptionsError / FormatError with one line for a fit
  // that does not belong to the model (coefficient counts), an image of another size, or invalid options.
  StillReanimator(const MorphableModel& model, const FitFile& fit, const cv::Mat& image,
                  const StillReanimationOptions& options = StillReanimationOptions());

  // Restricts the per-frame work to what mouths within `gammas` can change (the speed of section 4.2's
  // frames): vertices that move by more than motion_threshold_mm between the fitted mouth and any of
  // these mouths (and so, by the triangle inequality, any convex combination of them: keyframe and
  // dominance trajectories) are rendered each frame, together with the triangles around them, over the
  // pixels they can reach; the rest is the image as it is. Mouths outside the range are rendered less
  // exactly (the static part stays where the fit put it, the face is clipped to the region). Without a
  // range, every vertex counts as moving and the whole image is rendered.
  void SetMotionRange(const std::vector<Eigen::VectorXf>& gammas, double motion_threshold_mm = 0.05);
  int num_moving_vertices() const { return num_moving_; }
  const cv::Rect& region() const { return region_; }  // the pixels frames can change

  // One output frame with mouth configuration `gamma` (#K_expression), 8-bit BGR of the image's size.
  void RenderFrame(const Eigen::VectorXf& gamma, cv::Mat* out_bgr8);
  // Temporal supersampling (section 4.2): the mean of the frames of several mouth configurations (the
  // sub-frame times of one output frame), which gives motion blur; sub-frames closer than
  // min_blur_motion_px to their neighbours are skipped (options).
  void RenderBlurred(const std::vector<Eigen::VectorXf>& gammas, cv::Mat* out_bgr8);

  const cv::Mat& image() const { return image_; }                       // 8-bit BGR
  const cv::Mat& continued_background() const { return background_; }   // 8-bit BGR
  const cv::Mat& original_face_mask() const { return original_mask_; }  // CV_8U, 255 = face
  const Eigen::VectorXf& fitted_gamma() const { return fitted_gamma_; }
  double stripe_width_px() const { return stripe_width_px_; }
  // CPU time spent so far (seconds): the renderer (instances and rasterization) and the composition
  // (image detail, edges, the sub-frames' mean).
  struct Timings {
    double render_s = 0;
    double compose_s = 0;
    int subframes = 0;
  };
  const Timings& timings() const { return timings_; }
  // The face of the last RenderFrame (the first sub-frame of RenderBlurred): CV_8U, 255 where the new face
  // covers the pixel (for tests and pictures).
  const cv::Mat& last_face_mask() const { return last_face_mask_; }
  // Vertex positions (model frame, mm) of the fitted person with mouth `gamma`.
  void Vertices(const Eigen::VectorXf& gamma, Eigen::Matrix3Xf* vertices) const;

 private:
  // SetMotionRange's steps: the moving subset and the static rest (back faces dropped with a range), the
  // subset's compact arrays, its basis in the span of the range's mouths, the region frames can change,
  // the static part rendered once over it.
  // Throws OptionsError unless gamma has the model's size and finite values.
  void CheckGamma(const Eigen::VectorXf& gamma) const;
  void SetMovingVertices(const std::vector<std::uint8_t>& moving, const std::vector<Eigen::VectorXf>& gammas);
  void SelectTriangles(const std::vector<std::uint8_t>& moving, bool all_moving);
  void CompactSubset(const std::vector<std::uint8_t>& moving);
  void ProjectOntoSpan(const std::vector<Eigen::VectorXf>& gammas);
  void FindRegion(const std::vector<Eigen::VectorXf>& gammas);
  void PrepareStaticLayer(bool all_moving);
  void SubsetVertices(const Eigen::VectorXf& gamma, Eigen::Matrix3Xf* vertices) const;
  cv::Vec3f MovingColor(const detail::OriginalView& view, const RenderedImage& render, std::size_t i, int x,
                        int y) const;
  void ComposeFace(const RenderedImage& render, cv::Mat* sum_f32) const;

  const MorphableModel& model_;
  StillReanimationOptions options_;
  RenderParameters params_;
  RenderOptions render_options_;
  cv::Mat image_, image_f32_, background_, background_f32_, original_mask_;
  Eigen::VectorXf neutral_vertices_;  // #3N: mean + shape basis alpha (+ u_mean), without gamma
  Eigen::VectorXf fitted_gamma_;
  Eigen::Matrix3Xf albedo_;  // 3 by #N
  RenderedImage original_;   // the fitted configuration
  cv::Rect original_box_;    // bounding box of original_mask_
  double stripe_width_px_ = 0;

  // The moving part (SetMotionRange; all of the model without a range): the triangles with a moving
  // vertex and their vertices, compacted.
  int num_moving_ = 0;
  std::vector<int> subset_vertex_ids_;       // subset vertex -> model vertex
  std::vector<std::uint8_t> subset_static_;  // subset vertex does not move (keeps its fitted colour)
  std::vector<int> subset_triangle_ids_;     // subset triangle -> model triangle
  Eigen::Matrix3Xi subset_triangles_;        // 3 by #T_subset, subset vertex ids
  std::vector<std::uint8_t> subset_segments_;
  Eigen::Matrix3Xf subset_albedo_;
  Eigen::VectorXf subset_neutral_;  // #3n_subset
  RowMatrixXf subset_basis_;        // #3n_subset by #K_expression
  Eigen::MatrixXf span_;            // #K_expression by r: the range's span (empty: none)
  RowMatrixXf span_basis_;          // #3n_subset by r
  Eigen::VectorXf span_origin_;     // #3n_subset: the subset in the fitted configuration
  // The static rest, rendered once in the fitted configuration over the region.
  RenderedImage static_layer_;
  cv::Mat static_color_;
  float max_vertex_gain_ = 0;   // mm per unit coefficient (span or subset basis), moving vertices
  float rest_vertex_gain_ = 0;  // the largest gain of the vertices not followed
  RowMatrixXf followed_rows_;   // the basis rows of the (up to 2048) vertices of the largest gains
  float pixels_per_mm_ =
      0;  // at the face's nearest depth  // CV_32FC3 BGR over the region: the static part's colour in every frame
  std::vector<int> static_triangle_ids_;  // static layer triangle -> model triangle
  cv::Rect region_;                       // frames change pixels inside it only
  RenderParameters region_params_;        // params_ with the principal point moved to the region
  RenderOptions region_options_;

  // Per frame scratch.
  Renderer renderer_;
  std::vector<RenderedImage> renders_ = std::vector<RenderedImage>(1);
  Eigen::Matrix3Xf vertices_;
  cv::Mat sum_f32_;
  mutable cv::Mat last_face_mask_, face_scratch_, mask_scratch_;
  mutable std::vector<cv::Vec3f> now_;
  std::vector<cv::Vec3f> subset_fitted_color_;  // BGR
  std::vector<cv::Vec4f> subset_fitted_point_;  // image x, y (px; NaN: not projectable), depth (mm), 0
  Timings timings_;
};

}  // namespace mm
