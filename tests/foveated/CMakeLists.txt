# Tests of the foveated frame (issue 8). Suites are named foveated_* so `ctest -R foveated`
# selects them; one label per target (see tests/renderer/CMakeLists.txt).
gazecast_add_test(test_foveated_unit
  SOURCES test_foveated_unit.cpp
  LIBS gazecast::foveated
  LABELS unit
  TIMEOUT 300)

gazecast_add_test(test_foveated_gpu
  SOURCES test_foveated_gpu.cpp
  LIBS gazecast::foveated
  LABELS gpu
  TIMEOUT 600)

# The remote session's server and client halves of a frame (issue 16).
gazecast_add_test(test_remote_gpu
  SOURCES test_remote_gpu.cpp
  LIBS gazecast::foveated
  LABELS gpu
  TIMEOUT 300)

add_custom_target(test_foveated DEPENDS test_foveated_unit test_foveated_gpu test_remote_gpu)

# Runs the built gazecast-view from GAZECAST_BIN_DIR (headless sessions, a window under Xvfb).
gazecast_add_test(test_view_cli
  SOURCES test_view_cli.cpp
  LIBS gazecast::common
  LABELS integration
  TIMEOUT 300)
add_dependencies(test_view_cli gazecast-view)
add_dependencies(test_foveated test_view_cli)

# Frame-time adaption on lavapipe (issue 15): dense and foveated replays of a short sequence.
gazecast_add_test(test_adapt_gpu
  SOURCES test_adapt_gpu.cpp
  LIBS gazecast::foveated
  LABELS gpu
  TIMEOUT 300)

# The issue-15 command lines: gazecast-view --target-ms / --record-sequence, gazecast-bench adapt's JSON.
gazecast_add_test(test_adapt_cli
  SOURCES test_adapt_cli.cpp
  LIBS gazecast::renderer nlohmann_json::nlohmann_json
  LABELS integration
  TIMEOUT 300)
add_dependencies(test_adapt_cli gazecast-view gazecast-bench)
