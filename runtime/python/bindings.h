// The parts of the Python module `reanimate` (module.cc), one per stage group of the runtime.
#pragma once

#include <pybind11/pybind11.h>

namespace mm::python {

void BindModel(pybind11::module_& m);      // model, instances, renderer, images, coefficient and fit files
void BindFit(pybind11::module_& m);        // feature points, fitting, texture extraction, fit records
void BindReanimate(pybind11::module_& m);  // stills with new mouths, speech, mouth trajectories, movies

}  // namespace mm::python
