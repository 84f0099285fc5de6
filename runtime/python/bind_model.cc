// Python bindings, part 1: models (ours and Basel files), coefficients and instances of eq. (5), the
// renderer of section 3.1 with its buffers, images, coefficient files and fit files.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <opencv2/imgproc.hpp>

#include "formats/error.h"
#include "formats/fit_file.h"
#include "runtime/model/instance_io.h"
#include "runtime/model/morphable_model.h"
#include "runtime/python/arrays.h"
#include "runtime/python/bindings.h"
#include "runtime/render/rasterizer.h"

namespace mm::python {
namespace {

py::ssize_t Size(Eigen::Index n) { return static_cast<py::ssize_t>(n); }

// A float32 vector from None (empty) or anything NumPy converts to a 1-D float array.
Eigen::VectorXf VectorOrEmpty(const py::object& value) {
  if (value.is_none()) return Eigen::VectorXf();
  return value.cast<Eigen::VectorXf>();
}

// An N x 3 float32 array as the 3 by N Eigen matrix the renderer takes (a copy).
Eigen::Matrix3Xf Points(const py::array& array, const std::string& what) {
  if (array.ndim() != 2 || array.shape(1) != 3) {
    throw OptionsError(what + ": expected an N x 3 array, found " + std::to_string(array.ndim()) + " dimension(s)");
  }
  const auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(array);
  return Eigen::Map<const Eigen::Matrix3Xf>(a.data(), 3, Size(a.shape(0)));
}

Eigen::Matrix3Xi Triangles(const py::array& array) {
  if (array.ndim() != 2 || array.shape(1) != 3) throw OptionsError("triangles: expected a T x 3 integer array");
  const auto a = py::array_t<int, py::array::c_style | py::array::forcecast>::ensure(array);
  return Eigen::Map<const Eigen::Matrix3Xi>(a.data(), 3, Size(a.shape(0)));
}

// A property getter: an H x W (x channels) view of one of the renderer's per-pixel buffers.
template <typename T>
auto PixelBuffer(std::vector<T> RenderedImage::*buffer, int channels) {
  return [buffer, channels](py::object self) {
    auto& r = self.cast<RenderedImage&>();
    std::vector<py::ssize_t> shape{r.height, r.width};
    if (channels > 1) shape.push_back(channels);
    return View(self, (r.*buffer).data(), shape, true);
  };
}

// A property getter: a read-only view of a model array returned by `get` (a vector as N x `row` when
// row > 1, a row-major basis as rows x columns).
template <typename Getter>
auto ModelArray(Getter get, int row) {
  return [get, row](py::object self) {
    const auto& x = (self.cast<const MorphableModel&>().*get)();
    using X = std::decay_t<decltype(x)>;
    if constexpr (X::ColsAtCompileTime == 1) {
      if (row > 1) return View(self, x.data(), {Size(x.size() / row), row}, false);
      return View(self, x.data(), {Size(x.size())}, false);
    } else {
      static_cast<void>(row);  // a basis is rows x columns as stored
      return View(self, x.data(), {Size(x.rows()), Size(x.cols())}, false);
    }
  };
}

Coefficients MakeCoefficients(const py::object& shape, const py::object& color, const py::object& expression) {
  Coefficients c;
  c.shape = VectorOrEmpty(shape);
  c.color = VectorOrEmpty(color);
  c.expression = VectorOrEmpty(expression);
  return c;
}

void BindInstances(py::module_& m) {
  py::class_<Coefficients>(m, "Coefficients",
                           "alpha (shape), beta (color) and gamma (expression) of eq. (5), float32 vectors; an empty "
                           "vector means all zeros. Coefficients are unscaled: coefficient i has prior standard "
                           "deviation model.*_stddev[i].")
      .def(py::init(&MakeCoefficients), py::arg("shape") = py::none(), py::arg("color") = py::none(),
           py::arg("expression") = py::none())
      .def_readwrite("shape", &Coefficients::shape)
      .def_readwrite("color", &Coefficients::color)
      .def_readwrite("expression", &Coefficients::expression)
      .def("__repr__", [](const Coefficients& c) {
        return "Coefficients(shape: " + std::to_string(c.shape.size()) + ", color: " + std::to_string(c.color.size()) +
               ", expression: " + std::to_string(c.expression.size()) + ")";
      });

  py::class_<Instance>(m, "Instance",
                       "A face of eq. (5): vertices (N x 3, mm, model frame) and albedo (N x 3, r, g, b).")
      .def(py::init([](const py::array& vertices, const py::array& albedo) {
             Instance i{Points(vertices, "vertices"), Points(albedo, "albedo")};
             if (i.vertices.cols() != i.albedo.cols()) throw OptionsError("albedo: expected as many rows as vertices");
             return i;
           }),
           py::arg("vertices"), py::arg("albedo"), "From N x 3 arrays (copied).")
      .def_property_readonly("vertices", ColumnsView(&Instance::vertices, true),
                             "N x 3 float32 view (mm, model frame), writeable")
      .def_property_readonly("albedo", ColumnsView(&Instance::albedo, true),
                             "N x 3 float32 view (r, g, b reflectance, nominally 0..1), writeable")
      .def("__repr__",
           [](const Instance& i) { return "Instance(" + std::to_string(i.vertices.cols()) + " vertices)"; });
}

void BindModelClass(py::module_& m) {
  py::class_<MorphableModel>(m, "Model",
                             "The Morphable Model of eq. (5), loaded from our model files or Basel Face Model files. "
                             "Array properties are read-only views of the model's own memory.")
      .def(py::init([](const std::string& path) { return MorphableModel::Load(path); }), py::arg("path"))
      .def_static("load", &MorphableModel::Load, py::arg("path"))
      .def_property_readonly("num_vertices", &MorphableModel::num_vertices)
      .def_property_readonly("num_triangles", &MorphableModel::num_triangles)
      .def_property_readonly("num_shape", &MorphableModel::num_shape)
      .def_property_readonly("num_color", &MorphableModel::num_color)
      .def_property_readonly("num_expression", &MorphableModel::num_expression)
      .def_property_readonly(
          "triangles",
          [](py::object self) {
            const auto& t = self.cast<const MorphableModel&>().triangles();
            return View(self, t.data(), {Size(t.cols()), 3}, false);
          },
          "T x 3 int32 vertex ids, counter-clockwise seen from outside")
      .def_property_readonly("mean_vertices", ModelArray(&MorphableModel::shape_mean, 3),
                             "N x 3 float32: the mean shape (mm, model frame, including the expression mean)")
      .def_property_readonly("mean_albedo", ModelArray(&MorphableModel::color_mean, 3), "N x 3 float32")
      .def_property_readonly("shape_basis", ModelArray(&MorphableModel::shape_basis, 1),
                             "3N x K_shape float32, orthonormal columns (rows x0, y0, z0, x1, ...)")
      .def_property_readonly("color_basis", ModelArray(&MorphableModel::color_basis, 1), "3N x K_color float32")
      .def_property_readonly("expression_basis", ModelArray(&MorphableModel::expression_basis, 1),
                             "3N x K_expression float32")
      .def_property_readonly("shape_stddev", ModelArray(&MorphableModel::shape_stddev, 1), "K_shape float32")
      .def_property_readonly("color_stddev", ModelArray(&MorphableModel::color_stddev, 1), "K_color float32")
      .def_property_readonly("expression_stddev", ModelArray(&MorphableModel::expression_stddev, 1),
                             "K_expression float32")
      .def_property_readonly(
          "vertex_segments",
          [](py::object self) {
            const auto& s = self.cast<const MorphableModel&>().vertex_segments();
            return View(self, s.data(), {static_cast<py::ssize_t>(s.size())}, false);
          },
          "N uint8: 0 skin, 1 lips, 2 mouth interior, 3 upper teeth, 4 lower teeth, 5 eyes")
      .def_property_readonly("ibug68_vertices", &MorphableModel::ibug68_vertices,
                             "the model vertex of each iBUG-68 feature point, -1 where unknown (a list: a copy)")
      .def_property_readonly(
          "landmarks",
          [](const MorphableModel& model) {
            py::dict out;
            for (const ModelLandmark& l : model.landmarks()) out[py::str(l.id)] = py::cast(l.coordinates);
            return out;
          },
          "the model's named landmarks: {id: (x, y, z) mm} (a copy)")
      .def_property_readonly("expression_labels", &MorphableModel::ExpressionLabels,
                             "labels of the expression examples (visemes, 'closed', 'smile', ...)")
      .def("expression_coefficients", &MorphableModel::ExpressionCoefficients, py::arg("label"),
           "gamma of a labelled example (a copy)")
      .def(
          "instance",
          [](const MorphableModel& model, const py::object& coefficients, const py::object& shape,
             const py::object& color, const py::object& expression) {
            const Coefficients c =
                coefficients.is_none() ? MakeCoefficients(shape, color, expression) : coefficients.cast<Coefficients>();
            return model.ComputeInstance(c);
          },
          py::arg("coefficients") = py::none(), py::kw_only(), py::arg("shape") = py::none(),
          py::arg("color") = py::none(), py::arg("expression") = py::none(),
          "eq. (5): an Instance from Coefficients or from shape=, color=, expression= arrays (new buffers)")
      .def("random_coefficients", &MorphableModel::RandomCoefficients, py::arg("seed"), py::arg("scale") = 1.0f,
           py::arg("with_expression") = true,
           "coefficients drawn from the prior N(0, (scale sigma_i)^2), the same for a seed on every platform")
      .def("neutral", &MorphableModel::Neutral, py::arg("coefficients"), "the coefficients with gamma = 0")
      .def("with_expression",
           py::overload_cast<const Coefficients&, const std::string&>(&MorphableModel::WithExpression, py::const_),
           py::arg("coefficients"), py::arg("label"))
      .def("__repr__", [](const MorphableModel& model) {
        return "Model(" + std::to_string(model.num_vertices()) + " vertices, " + std::to_string(model.num_shape()) +
               " shape, " + std::to_string(model.num_color()) + " color, " + std::to_string(model.num_expression()) +
               " expression components)";
      });
}

void BindCamera(py::module_& m) {
  py::class_<RenderParameters>(m, "RenderParameters",
                               "The imaging model of section 3.1: pose (rotation_rad = pitch, yaw, roll; "
                               "translation_mm, camera looking down -z), focal length and principal point (px), "
                               "ambient and directional light, Phong specular, colour contrast, gains, offsets.")
      .def(py::init<>())
      .def_readwrite("rotation_rad", &RenderParameters::rotation_rad)
      .def_readwrite("translation_mm", &RenderParameters::translation_mm)
      .def_readwrite("focal_length_px", &RenderParameters::focal_length_px)
      .def_readwrite("principal_point_px", &RenderParameters::principal_point_px)
      .def_readwrite("ambient_rgb", &RenderParameters::ambient_rgb)
      .def_readwrite("directional_rgb", &RenderParameters::directional_rgb)
      .def_readwrite("light_direction", &RenderParameters::light_direction)
      .def_readwrite("specular", &RenderParameters::specular)
      .def_readwrite("shininess", &RenderParameters::shininess)
      .def_readwrite("color_contrast", &RenderParameters::color_contrast)
      .def_readwrite("gains", &RenderParameters::gains)
      .def_readwrite("offsets", &RenderParameters::offsets)
      .def("check", &CheckRenderParameters, "raises OptionsError when the camera cannot be rendered")
      .def("__repr__", [](const RenderParameters& p) {
        return "RenderParameters(rotation_rad=(" + std::to_string(p.rotation_rad.x()) + ", " +
               std::to_string(p.rotation_rad.y()) + ", " + std::to_string(p.rotation_rad.z()) + "), translation_mm=(" +
               std::to_string(p.translation_mm.x()) + ", " + std::to_string(p.translation_mm.y()) + ", " +
               std::to_string(p.translation_mm.z()) + "), focal_length_px=" + std::to_string(p.focal_length_px) + ")";
      });

  py::class_<RenderOptions>(m, "RenderOptions")
      .def(py::init([](int width, int height, int antialias) {
             RenderOptions o;
             o.width = width;
             o.height = height;
             o.antialias = antialias;
             return o;
           }),
           py::arg("width") = 640, py::arg("height") = 480, py::arg("antialias") = 1)
      .def_readwrite("width", &RenderOptions::width)
      .def_readwrite("height", &RenderOptions::height)
      .def_readwrite("antialias", &RenderOptions::antialias)
      .def_readwrite("cull_backfaces", &RenderOptions::cull_backfaces)
      .def_readwrite("near_mm", &RenderOptions::near_mm)
      .def_readwrite("background_rgb", &RenderOptions::background_rgb)
      .def_readwrite("compute_visibility", &RenderOptions::compute_visibility)
      .def_readwrite("visibility_tolerance_mm", &RenderOptions::visibility_tolerance_mm)
      .def("check", &RenderOptions::Check);
}

void BindRenderer(py::module_& m) {
  py::class_<RenderedImage>(m, "Rendered",
                            "The renderer's buffers; every property is a view of this object's memory (H x W images, "
                            "row-major, pixel (x, y) at [y, x]).")
      .def_readonly("width", &RenderedImage::width)
      .def_readonly("height", &RenderedImage::height)
      .def_property_readonly("color", PixelBuffer(&RenderedImage::color, 3), "H x W x 3 float32 r, g, b (not clamped)")
      .def_property_readonly("depth", PixelBuffer(&RenderedImage::depth, 1), "H x W float32, mm (inf where uncovered)")
      .def_property_readonly("triangle", PixelBuffer(&RenderedImage::triangle, 1),
                             "H x W int32 triangle id, -1 where uncovered")
      .def_property_readonly("barycentric", PixelBuffer(&RenderedImage::barycentric, 3),
                             "H x W x 3 float32 perspective-correct weights of the triangle's vertices")
      .def_property_readonly("segment", PixelBuffer(&RenderedImage::segment, 1),
                             "H x W uint8 segment, 255 where uncovered")
      .def_property_readonly("mask", PixelBuffer(&RenderedImage::mask, 1),
                             "H x W uint8, 1 where a triangle covers the pixel centre")
      .def_property_readonly("coverage", PixelBuffer(&RenderedImage::coverage, 1),
                             "H x W float32 covered fraction of the pixel's samples")
      .def_property_readonly("vertex_image", ColumnsView(&RenderedImage::vertex_image, true),
                             "N x 2 float32 image position (px, x right, y down; NaN when not projectable)")
      .def_property_readonly("vertex_depth", ColumnsView(&RenderedImage::vertex_depth, true), "N float32, mm")
      .def_property_readonly("vertex_color", ColumnsView(&RenderedImage::vertex_color, true),
                             "N x 3 float32 shaded colour")
      .def_property_readonly("vertex_visible", VectorView(&RenderedImage::vertex_visible, true),
                             "N uint8, 1 where the vertex is in the image and not covered by nearer surface")
      .def(
          "to_rgb8", [](const RenderedImage& r) { return NumpyFromImage(r.ToBgr8()); },
          "a new H x W x 3 uint8 r, g, b image: round(255 clamp(c, 0, 1))");

  py::class_<Renderer>(m, "Renderer", "Keeps scratch buffers between renders; one per thread.")
      .def(py::init<>())
      .def(
          "render",
          [](Renderer& renderer, const MorphableModel& model, const Instance& instance, const RenderParameters& params,
             const RenderOptions& options) {
            RenderedImage out;
            {
              py::gil_scoped_release release;
              renderer.Render(model, instance, params, options, &out);
            }
            return out;
          },
          py::arg("model"), py::arg("instance"), py::arg("params"), py::arg("options") = RenderOptions(),
          "renders an instance of the model into new buffers")
      .def(
          "render_mesh",
          [](Renderer& renderer, const py::array& vertices, const py::array& albedo, const py::array& triangles,
             const RenderParameters& params, const RenderOptions& options) {
            const Eigen::Matrix3Xf v = Points(vertices, "vertices"), a = Points(albedo, "albedo");
            const Eigen::Matrix3Xi t = Triangles(triangles);
            if (t.size() > 0 && (t.minCoeff() < 0 || t.maxCoeff() >= v.cols())) {
              throw OptionsError("triangles: vertex ids must be in 0.." + std::to_string(v.cols() - 1));
            }
            RenderedImage out;
            {
              py::gil_scoped_release release;
              renderer.Render(v, a, t, {}, params, options, &out);
            }
            return out;
          },
          py::arg("vertices"), py::arg("albedo"), py::arg("triangles"), py::arg("params"),
          py::arg("options") = RenderOptions(),
          "renders any mesh (N x 3 vertices and albedo, T x 3 triangles; copied)");

  m.def(
      "render",
      [](const MorphableModel& model, const Instance& instance, const RenderParameters& params,
         const RenderOptions& options) {
        Renderer renderer;
        RenderedImage out;
        py::gil_scoped_release release;
        renderer.Render(model, instance, params, options, &out);
        return out;
      },
      py::arg("model"), py::arg("instance"), py::arg("params"), py::arg("options") = RenderOptions(),
      "renders an instance with a new Renderer (use Renderer.render to reuse scratch buffers)");
  m.def(
      "frame_vertices",
      [](const py::array& vertices, const RenderParameters& base, int width, int height, double fill) {
        return FrameVertices(Points(vertices, "vertices"), base, width, height, fill);
      },
      py::arg("vertices"), py::arg("base") = RenderParameters(), py::arg("width") = 640, py::arg("height") = 480,
      py::arg("fill") = 0.8,
      "base with a translation that centres the vertices on the optical axis, their bounding sphere filling `fill` "
      "of the smaller image side");
}

void BindFiles(py::module_& m) {
  m.def(
      "read_image", [](const std::string& path) { return NumpyFromImage(ReadImageFile(path)); }, py::arg("path"),
      "an image file as H x W x 3 uint8 r, g, b (or H x W grey); BGRA loses alpha");
  m.def(
      "write_png",
      [](const std::string& path, const py::array& image) { WritePngAtomically(ImageFromNumpy(image, "image"), path); },
      py::arg("path"), py::arg("image"), "writes H x W x 3 uint8 r, g, b (or grey) as a PNG, atomically");
  m.def("read_coefficients", &ReadCoefficientsJson, py::arg("path"), "a coefficients JSON file");
  m.def("write_coefficients", &WriteCoefficientsJson, py::arg("coefficients"), py::arg("path"));
  m.def(
      "write_mesh",
      [](const Instance& instance, const MorphableModel& model, const std::string& path) {
        WriteInstanceMesh(instance, model.triangles(), path);
      },
      py::arg("instance"), py::arg("model"), py::arg("path"), "a coloured PLY or OBJ mesh of an instance");

  py::class_<FitLandmark>(m, "FitLandmark")
      .def(py::init<>())
      .def_readwrite("landmark_id", &FitLandmark::landmark_id)
      .def_readwrite("vertex_id", &FitLandmark::vertex_id)
      .def_readwrite("image_px", &FitLandmark::image_px);

  py::class_<FitFile>(m, "FitFile",
                      "A fit file (schemas/fit.md): the model it refers to, coefficients, rendering parameters, image "
                      "size, feature points, extracted texture, status. List fields are copies (assign a new list).")
      .def(py::init<>())
      .def_readwrite("model_path", &FitFile::model_path)
      .def_readwrite("model_sha256", &FitFile::model_sha256)
      .def_readwrite("shape_coefficients", &FitFile::shape_coefficients)
      .def_readwrite("color_coefficients", &FitFile::color_coefficients)
      .def_readwrite("expression_coefficients", &FitFile::expression_coefficients)
      .def_readwrite("render", &FitFile::render)
      .def_readwrite("image_width", &FitFile::image_width)
      .def_readwrite("image_height", &FitFile::image_height)
      .def_readwrite("landmarks", &FitFile::landmarks)
      .def_property(
          "extracted_texture",
          [](py::object self) {
            auto& f = self.cast<FitFile&>();
            return View(self, f.extracted_texture.data(), {Size(f.extracted_texture.size() / 3), 3}, true);
          },
          [](FitFile& f, const py::object& value) {
            if (value.is_none()) {
              f.extracted_texture.resize(0);
              return;
            }
            const Eigen::Matrix3Xf t = Points(value.cast<py::array>(), "extracted_texture");
            f.extracted_texture = Eigen::Map<const Eigen::VectorXf>(t.data(), t.size());
          },
          "N x 3 float32 view (r, g, b per vertex), empty when the fit has no texture")
      .def_readwrite("texture_valid", &FitFile::texture_valid)
      .def_readwrite("status", &FitFile::status)
      .def_readwrite("message", &FitFile::message)
      .def_readwrite("image_cost", &FitFile::image_cost)
      .def(
          "coefficients",
          [](const FitFile& f) {
            Coefficients c;
            c.shape = f.shape_coefficients.cast<float>();
            c.color = f.color_coefficients.cast<float>();
            c.expression = f.expression_coefficients.cast<float>();
            return c;
          },
          "the fitted alpha, beta, gamma as Coefficients");
  m.def("read_fit", &ReadFitFile, py::arg("path"), "reads and validates a fit file");
  m.def("write_fit", &WriteFitFile, py::arg("fit"), py::arg("path"),
        "writes a fit file atomically after validating it (FormatError and no file when invalid)");
}

}  // namespace

void BindModel(py::module_& m) {
  BindInstances(m);
  BindModelClass(m);
  BindCamera(m);
  BindRenderer(m);
  BindFiles(m);
}

}  // namespace mm::python
