# mm_track_truth: a synthetic video with known truth and the error measures of the tracker's tests and
# benchmark (issue 16, seed paper section 4): a random model instance turning, moving and speaking over a
# photograph, with noise, black frames and a cut; the frame truth as JSON next to the MP4.
mm_add_library(mm_track_truth
  SOURCES synthetic_clip.cc track_errors.cc
  DEPS mm_runtime mm_opencv nlohmann_json::nlohmann_json)
