# The video stage: the reanimated frames and the speech audio written as one MP4 (H.264 + AAC, in sync)
# through the ffmpeg command line, videos read frame by frame (OpenCV's FFmpeg backend), media probed
# with ffprobe, contact sheets of chosen frames (docs/VIDEO.md).
mm_add_library(mm_runtime_video SOURCES subprocess.cc wav_info.cc movie_writer.cc video_reader.cc media_probe.cc
  frame_strip.cc
  DEPS mm_formats mm_opencv nlohmann_json::nlohmann_json Threads::Threads)
