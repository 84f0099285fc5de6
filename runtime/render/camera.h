// The camera of the imaging model (seed paper section 3.1: "three angles for pose, 3D position, focal
// length of the camera"), shared by the renderer (float) and the derivative code (double).
//
// Frames: a model point p (mm) goes to the camera frame as q = R p + t with R = Rz(roll) Ry(yaw) Rx(pitch)
// (RenderParameters::rotation_rad = (pitch, yaw, roll)) and t = translation_mm. The camera sits at the
// origin looking down -z (OpenGL convention), x right, y up; depth w = -q_z (mm, > 0 in front).
// Image coordinates (pixels, x right, y down, pixel centres at integers, image centre at
// ((W-1)/2, (H-1)/2)):
//   u = (W-1)/2 + pp_x + f q_x / w,     v = (H-1)/2 + pp_y - f q_y / w.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "formats/fit_file.h"

namespace mm {

template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Mat3 = Eigen::Matrix<T, 3, 3>;

// R = Rz(roll) Ry(yaw) Rx(pitch) for angles = (pitch, yaw, roll) in radians. When `d_angles` is given it
// receives dR/dpitch, dR/dyaw, dR/droll.
template <typename T>
Mat3<T> RotationFromAngles(const Vec3<T>& angles, Mat3<T>* d_angles = nullptr) {
  using std::cos;
  using std::sin;
  const T ca = cos(angles[0]), sa = sin(angles[0]);
  const T cb = cos(angles[1]), sb = sin(angles[1]);
  const T cc = cos(angles[2]), sc = sin(angles[2]);
  Mat3<T> rx, ry, rz;
  rx << T(1), T(0), T(0), T(0), ca, -sa, T(0), sa, ca;
  ry << cb, T(0), sb, T(0), T(1), T(0), -sb, T(0), cb;
  rz << cc, -sc, T(0), sc, cc, T(0), T(0), T(0), T(1);
  if (d_angles != nullptr) {
    Mat3<T> drx, dry, drz;
    drx << T(0), T(0), T(0), T(0), -sa, -ca, T(0), ca, -sa;
    dry << -sb, T(0), cb, T(0), T(0), T(0), -cb, T(0), -sb;
    drz << -sc, -cc, T(0), cc, -sc, T(0), T(0), T(0), T(0);
    d_angles[0] = rz * ry * drx;
    d_angles[1] = rz * dry * rx;
    d_angles[2] = drz * ry * rx;
  }
  return rz * ry * rx;
}

// The projection above for one camera-frame point; returns (u, v, w). w <= 0 (behind the camera) gives
// meaningless u, v: callers test w first.
template <typename T>
Vec3<T> ProjectToImage(const Vec3<T>& q, T focal_px, T center_x, T center_y) {
  const T w = -q[2];
  return Vec3<T>(center_x + focal_px * q[0] / w, center_y - focal_px * q[1] / w, w);
}

// ((W-1)/2 + pp_x, (H-1)/2 + pp_y).
inline Eigen::Vector2d ImageCenter(const RenderParameters& p, int width, int height) {
  return Eigen::Vector2d(0.5 * (width - 1) + p.principal_point_px.x(), 0.5 * (height - 1) + p.principal_point_px.y());
}

}  // namespace mm
