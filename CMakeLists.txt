cmake_minimum_required(VERSION 3.25)
project(reanimate VERSION 0.1.0 LANGUAGES C CXX)

# Toolkit version: the single source (written into model files' provenance).
set(MM_TOOLKIT_VERSION ${PROJECT_VERSION})

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
include(GNUInstallDirs)
# Installed tools find the installed shared libraries next to them (BUILD_SHARED_LIBS=ON).
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")

option(MM_WERROR "Treat warnings in the project's own code as errors (development and CI: .ci/run turns it on)" OFF)
option(MM_BUILD_TESTS "Build the tests" ON)
option(MM_BUILD_BENCH "Build the benchmarks" ON)
option(MM_BUILD_BUILDER_TESTS "Build the builder's tests (tests/builder; the sanitizer run of .ci/run leaves them out)" ON)
option(BUILD_SHARED_LIBS "Build our libraries as shared libraries (default: static)" OFF)
option(MM_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer (.ci/run's second build)" OFF)
if(MM_SANITIZE)
  # Any finding fails: UBSan does not recover, ASan's leak checker runs at exit (tests/sanitizer.supp
  # names the third-party leaks it ignores).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
option(MM_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang only; docs/FUZZING.md)" OFF)
if(MM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "MM_FUZZ needs clang (CC=clang CXX=clang++), found ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # The code under test gets coverage instrumentation and both sanitizers; the harness executables add
  # -fsanitize=fuzzer (libFuzzer's main) in fuzz/CMakeLists.txt.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings apply to our own targets only (mm_warnings), never to third-party headers (SYSTEM includes).
add_library(mm_warnings INTERFACE)
target_compile_options(mm_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                       -Wno-missing-field-initializers $<$<BOOL:${MM_WERROR}>:-Werror>
                       # GCC 12 with ASan reports uninitialised members inside libstdc++'s <regex> (false
                       # positives in the library's code inlined into ours); the normal build keeps the check.
                       $<$<BOOL:${MM_SANITIZE}>:-Wno-maybe-uninitialized>)

# ---- dependencies (all Debian 12 packages; tools/install-deps.sh installs them) ----
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs video videoio)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(CLI11 CONFIG REQUIRED)  # the tools' option tables (tools/cli.h)
# builder-only dependencies (OpenMesh, in the package list, is not used by any code yet)
find_package(OpenEXR 3 REQUIRED)
find_package(CGAL REQUIRED)
find_package(TBB REQUIRED)
find_path(SPECTRA_INCLUDE_DIR Spectra/SymEigsSolver.h REQUIRED)

# The Python module (runtime/python, docs/PYTHON.md): pybind11 and NumPy for Debian's own interpreter.
option(MM_BUILD_PYTHON "Build the Python module reanimate (pybind11; not in sanitizer or fuzz builds)" ON)
if(MM_BUILD_PYTHON AND (MM_SANITIZE OR MM_FUZZ))
  message(STATUS "MM_BUILD_PYTHON: off in a sanitizer or fuzz build (an instrumented module needs a preloaded runtime)")
  set(MM_BUILD_PYTHON OFF)
endif()
if(MM_BUILD_PYTHON)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    # Debian's python3, for which python3-numpy and python3-pytest are installed (not a pyenv or venv
    # interpreter that happens to be first on PATH).
    set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter of the module and its tests")
  endif()
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python 3 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.6 CONFIG REQUIRED)
endif()

# HDF5 and OpenCV through one target each. Installed (cmake/install.cmake), they name the dependencies'
# own imported targets, which the package's find_dependency calls define (cmake/reanimateConfig.cmake.in).
add_library(mm_hdf5 INTERFACE)
target_include_directories(mm_hdf5 SYSTEM INTERFACE $<BUILD_INTERFACE:${HDF5_INCLUDE_DIRS}>)
target_link_libraries(mm_hdf5 INTERFACE $<BUILD_INTERFACE:${HDF5_C_LIBRARIES}> $<INSTALL_INTERFACE:hdf5::hdf5>)
target_compile_definitions(mm_hdf5 INTERFACE $<BUILD_INTERFACE:${HDF5_DEFINITIONS}>)

add_library(mm_opencv INTERFACE)
target_include_directories(mm_opencv SYSTEM INTERFACE $<BUILD_INTERFACE:${OpenCV_INCLUDE_DIRS}>)
target_link_libraries(mm_opencv INTERFACE ${OpenCV_LIBS})

add_library(mm_spectra INTERFACE)
target_include_directories(mm_spectra SYSTEM INTERFACE ${SPECTRA_INCLUDE_DIR})

# The project root is the include root: #include "formats/model_file.h".
set(MM_SOURCE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
set(MM_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)

# mm_add_library(NAME SOURCES ... DEPS ...): a library of ours with our include root and warnings; static
# unless BUILD_SHARED_LIBS. Installed, its include root is include/reanimate ("formats/model_file.h").
function(mm_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} ${ARG_SOURCES})
  # No NAME_EXPORTS macro for shared libraries (we use none): shared and static objects compile alike.
  set_target_properties(${name} PROPERTIES DEFINE_SYMBOL "")
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${MM_SOURCE_ROOT}> $<BUILD_INTERFACE:${MM_GENERATED_DIR}>
                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/reanimate>)
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE $<BUILD_INTERFACE:mm_warnings>)
  set_property(GLOBAL APPEND PROPERTY MM_LIBRARIES ${name})  # cmake/install.cmake
endfunction()

# mm_add_tool(NAME SOURCES ... DEPS ...): a thin executable in bin/.
function(mm_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} mm_warnings)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endfunction()

add_subdirectory(formats)
add_subdirectory(runtime)
add_subdirectory(builder)
add_subdirectory(tools)
# cmake --install: the runtime and formats libraries, their headers, the tools, the CMake package and
# reanimate.pc, the tools' bash completions.
include(cmake/install.cmake)
if(MM_FUZZ OR MM_BUILD_TESTS)
  add_subdirectory(fuzz)
endif()

if(MM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  # mm_add_test(NAME SOURCES ... DEPS ... [LABELS ...]): one gtest executable, tests discovered by ctest.
  include(GoogleTest)
  function(mm_add_test name)
    cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
    add_executable(${name} ${ARG_SOURCES})
    target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main mm_warnings)
    target_compile_definitions(${name} PRIVATE MM_SOURCE_ROOT="${MM_SOURCE_ROOT}"
                               MM_BINARY_DIR="${CMAKE_BINARY_DIR}")
    # Test names carry the executable ("formats_scan_test.ScanTest.RoundTrip...") so that ctest -R can
    # select by executable as well as by suite.
    gtest_discover_tests(${name} TEST_PREFIX "${name}." DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
  endfunction()
  add_subdirectory(tests)
endif()

if(MM_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
