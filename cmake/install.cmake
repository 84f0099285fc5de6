# cmake --install BUILD --prefix P: what a downstream user of the runtime needs (not the builder).
#   P/lib/                       libmm_formats and the runtime stages (static, or shared: BUILD_SHARED_LIBS)
#   P/include/reanimate/         their public headers: #include "formats/x.h", "runtime/fit/x.h"
#   P/bin/                       the tools
#   P/lib/cmake/reanimate/       the CMake package: find_package(reanimate 0.1), reanimate::runtime
#   P/lib/pkgconfig/reanimate.pc pkg-config --cflags --libs reanimate
#   P/share/bash-completion/completions/  each tool's completion, generated from its option table
#   P/share/man/man1/            each tool's man page (TOOL --man), mm-build's sub-commands as mm-build-SUB.1
#   P/lib/python3/dist-packages/ the Python module reanimate (runtime/python; MM_BUILD_PYTHON)
include(CMakePackageConfigHelpers)

set(MM_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/reanimate)
# Dependents first, so that static libraries link in order (pkg-config's Libs).
set(MM_INSTALLED_LIBRARIES
    mm_runtime_track mm_runtime_reanimate mm_runtime_video mm_runtime_composite mm_runtime_speech mm_runtime_texture
    mm_runtime_fit mm_runtime_landmarks mm_runtime_render mm_runtime_model mm_formats_image mm_formats)

# Exported as reanimate::formats, reanimate::runtime_fit, ...; reanimate::runtime is all of them.
foreach(target ${MM_INSTALLED_LIBRARIES})
  string(REGEX REPLACE "^mm_" "" export_name ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  add_library(reanimate::${export_name} ALIAS ${target})
endforeach()
set_target_properties(mm_runtime PROPERTIES EXPORT_NAME runtime)
add_library(reanimate::runtime ALIAS mm_runtime)

install(TARGETS ${MM_INSTALLED_LIBRARIES} mm_runtime mm_hdf5 mm_opencv EXPORT reanimateTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(EXPORT reanimateTargets NAMESPACE reanimate:: DESTINATION ${MM_INSTALL_CMAKEDIR})

# Headers: every header of formats/ and runtime/ but those internal to a library's sources (HDF5 helpers,
# the schema checker, the scan reader of mm_formats_exr and the inspector, neither installed).
install(DIRECTORY ${MM_SOURCE_ROOT}/formats ${MM_SOURCE_ROOT}/runtime
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/reanimate
        FILES_MATCHING PATTERN "*.h"
        PATTERN "hdf5_io.h" EXCLUDE PATTERN "schema.h" EXCLUDE PATTERN "render_group.h" EXCLUDE
        PATTERN "scan.h" EXCLUDE PATTERN "inspect.h" EXCLUDE
        PATTERN "python" EXCLUDE)  # the Python module's own glue (pybind11), not a C++ interface

# The package: its targets and the find_dependency calls their interfaces need. Static libraries also
# carry their private dependencies to the final link: dlib (landmarks), espeak-ng and pocketsphinx (speech;
# by path, as this build found them).
if(BUILD_SHARED_LIBS)
  set(MM_PACKAGE_STATIC OFF)
else()
  set(MM_PACKAGE_STATIC ON)
endif()
configure_package_config_file(${MM_SOURCE_ROOT}/cmake/reanimateConfig.cmake.in
                              ${CMAKE_BINARY_DIR}/package/reanimateConfig.cmake INSTALL_DESTINATION ${MM_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/package/reanimateConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/package/reanimateConfig.cmake ${CMAKE_BINARY_DIR}/package/reanimateConfigVersion.cmake
        DESTINATION ${MM_INSTALL_CMAKEDIR})

# pkg-config: the same libraries; with static libraries, everything they need at link time in Libs.
set(MM_PC_LIBS "")
foreach(target ${MM_INSTALLED_LIBRARIES})
  string(APPEND MM_PC_LIBS " -l${target}")
endforeach()
set(MM_PC_REQUIRES "eigen3 hdf5 opencv4 nlohmann_json")
set(MM_PC_REQUIRES_PRIVATE "dlib-1 espeak-ng pocketsphinx")
if(MM_PACKAGE_STATIC)
  set(MM_PC_REQUIRES "${MM_PC_REQUIRES} ${MM_PC_REQUIRES_PRIVATE}")
  set(MM_PC_REQUIRES_PRIVATE "")
  string(APPEND MM_PC_LIBS " -pthread")
endif()
# Relocatable: the prefix is where the file is (cmake --install --prefix P chooses it after configuring).
file(RELATIVE_PATH MM_PC_UP /root/${CMAKE_INSTALL_LIBDIR}/pkgconfig /root)
string(REGEX REPLACE "/$" "" MM_PC_UP "${MM_PC_UP}")
configure_file(${MM_SOURCE_ROOT}/cmake/reanimate.pc.in ${CMAKE_BINARY_DIR}/package/reanimate.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/package/reanimate.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# The tools, and their bash completions: each tool prints its own (--completion bash) from its option table.
set(MM_INSTALLED_TOOLS mm-inspect mm-render mm-export mm-fit mm-reanimate mm-synth mm-build mm-analyze mm-speech mm-track)
install(TARGETS ${MM_INSTALLED_TOOLS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(BUILD_SHARED_LIBS)
  # The tools' other shared libraries (builder, tool helpers): installed for them, without headers and not
  # in the package.
  # in the package: those of our libraries the tools link, directly or through others.
  get_property(mm_all_libraries GLOBAL PROPERTY MM_LIBRARIES)
  set(mm_tool_libraries "")
  set(mm_queue ${MM_INSTALLED_TOOLS})
  set(mm_seen ${MM_INSTALLED_TOOLS})
  while(mm_queue)
    list(POP_FRONT mm_queue mm_target)
    get_target_property(mm_direct ${mm_target} LINK_LIBRARIES)
    get_target_property(mm_interface ${mm_target} INTERFACE_LINK_LIBRARIES)
    foreach(mm_dep IN LISTS mm_direct mm_interface)
      if(TARGET "${mm_dep}" AND NOT mm_dep IN_LIST mm_seen)
        list(APPEND mm_seen ${mm_dep})
        list(APPEND mm_queue ${mm_dep})
        if(mm_dep IN_LIST mm_all_libraries AND NOT mm_dep IN_LIST MM_INSTALLED_LIBRARIES)
          list(APPEND mm_tool_libraries ${mm_dep})
        endif()
      endif()
    endforeach()
  endwhile()
  install(TARGETS ${mm_tool_libraries} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()
set(MM_COMPLETIONS_DIR ${CMAKE_INSTALL_DATADIR}/bash-completion/completions)
foreach(tool ${MM_INSTALLED_TOOLS})
  install(CODE "
    set(dir \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${MM_COMPLETIONS_DIR}\")
    file(MAKE_DIRECTORY \"\${dir}\")
    message(STATUS \"Installing: \${dir}/${tool}\")
    execute_process(COMMAND \"$<TARGET_FILE:${tool}>\" --completion bash OUTPUT_FILE \"\${dir}/${tool}\"
                    RESULT_VARIABLE failed)
    if(failed)
      message(FATAL_ERROR \"${tool} --completion bash failed: \${failed}\")
    endif()")
endforeach()

# The man pages: each tool prints its own (--man) from the same option table as --help; mm-build's
# sub-commands have pages of their own (mm-build-ingest(1), ...).
set(MM_MAN_DIR ${CMAKE_INSTALL_MANDIR}/man1)
set(mm_man_pages "")
foreach(tool ${MM_INSTALLED_TOOLS})
  list(APPEND mm_man_pages "${tool}|${tool}|")
endforeach()
foreach(sub build ingest correspond)
  list(APPEND mm_man_pages "mm-build-${sub}|mm-build|${sub}")
endforeach()
foreach(entry ${mm_man_pages})
  string(REPLACE "|" ";" parts "${entry}")
  list(GET parts 0 page)
  list(GET parts 1 tool)
  list(LENGTH parts n)
  set(sub "")
  if(n GREATER 2)
    list(GET parts 2 sub)
  endif()
  install(CODE "
    set(dir \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${MM_MAN_DIR}\")
    file(MAKE_DIRECTORY \"\${dir}\")
    message(STATUS \"Installing: \${dir}/${page}.1\")
    execute_process(COMMAND \"$<TARGET_FILE:${tool}>\" ${sub} --man OUTPUT_FILE \"\${dir}/${page}.1\"
                    RESULT_VARIABLE failed)
    if(failed)
      message(FATAL_ERROR \"${tool} ${sub} --man failed: \${failed}\")
    endif()")
endforeach()
