# Tests of the gaze_sim module (label them: unit, gpu, mpi, integration, interop, fault, slow).
gazecast_add_test(test_gaze_sim
  SOURCES test_readers.cpp test_ivt.cpp test_simulate.cpp test_source.cpp
  LIBS gazecast::gaze_sim
  LABELS unit)

# Runs the built gazecast-gaze from GAZECAST_BIN_DIR on tests/data/gaze.
gazecast_add_test(test_gaze_cli
  SOURCES test_gaze_cli.cpp
  LIBS nlohmann_json::nlohmann_json
  LABELS integration)
add_dependencies(test_gaze_cli gazecast-gaze)
