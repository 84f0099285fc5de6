# Reanimation (sections 3.2, 3.3, 4.2): mouth trajectories from timed visemes (keyframes, dominance
# coarticulation), still images reanimated with a new mouth over the continued background, and videos
# reanimated frame by frame over their tracked faces (section 4).
mm_add_library(mm_runtime_reanimate SOURCES mouth_trajectory.cc speech_animation.cc still_reanimator.cc video_reanimator.cc
  DEPS mm_runtime_speech mm_runtime_composite mm_runtime_render mm_runtime_model mm_formats mm_opencv)
