// The iBUG 68-point markup (the 300-W layout that dlib's shape predictor and our .pts files use), 0-based
// ids: the groups of points and the left-right mirror map. "Right" and "left" are the person's: the
// person's right eye (ids 36..41) appears on the image's left in a frontal view.
#pragma once

#include <array>

namespace mm::ibug68 {

inline constexpr int kCount = 68;

// Half-open id ranges [first, last) of the groups.
inline constexpr int kJawFirst = 0, kJawLast = 17;                 // 0 = the person's right jaw end, 8 = chin
inline constexpr int kRightBrowFirst = 17, kRightBrowLast = 22;    // outer (17) to inner (21)
inline constexpr int kLeftBrowFirst = 22, kLeftBrowLast = 27;      // inner (22) to outer (26)
inline constexpr int kNoseBridgeFirst = 27, kNoseBridgeLast = 31;  // 30 = nose tip
inline constexpr int kNostrilsFirst = 31, kNostrilsLast = 36;      // 33 = below the tip
inline constexpr int kRightEyeFirst = 36, kRightEyeLast = 42;      // 36 outer corner, 39 inner corner
inline constexpr int kLeftEyeFirst = 42, kLeftEyeLast = 48;        // 42 inner corner, 45 outer corner
inline constexpr int kOuterLipsFirst = 48, kOuterLipsLast = 60;    // 48 and 54 mouth corners
inline constexpr int kInnerLipsFirst = 60, kInnerLipsLast = 68;    // 60 and 64 inner corners

inline constexpr int kNoseTip = 30;
inline constexpr int kChin = 8;

// kMirror[i]: the id that point i becomes when the face is mirrored left-right (an involution).
inline constexpr std::array<int, kCount> kMirror = {16, 15, 14, 13, 12, 11, 10, 9,  8,  7,  6,  5,
                                                    4,  3,  2,  1,  0,                               // jaw
                                                    26, 25, 24, 23, 22, 21, 20, 19, 18, 17,          // brows
                                                    27, 28, 29, 30,                                  // nose bridge
                                                    35, 34, 33, 32, 31,                              // nostrils
                                                    45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40,  // eyes
                                                    54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55,  // outer lips
                                                    64, 63, 62, 61, 60, 67, 66, 65};                 // inner lips

}  // namespace mm::ibug68
