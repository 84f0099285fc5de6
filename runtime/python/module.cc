// The Python module `reanimate`: the runtime library (sections 3 and 4 of the seed paper) from Python.
// Errors arrive as exceptions with the runtime's own one-line messages: FormatError (a file that cannot
// be used) and OptionsError (invalid arguments), both ValueErrors; anything else as RuntimeError.
// docs/PYTHON.md lists which calls return views and which copy.
#include <pybind11/pybind11.h>

#include "formats/error.h"
#include "formats/version.h"
#include "runtime/python/bindings.h"

PYBIND11_MODULE(reanimate, m) {
  namespace py = pybind11;
  m.doc() = "Reanimating faces in images and video (Blanz, Basso, Poggio, Vetter 2003): the runtime library.";
  m.attr("__version__") = mm::ToolkitVersion();
  m.attr("git_commit") = mm::GitCommit();
  py::register_exception<mm::FormatError>(m, "FormatError", PyExc_ValueError);
  py::register_exception<mm::OptionsError>(m, "OptionsError", PyExc_ValueError);
  mm::python::BindModel(m);
  mm::python::BindFit(m);
  mm::python::BindReanimate(m);
}
