# Automatic feature points (the image points of eq. (7) when the user gives none): dlib's HOG face detector
# and its 68-point shape predictor (Debian libdlib-dev; the model file from libdlib-data). dlib is a private
# dependency: only landmark_detector.cc includes its headers.
find_package(dlib 19 REQUIRED CONFIG)
mm_add_library(mm_runtime_landmarks SOURCES landmark_detector.cc DEPS mm_formats mm_opencv)
target_link_libraries(mm_runtime_landmarks PRIVATE dlib::dlib)
