# The speech stage (seed paper section 4.2): text to speech with timed phonemes (libespeak-ng), forced
# alignment of a transcript to a recording (pocketsphinx, as the paper used CMU Sphinx), phonemes to viseme
# keys. Both speech libraries are private dependencies: only text_to_speech.cc and forced_alignment.cc
# include their headers.
find_path(ESPEAK_NG_INCLUDE_DIR espeak-ng/speak_lib.h REQUIRED)
find_library(ESPEAK_NG_LIBRARY espeak-ng REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(POCKETSPHINX REQUIRED pocketsphinx)
# Debian's pocketsphinx.pc names /usr/include/sphinxbase, which does not exist (the headers are under the
# multiarch folder): keep only the folders that do.
set(pocketsphinx_include_dirs "")
foreach(dir ${POCKETSPHINX_INCLUDE_DIRS})
  if(IS_DIRECTORY ${dir})
    list(APPEND pocketsphinx_include_dirs ${dir})
  endif()
endforeach()

mm_add_library(mm_runtime_speech
  SOURCES audio.cc text_to_speech.cc forced_alignment.cc phoneme_sets.cc visemes.cc
  DEPS mm_formats)
target_include_directories(mm_runtime_speech SYSTEM PRIVATE ${ESPEAK_NG_INCLUDE_DIR} ${pocketsphinx_include_dirs})
target_link_libraries(mm_runtime_speech PRIVATE ${ESPEAK_NG_LIBRARY} ${POCKETSPHINX_LINK_LIBRARIES})
