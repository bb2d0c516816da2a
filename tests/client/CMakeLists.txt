gazecast_add_test(test_protocol
  SOURCES test_protocol.cpp
  LIBS gazecast::protocol
  LABELS unit
  TIMEOUT 60)

# The remote session's samples payload and gaze message (issue 16).
gazecast_add_test(test_samples_payload
  SOURCES test_samples_payload.cpp
  LIBS gazecast::protocol
  LABELS unit
  TIMEOUT 60)

# The samples' screen-aligned level packing for x264 (issue 16), with the real encoder and decoder.
gazecast_add_test(test_remote_levels
  SOURCES test_remote_levels.cpp
  LIBS gazecast::client
  LABELS unit
  TIMEOUT 60)

# The remote session as processes: gazecast-server --remote, gazecast-client, gazecast-relay.
gazecast_add_test(test_remote_cli
  SOURCES test_remote_cli.cpp
  LIBS gazecast::client nlohmann_json::nlohmann_json
  LABELS integration
  TIMEOUT 300)
add_dependencies(test_remote_cli gazecast-server gazecast-client gazecast-relay)

gazecast_add_test(test_wall_unit
  SOURCES test_wall_unit.cpp
  LIBS gazecast::client
  LABELS unit
  TIMEOUT 60)

# Real processes on loopback (gazecast-server, mpirun ... gazecast-wall, ffmpeg).
gazecast_add_test(test_wall_mpi
  SOURCES test_wall_mpi.cpp
  LIBS gazecast::client
  LABELS mpi
  TIMEOUT 120)
add_dependencies(test_wall_mpi gazecast-server gazecast-wall)
# gazecast_add_test hands its LABELS to gtest_discover_tests unescaped, so only the first of
# several survives; these tests also carry "integration", set once ctest has discovered them.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/wall_mpi_labels.cmake
  "if(DEFINED test_wall_mpi_TESTS)\n  set_tests_properties(\${test_wall_mpi_TESTS} PROPERTIES LABELS \"mpi;integration\")\nendif()\n")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/wall_mpi_labels.cmake)

gazecast_add_test(test_wall_interop
  SOURCES test_wall_interop.cpp
  LIBS gazecast::client
  LABELS interop
  TIMEOUT 60)
add_dependencies(test_wall_interop gazecast-server)

# Network and peer faults: server -> gazecast-relay -> mpirun gazecast-wall, killed and
# restarted peers (real processes and sockets on loopback).
gazecast_add_test(test_wall_faults
  SOURCES test_wall_faults.cpp
  LIBS gazecast::client
  LABELS fault
  TIMEOUT 120)
add_dependencies(test_wall_faults gazecast-server gazecast-wall gazecast-relay)

# The back channel's defences and FEC without sockets (keys, tags, replay window, budgets,
# region sanity; parity encode and repair, its SDP form).
gazecast_add_test(test_back_channel_auth
  SOURCES test_back_channel_auth.cpp
  LIBS gazecast::protocol
  LABELS unit
  TIMEOUT 60)
gazecast_add_test(test_fec_unit
  SOURCES test_fec_unit.cpp
  LIBS gazecast::protocol
  LABELS unit
  TIMEOUT 60)

# The whole pipeline: mpirun gazecast-server rendering a volume on lavapipe (K = 1 and 2 ranks),
# mpirun gazecast-wall, the stitched wall picture against an in-process full-size render; and
# the server's failures (missing volume, broken camera path, a killed rank).
gazecast_add_test(test_pipeline_mpi
  SOURCES test_pipeline_mpi.cpp
  LIBS gazecast::client
  LABELS mpi
  TIMEOUT 180)
add_dependencies(test_pipeline_mpi gazecast-server gazecast-wall)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/pipeline_mpi_labels.cmake
  "if(DEFINED test_pipeline_mpi_TESTS)\n  set_tests_properties(\${test_pipeline_mpi_TESTS} PROPERTIES LABELS \"mpi;gpu;integration\")\nendif()\n")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/pipeline_mpi_labels.cmake)

gazecast_add_test(test_pipeline_unit
  SOURCES test_pipeline_unit.cpp
  LIBS gazecast::client gazecast::renderer
  LABELS gpu
  TIMEOUT 60)

# The back channel under attack against a real gazecast-server (forged, replayed, altered,
# wrong-source messages; a NACK flood against the retransmission budget; the insecure control).
gazecast_add_test(test_back_channel_security
  SOURCES test_back_channel_security.cpp
  LIBS gazecast::client
  LABELS fault
  TIMEOUT 120)
add_dependencies(test_back_channel_security gazecast-server)

# FEC on a link with delay: server --fec -> relay (20 ms RTT, 5 % loss) -> 3-node wall.
gazecast_add_test(test_fec_wall
  SOURCES test_fec_wall.cpp
  LIBS gazecast::client
  LABELS fault
  TIMEOUT 120)
add_dependencies(test_fec_wall gazecast-server gazecast-wall gazecast-relay)
