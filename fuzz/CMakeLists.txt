# libFuzzer harnesses (clang only): configure with the `fuzz` preset, build the `fuzz` target,
# run them with scripts/fuzz.sh. Every target runs its parser on arbitrary bytes under ASan +
# UBSan (GAZECAST_SANITIZE from the preset instruments our libraries with fuzzer-no-link too).
#
# The protocol, gaze_sim, common and foveation libraries are linked as they are. The mask,
# volume/transfer-function and layout parsers are compiled here from their module's own
# sources instead of linking gazecast::stippling / renderer / encoder whole: those libraries
# pull in CGAL, Vulkan + shaders and FFmpeg/x264, which the parsers never call, and compiling
# them with clang + sanitizers would double the fuzz build's time on CI's two cores. A source
# file that moves or starts to need another one shows up as a link error here.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GAZECAST_FUZZ needs clang (libFuzzer): use the 'fuzz' preset")
endif()
if(NOT GAZECAST_SANITIZE MATCHES "fuzzer-no-link")
  message(WARNING "GAZECAST_FUZZ without fuzzer-no-link in GAZECAST_SANITIZE: our libraries "
                  "are not coverage-instrumented; use the 'fuzz' preset")
endif()

add_library(gazecast_fuzz_mask STATIC ${PROJECT_SOURCE_DIR}/stippling/src/mask.cpp)
target_include_directories(gazecast_fuzz_mask PUBLIC ${PROJECT_SOURCE_DIR}/stippling/include)
target_link_libraries(gazecast_fuzz_mask PUBLIC gazecast::common gazecast::foveation ZLIB::ZLIB
                      PRIVATE gazecast::warnings)

add_library(gazecast_fuzz_volume STATIC
  ${PROJECT_SOURCE_DIR}/renderer/src/volume.cpp
  ${PROJECT_SOURCE_DIR}/renderer/src/nifti.cpp
  ${PROJECT_SOURCE_DIR}/renderer/src/transfer_function.cpp)
target_include_directories(gazecast_fuzz_volume PUBLIC ${PROJECT_SOURCE_DIR}/renderer/include
                           PRIVATE ${PROJECT_SOURCE_DIR}/renderer/src)
target_link_libraries(gazecast_fuzz_volume PUBLIC gazecast::common gazecast::foveation ZLIB::ZLIB Threads::Threads
                      PRIVATE gazecast::warnings)

add_library(gazecast_fuzz_layout STATIC ${PROJECT_SOURCE_DIR}/encoder/src/layout.cpp)
target_include_directories(gazecast_fuzz_layout PUBLIC ${PROJECT_SOURCE_DIR}/encoder/include)
target_link_libraries(gazecast_fuzz_layout PUBLIC gazecast::common gazecast::foveation
                      PRIVATE gazecast::warnings)

add_custom_target(fuzz)

# gazecast_add_fuzzer(NAME LIBS ...): fuzz/NAME.cpp -> build/bin/fuzz-NAME, corpus fuzz/corpus/NAME.
function(gazecast_add_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(fuzz-${name} ${name}.cpp)
  target_link_libraries(fuzz-${name} PRIVATE ${F_LIBS} gazecast::warnings)
  target_link_options(fuzz-${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzz fuzz-${name})
endfunction()

gazecast_add_fuzzer(rtp LIBS gazecast::protocol)
gazecast_add_fuzzer(assembler LIBS gazecast::protocol)
gazecast_add_fuzzer(mask LIBS gazecast_fuzz_mask)
gazecast_add_fuzzer(volume_header LIBS gazecast_fuzz_volume)
gazecast_add_fuzzer(nifti LIBS gazecast_fuzz_volume ZLIB::ZLIB)
gazecast_add_fuzzer(gaze LIBS gazecast::gaze_sim)
gazecast_add_fuzzer(transfer_function LIBS gazecast_fuzz_volume)
gazecast_add_fuzzer(layout LIBS gazecast_fuzz_layout)

# Writes the seed corpora that are serialised by our own code (fuzz/corpus/*/gen-*).
add_executable(fuzz-make-seeds make_seeds.cpp)
target_link_libraries(fuzz-make-seeds PRIVATE gazecast::protocol gazecast_fuzz_mask gazecast::warnings)
