// Reanimating a face in a video (seed paper section 4, steps 4 and 5, and its revealed background): the
// tracked person (alpha, beta and the extracted texture of the track file) with a new mouth
// configuration added at each frame, rendered with that frame's tracked pose and the clip's camera and
// light, coloured from the frame's own pixels by the still version's image-detail transfer
// (still_reanimator.h, image_detail.h: the frame's pixel at the point's tracked position times the ratio
// of the rendered shading now and then; teeth and the mouth's interior lit by the fitted light), and
// composited over the frame.
//
// Revealed background (section 4): pixels that the tracked face covered in this frame and the new face
// does not (comparing the two z-buffers: the tracked face's mask and the new one's) are copied from the
// nearest frame within background_window_frames (10, the paper's) either way whose tracked face does not
// cover that pixel (nearest first, the earlier of two at the same distance); pixels that no such frame
// shows come from background continuation of this frame (section 3.3, eq. 9, runtime/composite) across
// the contour of what is left. This ASSUMES A STATIC CAMERA AND BACKGROUND: a pixel is copied from the
// same image position of another frame, with no motion compensation; a panning camera or a moving
// background would copy the wrong pixels.
//
// Frames whose track status is "lost" (no usable fit: the pose is the last good frame's) are output
// unchanged, and never serve as a source of background for other frames. So is a frame whose tracked
// face covers no pixel of the image.
//
// Streaming: frames are added in order (AddFrame) and only a sliding window is kept: a frame can be
// rendered once the background_window_frames frames after it have been added (or the video has ended),
// and rendering frame f drops the frames before f - background_window_frames. Memory: up to
// 2 * window + 1 frames with their tracked renders (about 8 MB each at 640 x 480, a face of 300 x 400 px)
// when frames are added only as CanRender asks for them.
#pragma once

#include <Eigen/Core>
#include <deque>
#include <opencv2/core.hpp>
#include <vector>

#include "formats/track_file.h"
#include "runtime/model/morphable_model.h"
#include "runtime/reanimate/still_reanimator.h"
#include "runtime/render/rasterizer.h"

namespace mm {
namespace detail {
struct OriginalView;
}

struct VideoReanimationOptions {
  // The still version's colour transfer and continuation: stripe_width_mm, continue_background (the
  // fallback when no neighbouring frame shows a revealed pixel; false: the frame's own pixel stays),
  // image_detail, visibility_tolerance_mm, max_shading_ratio, cavity_light, min_blur_motion_px.
  // back_face_cosine: triangles facing farther away than that from the camera in every frame's pose (the
  // back of the head) are never rendered.
  StillReanimationOptions still;
  // Revealed pixels are copied from frames at most this far away either way (frames, 0..60; 0: never,
  // always continuation). Section 4: 10.
  int background_window_frames = 10;
  // A pixel of another frame counts as background when that frame's tracked face, grown by this many
  // pixels, does not cover it (px, 0..8): the face's anti-aliased outline mixes face and background.
  int background_margin_px = 1;
  // Surface points that moved by more than a pixel and that the tracked frame did not show clearly (on or
  // beyond the tracked face's outline, at an inner silhouette, hidden) take the rendered colour (the
  // extracted texture lit: the paper's colour), not the frame's pixels, which belong to another surface
  // when the jaw moves by several pixels (the still version's rules assume small motions: false keeps
  // them).
  bool rendered_where_unseen = true;
  // Skip triangles facing away from the camera (the model's mesh is closed and oriented: they are never
  // seen); false renders them, for meshes that are not.
  bool cull_backfaces = true;
  // Skin within this distance (mm, >= 0; 0: none, eq. 5 exactly) of the mesh's open border (the neck's
  // cut) follows the new mouth less, down to not at all at the border: a model's mouth components move the
  // neck slightly, and its cut edge, drawn over the clothes, flickers (seen on the real clip: a speckled
  // box around the neck). mm-reanimate uses 60 mm.
  double neck_damping_mm = 0;
  void Check() const;
};

// What one rendered frame did (the last Render's).
struct VideoFrameReport {
  int frame = -1;               // the input frame
  bool passed_through = false;  // lost track or no face: the frame as it was
  int subframes = 0;            // renders of the new face (motion-blur sub-frames actually rendered)
  int revealed_px = 0;          // pixels the tracked face covered that need background (incl. the new edge)
  int from_neighbours_px = 0;   // of those, copied from another frame
  int continued_px = 0;         // of those, from background continuation (or left when it is off)
  cv::Rect region;              // the pixels the frame changed (tracked and new faces, 3 px more)
};

class VideoReanimator {
 public:
  // `track`: its person must belong to `model` (coefficient counts, texture size), its frames' sizes are
  // track.width x track.height. Throws OptionsError (one line) for a track of another model, a track
  // without frames or of no size, or invalid options. `model` and `track` must outlive the reanimator.
  VideoReanimator(const MorphableModel& model, const TrackFile& track,
                  const VideoReanimationOptions& options = VideoReanimationOptions());

  // The next frame of the video (index frames_added()): 8-bit BGR of the track's size (OptionsError for
  // another size or type, or a frame beyond the track's). Renders the tracked face once (its mask is the
  // frame's background test for its neighbours).
  void AddFrame(const cv::Mat& bgr8);
  // No more frames: the last ones can now be rendered without their later neighbours.
  void EndOfVideo() { ended_ = true; }
  int frames_added() const { return frames_added_; }
  bool ended() const { return ended_; }
  // True when frame `frame` can be rendered now: it is kept, and the window after it has been added (or
  // the video has ended).
  bool CanRender(int frame) const;

  // Frame `frame` with mouth configuration `gammas` (#K_expression each; several: motion-blur sub-frames,
  // averaged, skipping sub-frames that move the image by less than still.min_blur_motion_px, as
  // StillReanimator::RenderBlurred). OptionsError unless CanRender(frame) and the gammas are valid. Frames
  // before frame - window are dropped afterwards (rendering the same frame again, e.g. to hold the last
  // frame while the speech goes on, is allowed).
  void Render(int frame, const std::vector<Eigen::VectorXf>& gammas, cv::Mat* out_bgr8);

  // The tracked mouth of frame `frame` as a float vector (#K_expression), for re-rendering the original
  // speech (a check of tracking and rendering).
  Eigen::VectorXf TrackedGamma(int frame) const;
  // The tracked face's mask (CV_8U, 255 = face, full frame) of a kept frame (empty for a lost frame).
  cv::Mat TrackedFaceMask(int frame) const;
  // The new face's mask of the last Render (its first sub-frame; CV_8U, full frame, 255 = face, holes
  // inside the outline filled; empty after a pass-through).
  const cv::Mat& last_face_mask() const { return last_face_mask_; }
  const VideoFrameReport& last_report() const { return report_; }
  // The mesh every frame renders: the vertices and triangles that some frame's pose may show.
  int num_mesh_vertices() const { return static_cast<int>(mesh_vertex_ids_.size()); }
  int num_mesh_triangles() const { return static_cast<int>(mesh_triangles_.cols()); }

  // CPU time of the calling thread spent so far (seconds) per stage, and counts.
  struct Timings {
    double tracked_render_s = 0;  // the tracked face of each added frame (instance, render, mask)
    double render_s = 0;          // the new faces (instances, renders)
    double compose_s = 0;         // colour transfer, edges, motion blur's mean
    double background_s = 0;      // revealed pixels: neighbours and continuation
    int frames_added = 0;
    int frames_rendered = 0;
    int subframes = 0;
  };
  const Timings& timings() const { return timings_; }

 private:
  // A kept frame: the image, and the tracked face rendered over its bounding region.
  struct Kept {
    int frame = -1;
    bool lost = false;
    cv::Mat image;               // 8-bit BGR
    cv::Mat face_mask;           // CV_8U, full frame, 255 = tracked face (holes inside the outline filled)
    cv::Mat background_mask;     // CV_8U, full frame, 255 = NOT background here (face_mask grown by the margin)
    cv::Rect region;             // the tracked render's pixels in the frame
    RenderedImage render;        // the tracked configuration over `region`
    float nearest_depth_mm = 0;  // the face's nearest point
  };

  // The mesh that frames may show (the triangles facing the camera in some frame's pose, with a margin;
  // the mouth's inside), compacted: every render uses it.
  void SelectVisibleMesh(const Eigen::Matrix3Xf& neutral, const Eigen::Matrix3Xf& albedo);
  const Kept* Find(int frame) const;
  RenderParameters FrameParameters(int frame) const;
  void Vertices(const Eigen::VectorXf& gamma, Eigen::Matrix3Xf* vertices) const;  // the compact mesh's
  // Into subframe_vertices_; the neck's part of the mouth (mesh_rest_basis_) stays as tracked (`tracked`).
  void SubframeVertices(const std::vector<Eigen::VectorXf>& gammas, const Eigen::VectorXf& tracked);
  // The face's image bounding box under `params` (3 px more), clipped to the frame; empty when nothing
  // projects into it.
  cv::Rect ProjectedBox(const Eigen::Matrix3Xf& vertices, const RenderParameters& params) const;
  void RenderRegion(const Eigen::Matrix3Xf& vertices, const RenderParameters& params, const cv::Rect& region,
                    RenderedImage* out);
  // Render's steps: the checks; the new faces rendered over the region they and the tracked face cover
  // (returned); the transfer's view of the tracked face; one sub-frame's colour, mask, ramp and the pixels
  // that need background; the sub-frames over their backgrounds, averaged.
  void CheckRender(int frame, const std::vector<Eigen::VectorXf>& gammas) const;
  cv::Rect RenderNewFaces(const Kept& k, const RenderParameters& params, const std::vector<Eigen::VectorXf>& subframes);
  detail::OriginalView TrackedView(const Kept& k, const cv::Rect& region) const;
  void ComposeSubframe(const Kept& k, const cv::Rect& region, const detail::OriginalView& view, std::size_t s);
  void Blend(const cv::Rect& region, std::size_t count, cv::Mat* out_bgr8);
  std::vector<Eigen::VectorXf> ChooseSubframes(const std::vector<Eigen::VectorXf>& gammas, float pixels_per_mm) const;
  // The background at the pixels of `need` (CV_8U over `region`, 255 = needed) of kept frame `k`, written
  // into `background` (CV_32FC3 over region).
  void FillBackground(const Kept& k, const cv::Rect& region, const cv::Mat& need, cv::Mat* background);

  const MorphableModel& model_;
  const TrackFile& track_;
  VideoReanimationOptions options_;
  // The compact mesh (n of the model's N vertices).
  std::vector<int> mesh_vertex_ids_;  // compact vertex -> model vertex
  Eigen::Matrix3Xi mesh_triangles_;   // 3 by #T_kept, compact vertex ids
  std::vector<std::uint8_t> mesh_segments_;
  Eigen::VectorXf mesh_neutral_;  // #3n: mean + shape basis alpha, without gamma (eq. 5)
  RowMatrixXf mesh_basis_;        // #3n by #K_expression, damped towards the neck's cut (below)
  RowMatrixXf mesh_rest_basis_;   // the rest of the basis: the expression basis = mesh_basis_ + this
  Eigen::Matrix3Xf mesh_albedo_;  // 3 by #n: the extracted texture, else the model's colour
  double stripe_width_px_ = 0;
  // Sub-frame selection (as StillReanimator::RenderBlurred): the basis rows of the vertices of the
  // largest gains, followed exactly; the rest bounded by the largest gain among them.
  RowMatrixXf followed_rows_;
  float rest_vertex_gain_ = 0;

  std::deque<Kept> kept_;
  int frames_added_ = 0;
  bool ended_ = false;

  Renderer renderer_;
  std::vector<RenderedImage> renders_ = std::vector<RenderedImage>(1);
  Eigen::Matrix3Xf vertices_;
  std::vector<Eigen::Matrix3Xf> subframe_vertices_;
  Eigen::MatrixXf subframe_flat_;           // #3n by sub-frames: the basis times their gammas
  Eigen::VectorXf rest_flat_;               // #3n: the neutral plus the neck's tracked share
  std::vector<RenderedImage> render_pool_;  // dropped frames' tracked renders, for reuse
  cv::Mat image_f32_, background_f32_, sum_f32_, mask_, rasterized_, tracked_inner_, tracked_alpha_, need_any_,
      last_face_mask_;
  std::vector<cv::Mat> faces_, alphas_, needs_;  // per sub-frame
  VideoFrameReport report_;
  Timings timings_;
};

}  // namespace mm
