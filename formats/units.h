// Constants and unit conversions shared by the builder and the runtime (one definition of pi).
#pragma once

namespace mm {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr float kPiF = 3.14159265358979323846f;

inline constexpr double DegreesToRadians(double degrees) { return degrees * kPi / 180.0; }
inline constexpr double RadiansToDegrees(double radians) { return radians * 180.0 / kPi; }

}  // namespace mm
