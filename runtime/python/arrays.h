// NumPy views of the runtime's buffers and the image conversions of the Python bindings.
//
// A view shares memory with a C++ object and keeps it alive (the array's base is the Python object that
// owns the buffer); nothing is copied. Images cross the boundary as NumPy arrays in r, g, b order
// (OpenCV's b, g, r stays inside), which is a copy.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <cstddef>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace mm::python {

namespace py = pybind11;

// A C-contiguous view of `data` with `shape`, owned by `owner`. Read-only unless `writeable`.
template <typename T>
py::array View(py::handle owner, const T* data, const std::vector<py::ssize_t>& shape, bool writeable) {
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t stride = sizeof(T);
  for (std::size_t i = shape.size(); i-- > 0;) {
    strides[i] = stride;
    stride *= shape[i];
  }
  py::array a(py::dtype::of<T>(), shape, strides, data, owner);
  if (!writeable) a.attr("setflags")(py::arg("write") = false);
  return a;
}

// A property getter: a view of an Eigen member of `Owner` (column-major d x N as N x d rows, so that a
// vertex's coordinates are one row; a vector as N).
template <typename Owner, typename Matrix>
auto ColumnsView(Matrix Owner::*member, bool writeable) {
  return [member, writeable](py::object self) {
    const Matrix& x = self.cast<Owner&>().*member;
    if constexpr (Matrix::ColsAtCompileTime == 1) {
      return View(self, x.data(), {static_cast<py::ssize_t>(x.size())}, writeable);
    } else {
      return View(self, x.data(), {static_cast<py::ssize_t>(x.cols()), static_cast<py::ssize_t>(x.rows())}, writeable);
    }
  };
}

// A property getter: a 1-D view of a std::vector member of `Owner`.
template <typename Owner, typename T>
auto VectorView(std::vector<T> Owner::*member, bool writeable) {
  return [member, writeable](py::object self) {
    const std::vector<T>& x = self.cast<Owner&>().*member;
    return View(self, x.data(), {static_cast<py::ssize_t>(x.size())}, writeable);
  };
}

// An 8-bit image from NumPy: H x W x 3 (r, g, b), H x W x 4 (r, g, b, a) or H x W (grey), uint8, as the
// 8-bit BGR (or grey) cv::Mat the runtime takes (a copy). `what` names the argument in the OptionsError
// for any other array.
cv::Mat ImageFromNumpy(const py::array& image, const std::string& what);

// An 8-bit BGR or grey cv::Mat as a new H x W x 3 r, g, b (or H x W) uint8 array.
py::array NumpyFromImage(const cv::Mat& image);

// A CV_8U single-channel mask as a new H x W uint8 array.
py::array NumpyFromMask(const cv::Mat& mask);

}  // namespace mm::python
