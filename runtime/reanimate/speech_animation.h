// From timed visemes to output frames (seed paper section 4.2): the mouth targets of a sentence (the
// model's viseme examples at the visemes' key times, the rest pose before, after and in pauses), the
// trajectory between them, and the frame clock with temporal supersampling for motion blur.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/speech/visemes.h"

namespace mm {

class MorphableModel;

// A viseme with its times (ms from the start of the audio): the target shape is reached at key_ms.
struct TimedViseme {
  double key_ms = 0;
  double start_ms = 0;
  double end_ms = 0;
  std::string label;  // one of the model's expression labels ("PP", "aa", ...); "sil" = the rest pose
};

// The speech stage's viseme keys (runtime/speech/visemes.h) with the visemes by name.
std::vector<TimedViseme> TimedVisemes(const std::vector<VisemeKey>& keys);

struct SpeechAnimationOptions {
  double fps = 25;        // output frames per second, 1..120
  int supersampling = 4;  // sub-frames per output frame, averaged (motion blur), 1..16
  // The rest pose before the first and after the last viseme and at "sil": the face as fitted (its own
  // expression: the Mona Lisa keeps her smile between words) or the model's closed neutral mouth.
  bool rest_is_fitted = true;
  // Time to go from the rest pose to the first viseme and back after the last (ms, > 0).
  double lead_in_ms = 120;
  // Lip closures (PP) are held this long from their key (ms, >= 0): the lips stay closed from the
  // closure to the burst (about 40 ms for espeak-ng's stops), so that at 25 fps a frame shows them shut.
  double closure_hold_ms = 40;
  MouthTrajectoryOptions trajectory;
  void Check() const;
};

// The mouth targets: the rest pose at 0 (or lead_in_ms before the first viseme, when later), each viseme's
// example at its key, the rest pose lead_in_ms after the last and at duration_ms. Throws OptionsError
// naming a label the model does not have.
std::vector<MouthTarget> SpeechMouthTargets(const MorphableModel& model, const std::vector<TimedViseme>& visemes,
                                            const Eigen::VectorXf& rest_gamma, double duration_ms,
                                            const SpeechAnimationOptions& options);

// Output frames for an utterance of `duration_ms`: ceil(duration * fps), at least 1.
int FrameCount(double duration_ms, double fps);
// The times (ms) of the sub-frames of frame `frame`: the centres of `supersampling` equal parts of the
// frame's interval [frame / fps, (frame + 1) / fps).
std::vector<double> SubframeTimesMs(int frame, double fps, int supersampling);
// The frame whose interval contains time_ms.
int FrameAt(double time_ms, double fps);

// How far apart the lips are: the smallest distance (mm) between an upper-lip and a lower-lip vertex
// within 4 mm of the mouth's midline (the model's "lips" and mouth-interior segments, split into upper
// and lower by the mouth-corner line, iBUG points 48 and 54, of the model's widest open example, where
// the two lips are apart). About 0 for closed lips (the mesh's spacing), the opening for an open mouth. Throws
// OptionsError for a model without lip segment or corners.
class LipGauge {
 public:
  explicit LipGauge(const MorphableModel& model);
  double GapMm(const Eigen::Matrix3Xf& vertices) const;  // vertices: 3 by #N, model frame
  int num_upper() const { return static_cast<int>(upper_.size()); }
  int num_lower() const { return static_cast<int>(lower_.size()); }

 private:
  std::vector<int> upper_, lower_;
};

}  // namespace mm
