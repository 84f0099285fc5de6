#include "runtime/python/arrays.h"

#include <opencv2/imgproc.hpp>

#include "formats/error.h"

namespace mm::python {

cv::Mat ImageFromNumpy(const py::array& image, const std::string& what) {
  const auto describe = [&] {
    std::string shape;
    for (py::ssize_t i = 0; i < image.ndim(); ++i) shape += (i ? " x " : "") + std::to_string(image.shape(i));
    return std::string(py::str(image.dtype())) + " array of shape " + (shape.empty() ? "()" : shape);
  };
  const bool is_u8 = image.dtype().is(py::dtype::of<std::uint8_t>());
  const int channels = image.ndim() == 2 ? 1 : image.ndim() == 3 ? static_cast<int>(image.shape(2)) : 0;
  if (!is_u8 || (channels != 1 && channels != 3 && channels != 4) || (image.ndim() == 3 && channels == 1) ||
      image.shape(0) < 1 || image.shape(1) < 1) {
    throw OptionsError(
        what + ": expected an H x W x 3 uint8 array (r, g, b), H x W x 4 (r, g, b, a) or H x W (grey), found a " +
        describe());
  }
  const auto contiguous = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(image);
  const int rows = static_cast<int>(image.shape(0)), cols = static_cast<int>(image.shape(1));
  const cv::Mat wrapped(rows, cols, CV_8UC(channels), const_cast<std::uint8_t*>(contiguous.data()));
  cv::Mat out;
  if (channels == 1) {
    out = wrapped.clone();
  } else {
    cv::cvtColor(wrapped, out, channels == 3 ? cv::COLOR_RGB2BGR : cv::COLOR_RGBA2BGR);
  }
  return out;
}

py::array NumpyFromImage(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return NumpyFromMask(image);
  if (image.type() != CV_8UC3) throw OptionsError("image: expected an 8-bit BGR or grey image");
  py::array_t<std::uint8_t> out(
      {static_cast<py::ssize_t>(image.rows), static_cast<py::ssize_t>(image.cols), static_cast<py::ssize_t>(3)});
  cv::Mat rgb(image.rows, image.cols, CV_8UC3, out.mutable_data());
  cv::cvtColor(image, rgb, cv::COLOR_BGR2RGB);
  return out;
}

py::array NumpyFromMask(const cv::Mat& mask) {
  if (mask.type() != CV_8UC1) throw OptionsError("mask: expected an 8-bit single-channel image");
  py::array_t<std::uint8_t> out({static_cast<py::ssize_t>(mask.rows), static_cast<py::ssize_t>(mask.cols)});
  cv::Mat view(mask.rows, mask.cols, CV_8UC1, out.mutable_data());
  mask.copyTo(view);
  return out;
}

}  // namespace mm::python
