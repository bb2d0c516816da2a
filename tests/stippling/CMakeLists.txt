# Tests of the stippling module (label them: unit, gpu, mpi, integration, interop, fault, slow).
gazecast_add_test(test_stippling SOURCES test_stippling.cpp test_mask_file.cpp
  LIBS gazecast::stippling LABELS unit TIMEOUT 120)

# Runs the built gazecast-stipple from GAZECAST_BIN_DIR.
gazecast_add_test(test_stippling_cli SOURCES test_stippling_cli.cpp
  LIBS gazecast::stippling LABELS integration TIMEOUT 300)
add_dependencies(test_stippling_cli gazecast-stipple)

# The issue's targets on the full 1024x1024 configuration (about 10-20 s). One label only:
# gazecast_add_test passes LABELS unquoted into PROPERTIES, so "a;b" would break the TIMEOUT.
gazecast_add_test(test_stippling_accept SOURCES test_stippling_accept.cpp
  LIBS gazecast::stippling LABELS slow TIMEOUT 900)
add_dependencies(test_stippling_accept gazecast-stipple)
