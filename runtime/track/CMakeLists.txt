#Faces through videos(section 4) : the person from a few key frames, then every frame tracked(pose and
#mouth, E_I + E_P), lost frames re - initialised from automatic feature points.
mm_add_library(mm_runtime_track SOURCES frame_tracker.cc video_tracker.cc DEPS mm_runtime_fit mm_runtime_texture
                   mm_runtime_landmarks mm_runtime_video mm_runtime_model mm_formats mm_opencv)
