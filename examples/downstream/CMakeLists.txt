# A downstream project of the installed reanimate toolkit: nothing from its source tree, only the package.
#   cmake -S examples/downstream -B build-example -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build-example
#   build-example/reanimate-example PREFIX/../tiny-reanimate-1.0.h5 OUT_DIR
cmake_minimum_required(VERSION 3.16)
project(reanimate_downstream LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(reanimate 0.1 REQUIRED)
message(STATUS "reanimate ${reanimate_VERSION} from ${reanimate_DIR}")

add_executable(reanimate-example main.cc)
target_link_libraries(reanimate-example PRIVATE reanimate::runtime)
target_compile_options(reanimate-example PRIVATE -Wall -Wextra)
