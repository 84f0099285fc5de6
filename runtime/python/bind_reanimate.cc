// Python bindings, part 3: reanimating a still (sections 3.2, 3.3, 4.2): new mouths with background
// continuation; speech from text (espeak-ng) and its visemes; mouth trajectories; WAV files and movies
// with sound. With these a script makes a fitted face say a sentence (examples/python/speak.py).
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "formats/error.h"
#include "formats/phonemes.h"
#include "formats/wav.h"
#include "runtime/python/arrays.h"
#include "runtime/python/bindings.h"
#include "runtime/reanimate/mouth_trajectory.h"
#include "runtime/reanimate/speech_animation.h"
#include "runtime/reanimate/still_reanimator.h"
#include "runtime/speech/text_to_speech.h"
#include "runtime/speech/visemes.h"
#include "runtime/video/movie_writer.h"

namespace mm::python {
namespace {

std::vector<Eigen::VectorXf> Gammas(const py::object& gammas) { return gammas.cast<std::vector<Eigen::VectorXf>>(); }

void BindStill(py::module_& m) {
  py::class_<StillReanimationOptions>(m, "StillReanimationOptions")
      .def(py::init<>())
      .def_readwrite("stripe_width_mm", &StillReanimationOptions::stripe_width_mm)
      .def_readwrite("continue_background", &StillReanimationOptions::continue_background)
      .def_readwrite("image_detail", &StillReanimationOptions::image_detail)
      .def_readwrite("cavity_light", &StillReanimationOptions::cavity_light)
      .def("check", &StillReanimationOptions::Check);

  py::class_<StillReanimator>(m, "StillReanimator",
                              "A fitted still with new mouths (eq. 5 with gamma replaced), composited in front of the "
                              "continued background (section 3.3). Keeps the model alive.")
      .def(py::init([](const MorphableModel& model, const FitFile& fit, const py::array& image,
                       const StillReanimationOptions& options) {
             return std::make_unique<StillReanimator>(model, fit, ImageFromNumpy(image, "image"), options);
           }),
           py::arg("model"), py::arg("fit"), py::arg("image"), py::arg("options") = StillReanimationOptions(),
           py::keep_alive<1, 2>(), "image: the fitted image, H x W x 3 uint8 r, g, b, of the fit's size")
      .def(
          "set_motion_range",
          [](StillReanimator& r, const py::object& gammas, double threshold_mm) {
            r.SetMotionRange(Gammas(gammas), threshold_mm);
          },
          py::arg("gammas"), py::arg("motion_threshold_mm") = 0.05,
          "restricts each frame's work to what mouths within these gammas (and their convex combinations) change")
      .def(
          "render_frame",
          [](StillReanimator& r, const Eigen::VectorXf& gamma) {
            cv::Mat out;
            {
              py::gil_scoped_release release;
              r.RenderFrame(gamma, &out);
            }
            return NumpyFromImage(out);
          },
          py::arg("gamma"), "one frame with mouth `gamma`: a new H x W x 3 uint8 r, g, b image")
      .def(
          "render_blurred",
          [](StillReanimator& r, const py::object& gammas) {
            const std::vector<Eigen::VectorXf> g = Gammas(gammas);
            cv::Mat out;
            {
              py::gil_scoped_release release;
              r.RenderBlurred(g, &out);
            }
            return NumpyFromImage(out);
          },
          py::arg("gammas"), "the mean of the frames of several mouths (motion blur of section 4.2)")
      .def_property_readonly("fitted_gamma", &StillReanimator::fitted_gamma)
      .def_property_readonly("stripe_width_px", &StillReanimator::stripe_width_px)
      .def_property_readonly("num_moving_vertices", &StillReanimator::num_moving_vertices)
      .def_property_readonly("continued_background",
                             [](const StillReanimator& r) { return NumpyFromImage(r.continued_background()); })
      .def_property_readonly("original_face_mask",
                             [](const StillReanimator& r) { return NumpyFromMask(r.original_face_mask()); })
      .def_property_readonly("last_face_mask",
                             [](const StillReanimator& r) { return NumpyFromMask(r.last_face_mask()); })
      .def(
          "vertices",
          [](const StillReanimator& r, const Eigen::VectorXf& gamma) {
            Eigen::Matrix3Xf v;
            r.Vertices(gamma, &v);
            Eigen::MatrixX3f rows = v.transpose();
            return rows;
          },
          py::arg("gamma"), "N x 3 vertex positions (mm, model frame) of the fitted person with mouth `gamma`");

  m.def("neutral_mouth", &NeutralMouth, py::arg("model"), "gamma of the model's closed, neutral mouth");
  m.def("expression_mouth", &ExpressionMouth, py::arg("model"), py::arg("label"), py::arg("amount") = 1.0,
        "gamma of a labelled example (a viseme such as 'aa', 'PP', or 'smile') blended from the neutral mouth");
}

void BindSpeech(py::module_& m) {
  py::class_<TimedPhoneme>(m, "Phoneme")
      .def(py::init([](double start_ms, double end_ms, const std::string& phoneme) {
             return TimedPhoneme{start_ms, end_ms, phoneme};
           }),
           py::arg("start_ms"), py::arg("end_ms"), py::arg("phoneme"))
      .def_readwrite("start_ms", &TimedPhoneme::start_ms)
      .def_readwrite("end_ms", &TimedPhoneme::end_ms)
      .def_readwrite("phoneme", &TimedPhoneme::phoneme)
      .def("__repr__", [](const TimedPhoneme& p) {
        return "Phoneme(" + std::to_string(p.start_ms) + ", " + std::to_string(p.end_ms) + ", '" + p.phoneme + "')";
      });
  m.def("read_phonemes", &ReadPhonemes, py::arg("path"), "a phoneme file (TSV or Praat TextGrid)");

  py::class_<Audio>(m, "Audio", "Mono audio: samples (float32, -1..1) and sample_rate_hz.")
      .def(py::init([](const Eigen::VectorXf& samples, int rate) {
             Audio a;
             a.sample_rate_hz = rate;
             a.samples.assign(samples.data(), samples.data() + samples.size());
             return a;
           }),
           py::arg("samples"), py::arg("sample_rate_hz"))
      .def_readonly("sample_rate_hz", &Audio::sample_rate_hz)
      .def_property_readonly("samples", VectorView(&Audio::samples, true), "float32 view")
      .def_property_readonly("duration_ms", &Audio::duration_ms);
  m.def("read_wav", &ReadWav, py::arg("path"));
  m.def("write_wav", &WriteWav, py::arg("audio"), py::arg("path"), "16-bit PCM WAV, atomically");

  py::class_<SynthesizedSpeech>(m, "Speech")
      .def_readonly("audio", &SynthesizedSpeech::audio)
      .def_readonly("phonemes", &SynthesizedSpeech::phonemes);
  m.def(
      "synthesize_text",
      [](const std::string& text, const std::string& voice, int rate_wpm, int pitch) {
        TextToSpeechOptions options;
        options.voice = voice;
        options.rate_wpm = rate_wpm;
        options.pitch = pitch;
        py::gil_scoped_release release;
        return SynthesizeText(text, options);
      },
      py::arg("text"), py::arg("voice") = "en-us", py::arg("rate_wpm") = 175, py::arg("pitch") = 50,
      "speaks `text` with espeak-ng: the audio and the phonemes with their times (section 4.2)");

  py::class_<TimedViseme>(m, "Viseme")
      .def_readonly("key_ms", &TimedViseme::key_ms)
      .def_readonly("start_ms", &TimedViseme::start_ms)
      .def_readonly("end_ms", &TimedViseme::end_ms)
      .def_readonly("label", &TimedViseme::label)
      .def("__repr__",
           [](const TimedViseme& v) { return "Viseme('" + v.label + "' at " + std::to_string(v.key_ms) + " ms)"; });
  m.def(
      "visemes",
      [](const std::vector<TimedPhoneme>& phonemes, double stop_lead_ms) {
        VisemeOptions options;
        options.stop_lead_ms = stop_lead_ms;
        return TimedVisemes(PhonemesToVisemes(phonemes, options));
      },
      py::arg("phonemes"), py::arg("stop_lead_ms") = 40.0,
      "the visemes of timed phonemes (espeak-ng, ARPAbet or IPA; 0 for aligners' plosives)");
}

void BindTrajectoryAndMovie(py::module_& m) {
  py::class_<MouthTrajectory>(m, "MouthTrajectory", "gamma over time between the mouth targets of a sentence")
      .def("at", py::overload_cast<double>(&MouthTrajectory::At, py::const_), py::arg("time_ms"))
      .def("mouths", &MouthTrajectory::Mouths, "every mouth of the trajectory is a convex combination of these")
      .def_property_readonly("begin_ms", &MouthTrajectory::begin_ms)
      .def_property_readonly("end_ms", &MouthTrajectory::end_ms);
  m.def(
      "speech_trajectory",
      [](const MorphableModel& model, const std::vector<TimedViseme>& visemes, const Eigen::VectorXf& rest_gamma,
         double duration_ms, const std::string& interpolation) {
        SpeechAnimationOptions options;
        options.trajectory.method = ParseMouthInterpolation(interpolation);
        options.Check();
        return MouthTrajectory(SpeechMouthTargets(model, visemes, rest_gamma, duration_ms, options),
                               options.trajectory);
      },
      py::arg("model"), py::arg("visemes"), py::arg("rest_gamma"), py::arg("duration_ms"),
      py::arg("interpolation") = "keyframes",
      "the mouth trajectory of a sentence: the rest pose, each viseme's example at its key, 'keyframes' or 'dominance' "
      "interpolation");
  m.def("frame_count", &FrameCount, py::arg("duration_ms"), py::arg("fps"));
  m.def("subframe_times_ms", &SubframeTimesMs, py::arg("frame"), py::arg("fps"), py::arg("supersampling"));

  py::class_<MovieWriter>(m, "MovieWriter",
                          "An MP4 (H.264, AAC) written through ffmpeg; nothing appears under `path` until finish().")
      .def(py::init([](const std::string& path, int width, int height, double fps) {
             MovieOptions options;
             options.fps = fps;
             return std::make_unique<MovieWriter>(path, width, height, options);
           }),
           py::arg("path"), py::arg("width"), py::arg("height"), py::arg("fps") = 25.0)
      .def(
          "add_frame", [](MovieWriter& w, const py::array& rgb) { w.AddFrame(ImageFromNumpy(rgb, "frame")); },
          py::arg("frame"), "appends an H x W x 3 uint8 r, g, b frame")
      .def("finish", &MovieWriter::Finish, py::arg("audio_wav_path") = "",
           "muxes the sound (a WAV file, '' for none) and renames the movie into place")
      .def_property_readonly("frames_added", &MovieWriter::frames_added);
}

}  // namespace

void BindReanimate(py::module_& m) {
  BindStill(m);
  BindSpeech(m);
  BindTrajectoryAndMovie(m);
}

}  // namespace mm::python
