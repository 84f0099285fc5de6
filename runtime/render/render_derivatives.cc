#include "runtime/render/render_derivatives.h"

#include <Eigen/Geometry>
#include <cmath>
#include <deque>
#include <sstream>

#include "formats/error.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"
#include "runtime/render/shading.h"

namespace mm {

namespace {

constexpr const char* kRenderParameterNames[kNumRenderParameters] = {"rotation_rad[0]",
                                                                     "rotation_rad[1]",
                                                                     "rotation_rad[2]",
                                                                     "translation_mm[0]",
                                                                     "translation_mm[1]",
                                                                     "translation_mm[2]",
                                                                     "focal_length_px",
                                                                     "principal_point_px[0]",
                                                                     "principal_point_px[1]",
                                                                     "ambient_rgb[0]",
                                                                     "ambient_rgb[1]",
                                                                     "ambient_rgb[2]",
                                                                     "directional_rgb[0]",
                                                                     "directional_rgb[1]",
                                                                     "directional_rgb[2]",
                                                                     "light_direction[0]",
                                                                     "light_direction[1]",
                                                                     "light_direction[2]",
                                                                     "specular",
                                                                     "shininess",
                                                                     "color_contrast",
                                                                     "gains[0]",
                                                                     "gains[1]",
                                                                     "gains[2]",
                                                                     "offsets[0]",
                                                                     "offsets[1]",
                                                                     "offsets[2]"};

// Position (model frame) of vertex v, and when `derivs`, its 3 rows of the shape and expression bases.
struct VertexRows {
  Eigen::Vector3d p;
  Matrix3Xd shape_rows, expression_rows;
};

VertexRows Rows(const MorphableModel& model, const Coefficients& c, int v, bool derivs) {
  VertexRows r;
  r.p = model.shape_mean().segment<3>(3 * v).cast<double>();
  const Matrix3Xd s = model.shape_basis().middleRows<3>(3 * v).cast<double>();
  const Matrix3Xd u = model.expression_basis().middleRows<3>(3 * v).cast<double>();
  if (c.shape.size() != 0) r.p += s * c.shape.cast<double>();
  if (c.expression.size() != 0 && model.num_expression() > 0) r.p += u * c.expression.cast<double>();
  if (derivs) {
    r.shape_rows = s;
    r.expression_rows = u;
  }
  return r;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return m;
}

// One vertex of the pixel's triangle, model frame: position, unit normal (sum of (p1-p0) x (p2-p0) over
// its triangles, normalised, exactly as ComputeVertexNormals) and their derivatives w.r.t. alpha, gamma.
struct VertexGeometry {
  Eigen::Vector3d p, n;
  Matrix3Xd dp_shape, dp_expression, dn_shape, dn_expression;
};

// Rows of the vertices around one pixel's triangle, each computed once per pixel.
class RowCache {
 public:
  RowCache(const MorphableModel& model, const Coefficients& c, bool derivs) : model_(model), c_(c), derivs_(derivs) {}
  const VertexRows& Get(int v) {
    for (const auto& [id, rows] : cache_) {
      if (id == v) return rows;
    }
    cache_.emplace_back(v, Rows(model_, c_, v, derivs_));
    return cache_.back().second;
  }

 private:
  const MorphableModel& model_;
  const Coefficients& c_;
  bool derivs_;
  std::deque<std::pair<int, VertexRows>> cache_;  // deque: references stay valid as it grows
};

VertexGeometry Geometry(const MorphableModel& model, RowCache* cache, int v, bool derivs) {
  VertexGeometry g;
  const VertexRows& self = cache->Get(v);
  g.p = self.p;
  const int ks = model.num_shape(), ke = model.num_expression();
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  Matrix3Xd dm_shape = Matrix3Xd::Zero(3, derivs ? ks : 0), dm_expression = Matrix3Xd::Zero(3, derivs ? ke : 0);
  const auto& offsets = model.vertex_triangle_offsets();
  for (int i = offsets[v]; i < offsets[v + 1]; ++i) {
    const int t = model.vertex_triangles()[i];
    const VertexRows& a = cache->Get(model.triangles()(0, t));
    const VertexRows& b = cache->Get(model.triangles()(1, t));
    const VertexRows& d = cache->Get(model.triangles()(2, t));
    const Eigen::Vector3d e1 = b.p - a.p, e2 = d.p - a.p;
    m += e1.cross(e2);
    if (derivs) {
      // d(e1 x e2) = de1 x e2 + e1 x de2 = -[e2]x de1 + [e1]x de2.
      const Eigen::Matrix3d s1 = Skew(e1), s2 = Skew(e2);
      dm_shape += s1 * (d.shape_rows - a.shape_rows) - s2 * (b.shape_rows - a.shape_rows);
      if (ke > 0)
        dm_expression += s1 * (d.expression_rows - a.expression_rows) - s2 * (b.expression_rows - a.expression_rows);
    }
  }
  const double len = m.norm();
  if (len > 0) {
    g.n = m / len;
  } else {
    g.n = Eigen::Vector3d(0, 0, 1);
  }
  if (derivs) {
    g.dp_shape = self.shape_rows;
    g.dp_expression = self.expression_rows;
    if (len > 0) {
      const Eigen::Matrix3d proj = (Eigen::Matrix3d::Identity() - g.n * g.n.transpose()) / len;
      g.dn_shape = proj * dm_shape;
      g.dn_expression = proj * dm_expression;
    } else {
      g.dn_shape = Matrix3Xd::Zero(3, ks);
      g.dn_expression = Matrix3Xd::Zero(3, ke);
    }
  }
  return g;
}

// Camera-frame position q and normal n of a vertex with derivatives w.r.t. the geometric parameters
// [alpha (#Ks) | gamma (#Ke) | pitch yaw roll | tx ty tz].
struct CameraVertex {
  Eigen::Vector3d q, n;
  Eigen::MatrixXd dq, dn;  // 3 by #Ks + #Ke + 6
};

CameraVertex ToCamera(const VertexGeometry& g, const Eigen::Matrix3d& r, const Eigen::Matrix3d* dr,
                      const Eigen::Vector3d& t, int ks, int ke, bool derivs) {
  CameraVertex cv;
  cv.q = r * g.p + t;
  cv.n = r * g.n;
  if (!derivs) return cv;
  const int cols = ks + ke + 6;
  cv.dq.setZero(3, cols);
  cv.dn.setZero(3, cols);
  cv.dq.leftCols(ks) = r * g.dp_shape;
  cv.dn.leftCols(ks) = r * g.dn_shape;
  if (ke > 0) {
    cv.dq.middleCols(ks, ke) = r * g.dp_expression;
    cv.dn.middleCols(ks, ke) = r * g.dn_expression;
  }
  for (int i = 0; i < 3; ++i) {
    cv.dq.col(ks + ke + i) = dr[i] * g.p;
    cv.dn.col(ks + ke + i) = dr[i] * g.n;
  }
  cv.dq.rightCols(3) = Eigen::Matrix3d::Identity();
  return cv;
}

// d(u, v, w) / dq of runtime/render/camera.h.
Eigen::Matrix3d ProjectionJacobian(const Eigen::Vector3d& q, double f) {
  const double w = -q.z();
  Eigen::Matrix3d j;
  j << f / w, 0, f * q.x() / (w * w), 0, -f / w, -f * q.y() / (w * w), 0, 0, -1;
  return j;
}

void CheckTriangle(const MorphableModel& model, int triangle_id) {
  if (triangle_id < 0 || triangle_id >= model.num_triangles()) {
    throw OptionsError("triangle_id: is " + std::to_string(triangle_id) + "; must be in 0.." +
                       std::to_string(model.num_triangles() - 1));
  }
}

}  // namespace

ShadedVertexJacobian ShadeVertexDerivatives(const Eigen::Vector3d& a, const Eigen::Vector3d& n,
                                            const Eigen::Vector3d& q, const RenderParameters& p,
                                            const ShadingParameters<double>& s, bool derivs) {
  ShadedVertexJacobian out;
  const Eigen::Vector3d light = IlluminateVertex<double>(a, n, q, s);
  out.color = TransformColor<double>(light, s);
  if (!derivs) return out;

  const Eigen::Vector3d& l = s.light;
  const double d = n.dot(l);
  const double qn = q.norm();
  const Eigen::Vector3d v = -q / qn;
  const Eigen::Vector3d r = 2 * d * n - l;
  const double sv = r.dot(v);
  const bool lit = d > 0;
  const bool specular_on = lit && sv > 0;
  const double power = specular_on ? std::pow(sv, s.shininess) : 0.0;
  // d spec / d sv
  const double dspec_dsv = specular_on ? s.specular * s.shininess * std::pow(sv, s.shininess - 1) : 0.0;
  const double spec = s.specular * power;
  const double diffuse = lit ? d : 0.0;
  const Eigen::Vector3d& dir = s.directional;

  // Jacobians of the light L before the colour transform.
  Eigen::Matrix3d dl_dn = Eigen::Matrix3d::Zero(), dl_dq = Eigen::Matrix3d::Zero(), dl_dlunit = Eigen::Matrix3d::Zero();
  const Eigen::RowVector3d dsv_dn = 2 * n.dot(v) * l.transpose() + 2 * d * v.transpose();
  const Eigen::RowVector3d dsv_dl = 2 * n.dot(v) * n.transpose() - v.transpose();
  const Eigen::RowVector3d dsv_dq = -r.transpose() * (Eigen::Matrix3d::Identity() - v * v.transpose()) / qn;
  for (int c = 0; c < 3; ++c) {
    if (lit) {
      dl_dn.row(c) += dir[c] * a[c] * l.transpose();
      dl_dlunit.row(c) += dir[c] * a[c] * n.transpose();
    }
    dl_dn.row(c) += dir[c] * dspec_dsv * dsv_dn;
    dl_dlunit.row(c) += dir[c] * dspec_dsv * dsv_dl;
    dl_dq.row(c) += dir[c] * dspec_dsv * dsv_dq;
  }
  const double raw_len = p.light_direction.norm();
  const Eigen::Matrix3d dlunit_draw = (Eigen::Matrix3d::Identity() - l * l.transpose()) / raw_len;

  // Colour transform: I = G (y 1 + c (L - y 1)) + o, y = w . L.
  const Eigen::RowVector3d w(kLuminanceWeights[0], kLuminanceWeights[1], kLuminanceWeights[2]);
  const Eigen::Matrix3d transform = s.gains.asDiagonal() * (s.contrast * Eigen::Matrix3d::Identity() +
                                                            (1 - s.contrast) * Eigen::Vector3d::Ones() * w);
  out.d_normal = transform * dl_dn;
  out.d_point = transform * dl_dq;
  out.d_albedo = transform * (s.ambient + dir * diffuse).asDiagonal();

  Eigen::Matrix<double, 3, 10> dl_dparams = Eigen::Matrix<double, 3, 10>::Zero();  // amb3 dir3 L3 ks
  double dl_dshininess[3];
  for (int c = 0; c < 3; ++c) {
    dl_dparams(c, c) = a[c];
    dl_dparams(c, 3 + c) = a[c] * diffuse + spec;
    dl_dparams(c, 9) = dir[c] * power;
    dl_dshininess[c] = specular_on ? dir[c] * spec * std::log(sv) : 0.0;
  }
  dl_dparams.middleCols<3>(6) = dl_dlunit * dlunit_draw;
  out.d_light.setZero();
  out.d_light.leftCols<10>() = transform * dl_dparams;
  out.d_light.col(10) = transform * Eigen::Vector3d(dl_dshininess[0], dl_dshininess[1], dl_dshininess[2]);
  const double y = w * light;
  for (int c = 0; c < 3; ++c) {
    out.d_light(c, 11) = s.gains[c] * (light[c] - y);          // contrast
    out.d_light(c, 12 + c) = y + s.contrast * (light[c] - y);  // gain_c
    out.d_light(c, 15 + c) = 1.0;                              // offset_c
  }
  return out;
}

const char* RenderParameterName(int index) {
  return index >= 0 && index < kNumRenderParameters ? kRenderParameterNames[index] : "(unknown)";
}

Eigen::VectorXd PackRenderParameters(const RenderParameters& p) {
  Eigen::VectorXd rho(kNumRenderParameters);
  rho << p.rotation_rad, p.translation_mm, p.focal_length_px, p.principal_point_px, p.ambient_rgb, p.directional_rgb,
      p.light_direction, p.specular, p.shininess, p.color_contrast, p.gains, p.offsets;
  return rho;
}

RenderParameters UnpackRenderParameters(const Eigen::VectorXd& rho) {
  if (rho.size() != kNumRenderParameters) {
    throw OptionsError("rendering parameter vector: has " + std::to_string(rho.size()) + " values; must have " +
                       std::to_string(kNumRenderParameters));
  }
  RenderParameters p;
  p.rotation_rad = rho.segment<3>(kPitch);
  p.translation_mm = rho.segment<3>(kTranslationX);
  p.focal_length_px = rho[kFocalLength];
  p.principal_point_px = rho.segment<2>(kPrincipalPointX);
  p.ambient_rgb = rho.segment<3>(kAmbientR);
  p.directional_rgb = rho.segment<3>(kDirectionalR);
  p.light_direction = rho.segment<3>(kLightX);
  p.specular = rho[kSpecular];
  p.shininess = rho[kShininess];
  p.color_contrast = rho[kContrast];
  p.gains = rho.segment<3>(kGainR);
  p.offsets = rho.segment<3>(kOffsetR);
  return p;
}

PixelColorJacobian PixelColorDerivatives(const MorphableModel& model, const Coefficients& coefficients,
                                         const RenderParameters& params, int width, int height, double x, double y,
                                         int triangle_id, bool with_derivatives) {
  model.CheckCoefficients(coefficients);
  CheckRenderParameters(params);
  CheckTriangle(model, triangle_id);
  const bool derivs = with_derivatives;
  const int ks = model.num_shape(), kc = model.num_color(), ke = model.num_expression();
  const int geom = ks + ke + 6;
  Eigen::Matrix3d dr[3];
  const Eigen::Matrix3d r = RotationFromAngles<double>(params.rotation_rad, dr);
  const ShadingParameters<double> shading = ShadingParameters<double>::From(params);
  const Eigen::Vector2d center = ImageCenter(params, width, height);
  const double f = params.focal_length_px;

  RowCache cache(model, coefficients, derivs);
  Eigen::Vector3d uvw[3];
  Eigen::Matrix3d colors;  // column k: colour of vertex k
  ShadedVertexJacobian shaded[3];
  CameraVertex cam[3];
  Matrix3Xd color_rows[3];
  for (int k = 0; k < 3; ++k) {
    const int v = model.triangles()(k, triangle_id);
    const VertexGeometry g = Geometry(model, &cache, v, derivs);
    cam[k] = ToCamera(g, r, dr, params.translation_mm, ks, ke, derivs);
    if (!(-cam[k].q.z() > 1e-9)) {
      throw OptionsError("triangle " + std::to_string(triangle_id) + ": vertex " + std::to_string(v) +
                         " is not in front of the camera");
    }
    uvw[k] = ProjectToImage<double>(cam[k].q, f, center.x(), center.y());
    Eigen::Vector3d albedo = model.color_mean().segment<3>(3 * v).cast<double>();
    color_rows[k] = model.color_basis().middleRows<3>(3 * v).cast<double>();
    if (coefficients.color.size() != 0) albedo += color_rows[k] * coefficients.color.cast<double>();
    shaded[k] = ShadeVertexDerivatives(albedo, cam[k].n, cam[k].q, params, shading, derivs);
    colors.col(k) = shaded[k].color;
  }

  // Screen-space weights A_i (twice the sub-triangle areas opposite vertex i), as the renderer computes them.
  const Eigen::Vector2d pix(x, y);
  Eigen::Vector2d rel[3];
  for (int k = 0; k < 3; ++k) rel[k] = uvw[k].head<2>() - pix;
  auto cross2 = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); };
  const Eigen::Vector3d area(cross2(rel[1], rel[2]), cross2(rel[2], rel[0]), cross2(rel[0], rel[1]));
  Eigen::Vector3d h;
  for (int k = 0; k < 3; ++k) h[k] = area[k] / uvw[k].z();
  const double h_sum = h.sum();
  if (!(std::abs(h_sum) > 0) || !std::isfinite(h_sum)) {
    throw OptionsError("triangle " + std::to_string(triangle_id) + ": degenerate in the image");
  }
  const Eigen::Vector3d b = h / h_sum;

  PixelColorJacobian out;
  out.color = colors * b;
  if (!derivs) return out;

  // d b / d z, z = (u0 v0 w0 u1 v1 w1 u2 v2 w2).
  Eigen::Matrix<double, 3, 9> darea = Eigen::Matrix<double, 3, 9>::Zero();
  auto put = [&](int row, int a_vertex, int b_vertex) {
    const Eigen::Vector2d& a = rel[a_vertex];
    const Eigen::Vector2d& c = rel[b_vertex];
    // d cross2(a, c) / da = (c.y, -c.x); / dc = (-a.y, a.x).
    darea(row, 3 * a_vertex) += c.y();
    darea(row, 3 * a_vertex + 1) += -c.x();
    darea(row, 3 * b_vertex) += -a.y();
    darea(row, 3 * b_vertex + 1) += a.x();
  };
  put(0, 1, 2);
  put(1, 2, 0);
  put(2, 0, 1);
  Eigen::Matrix<double, 3, 9> dh;
  for (int k = 0; k < 3; ++k) {
    dh.row(k) = darea.row(k) / uvw[k].z();
    dh(k, 3 * k + 2) += -area[k] / (uvw[k].z() * uvw[k].z());
  }
  const Eigen::Matrix<double, 3, 9> db = (dh - b * dh.colwise().sum()) / h_sum;

  // z's Jacobians w.r.t. the geometric parameters and (f, pp_x, pp_y).
  Eigen::MatrixXd dz_geom(9, geom);
  Eigen::Matrix<double, 9, 3> dz_camera = Eigen::Matrix<double, 9, 3>::Zero();
  for (int k = 0; k < 3; ++k) {
    dz_geom.middleRows<3>(3 * k) = ProjectionJacobian(cam[k].q, f) * cam[k].dq;
    const double w = uvw[k].z();
    dz_camera(3 * k, 0) = cam[k].q.x() / w;
    dz_camera(3 * k + 1, 0) = -cam[k].q.y() / w;
    dz_camera(3 * k, 1) = 1;
    dz_camera(3 * k + 1, 2) = 1;
  }
  const Eigen::Matrix<double, 3, 9> color_db = colors * db;
  Eigen::MatrixXd dc_geom = color_db * dz_geom;
  Eigen::Matrix<double, 3, 18> dc_light = Eigen::Matrix<double, 3, 18>::Zero();
  out.d_color.setZero(3, kc);
  for (int k = 0; k < 3; ++k) {
    dc_geom += b[k] * (shaded[k].d_normal * cam[k].dn + shaded[k].d_point * cam[k].dq);
    dc_light += b[k] * shaded[k].d_light;
    if (kc > 0) out.d_color += b[k] * shaded[k].d_albedo * color_rows[k];
  }
  out.d_shape = dc_geom.leftCols(ks);
  out.d_expression = dc_geom.middleCols(ks, ke);
  out.d_render.setZero(3, kNumRenderParameters);
  out.d_render.leftCols<6>() = dc_geom.rightCols(6);
  out.d_render.middleCols<3>(kFocalLength) = color_db * dz_camera;
  out.d_render.middleCols<18>(kAmbientR) = dc_light;
  return out;
}

VertexImageJacobian VertexImageDerivatives(const MorphableModel& model, const Coefficients& coefficients,
                                           const RenderParameters& params, int width, int height, int vertex_id,
                                           bool with_derivatives) {
  model.CheckCoefficients(coefficients);
  CheckRenderParameters(params);
  if (vertex_id < 0 || vertex_id >= model.num_vertices()) {
    throw OptionsError("vertex_id: is " + std::to_string(vertex_id) + "; must be in 0.." +
                       std::to_string(model.num_vertices() - 1));
  }
  Eigen::Matrix3d dr[3];
  const Eigen::Matrix3d r = RotationFromAngles<double>(params.rotation_rad, dr);
  const Eigen::Vector2d center = ImageCenter(params, width, height);
  const double f = params.focal_length_px;
  const VertexRows rows = Rows(model, coefficients, vertex_id, with_derivatives);
  const Eigen::Vector3d q = r * rows.p + params.translation_mm;
  if (!(-q.z() > 1e-9)) {
    throw OptionsError("vertex " + std::to_string(vertex_id) + ": is not in front of the camera");
  }
  const Eigen::Vector3d uvw = ProjectToImage<double>(q, f, center.x(), center.y());
  VertexImageJacobian out;
  out.image_px = uvw.head<2>();
  out.depth_mm = uvw.z();
  if (!with_derivatives) return out;
  const Eigen::Matrix<double, 2, 3> j = ProjectionJacobian(q, f).topRows<2>();
  out.d_shape = j * r * rows.shape_rows;
  out.d_expression = j * r * rows.expression_rows;
  out.d_render.setZero(2, kNumRenderParameters);
  for (int i = 0; i < 3; ++i) out.d_render.col(kPitch + i) = j * (dr[i] * rows.p);
  out.d_render.middleCols<3>(kTranslationX) = j;
  out.d_render.col(kFocalLength) << q.x() / uvw.z(), -q.y() / uvw.z();
  out.d_render(0, kPrincipalPointX) = 1;
  out.d_render(1, kPrincipalPointY) = 1;
  return out;
}

}  // namespace mm
