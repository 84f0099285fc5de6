# The Python module `reanimate` (pybind11): the runtime from Python, NumPy arrays in and out
# (docs/PYTHON.md). Built into <build>/python/ (importable with PYTHONPATH=<build>/python) and installed
# into <prefix>/lib/python3/dist-packages.
pybind11_add_module(reanimate MODULE module.cc arrays.cc bind_model.cc bind_fit.cc bind_reanimate.cc)
target_link_libraries(reanimate PRIVATE mm_runtime mm_warnings)
target_include_directories(reanimate PRIVATE ${MM_SOURCE_ROOT} ${MM_GENERATED_DIR})
set_target_properties(reanimate PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
set(MM_PYTHON_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages CACHE STRING
    "Where cmake --install puts the Python module (relative to the prefix)")
install(TARGETS reanimate LIBRARY DESTINATION ${MM_PYTHON_INSTALL_DIR} COMPONENT python)
