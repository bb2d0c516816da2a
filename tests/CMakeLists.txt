include(GoogleTest)

# gazecast_add_test(NAME SOURCES ... LIBS ... LABELS ... [TIMEOUT s])
# One GoogleTest executable; every TEST in it becomes a CTest test with the given labels
# (unit, gpu, mpi, integration, interop, fault, slow).
# Sanitized builds run several times slower (ASan + UBSan at -O0, TSan's shadow memory), so the
# asan/tsan configure presets scale every test's TIMEOUT; CTest 3.25 has no timeout multiplier of
# its own, and a preset's execution.timeout does not override a test's TIMEOUT property.
set(GAZECAST_TEST_TIMEOUT_SCALE 1 CACHE STRING "Factor on every test's TIMEOUT (sanitizer presets)")

# Tests that present a Vulkan swapchain under Xvfb (see the lavapipe note in gazecast_add_test).
set(GAZECAST_ASAN_VULKAN_WINDOW_TESTS test_renderer_window test_view_cli)
if("address" IN_LIST GAZECAST_SANITIZE)
  find_library(GAZECAST_LVP_LIBRARY NAMES vulkan_lvp)
endif()
# Tests that start gazecast-wall, which calls MPI_Init (under mpirun or as a singleton).
set(GAZECAST_ASAN_WALL_TESTS "^(WallSession|NetworkFaults|PeerFaults)[.]|^CliFaults[.]Wall$|^BenchInvariants[.]Wall")

function(gazecast_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  math(EXPR T_TIMEOUT "${T_TIMEOUT} * ${GAZECAST_TEST_TIMEOUT_SCALE}")
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main gazecast::warnings)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/support)
  target_compile_definitions(${name} PRIVATE
    GAZECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    GAZECAST_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data"
    GAZECAST_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    GAZECAST_MPIRUN="${GAZECAST_MPIRUN}"
    GAZECAST_FFMPEG_CLI="${GAZECAST_FFMPEG_CLI}"
    GAZECAST_XVFB="${GAZECAST_XVFB}")
  gtest_discover_tests(${name}
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60
    PROPERTIES TIMEOUT ${T_TIMEOUT})
  # Labels are set after discovery by a CTest include file of our own: gtest_discover_tests'
  # PROPERTIES is a flat key/value list that splits a list-valued LABELS ("integration;gpu").
  set(_labels_file ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
  set(_env "")  # ENVIRONMENT_MODIFICATION entries for sanitized builds
  if("address" IN_LIST GAZECAST_SANITIZE AND GAZECAST_LVP_LIBRARY
     AND name IN_LIST GAZECAST_ASAN_VULKAN_WINDOW_TESTS)
    # After a Vulkan swapchain on X11, the Vulkan loader dlcloses lavapipe at vkDestroyInstance;
    # blocks that lavapipe's globals still pointed to (2 x 56 bytes, WSI state) then look leaked,
    # with "<unknown module>" frames no suppression can name. Preloaded, lavapipe stays mapped
    # and LSan sees them reachable. verify_asan_link_order=0: ASan otherwise insists on coming
    # first in the preload list.
    list(APPEND _env "LD_PRELOAD=set:${GAZECAST_LVP_LIBRARY}" "ASAN_OPTIONS=string_append::verify_asan_link_order=0")
    set(_env "\n  set_tests_properties(\${${name}_TESTS} PROPERTIES ENVIRONMENT_MODIFICATION \"${_env}\")")
  endif()
  if("address" IN_LIST GAZECAST_SANITIZE)
    # Leak checking is off in the tests that start gazecast-wall (GAZECAST_ASAN_WALL_TESTS):
    # MPI_Init_thread leaves ~120 KB in 3,300 blocks per rank that Open MPI never frees, and
    # it dlcloses its MCA components at MPI_Finalize, so the frame-pointer unwinder ends those
    # stacks in "<unknown module>", which no suppression can name. The slow unwinder
    # (fast_unwind_on_malloc=0) reaches libmpi, but left wall ranks hung in libgcc's
    # _Unwind_Find_FDE lock and starved the timed tests. ASan and UBSan still check the wall.
    string(APPEND _env "\n  foreach(_t IN LISTS ${name}_TESTS)\n    if(_t MATCHES \"${GAZECAST_ASAN_WALL_TESTS}\")\n      set_tests_properties(\${_t} PROPERTIES ENVIRONMENT_MODIFICATION \"ASAN_OPTIONS=string_append::detect_leaks=0\")\n    endif()\n  endforeach()")
  endif()
  file(WRITE ${_labels_file}
    "if(DEFINED ${name}_TESTS)\n  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${T_LABELS}\")${_env}\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${_labels_file})
endfunction()

add_subdirectory(common)
add_subdirectory(foveation)
add_subdirectory(gaze_sim)
add_subdirectory(stippling)
add_subdirectory(renderer)
add_subdirectory(encoder)
add_subdirectory(client)
add_subdirectory(foveated)
add_subdirectory(cli)
add_subdirectory(bench)
