# Tests of the renderer module (label them: unit, gpu, mpi, integration, interop, fault, slow).
# Test suites are named renderer_* so `ctest -R renderer` selects them. One label per target:
# gazecast_add_test passes LABELS unquoted to the discovered tests, so a second label would be
# read as a property name.
gazecast_add_test(test_renderer_unit
  SOURCES test_renderer_volume.cpp
  LIBS gazecast::renderer
  LABELS unit)

gazecast_add_test(test_renderer_gpu
  SOURCES test_renderer_gpu.cpp reference_raycaster.cpp
  LIBS gazecast::renderer
  LABELS gpu
  TIMEOUT 600)

gazecast_add_test(test_renderer_window
  SOURCES test_renderer_window.cpp
  LIBS gazecast::renderer
  LABELS integration
  TIMEOUT 300)

# `cmake --build --target test_renderer` builds all of them.
add_custom_target(test_renderer DEPENDS test_renderer_unit test_renderer_gpu test_renderer_window)

gazecast_add_test(test_renderer_cli
  SOURCES test_renderer_cli.cpp
  LIBS gazecast::common
  LABELS integration
  TIMEOUT 300)
add_dependencies(test_renderer_cli gazecast-render)
add_dependencies(test_renderer test_renderer_cli)

# Camera paths / interaction sequences (issue 15): parser, interpolation, writer, shipped files.
gazecast_add_test(test_camera_path
  SOURCES test_camera_path.cpp
  LIBS gazecast::renderer
  LABELS unit)
add_dependencies(test_renderer test_camera_path)

# Frame-time adaption (issue 15): KRLS, the cost model's probe march, the controller on a
# simulated cost model (no GPU).
gazecast_add_test(test_adapt
  SOURCES test_adapt.cpp
  LIBS gazecast::renderer
  LABELS unit)
add_dependencies(test_renderer test_adapt)

# --realtime (issue 15): the SCHED_FIFO request, its inheritance by later threads, its errors.
gazecast_add_test(test_adapt_realtime
  SOURCES test_adapt_realtime.cpp
  LIBS gazecast::renderer Threads::Threads
  LABELS unit)
add_dependencies(test_renderer test_adapt_realtime)

# gazecast-bench peer (issue 19): VTK beside gazecast at 128x128 on two boxes; needs python3-vtk9 and Xvfb.
gazecast_add_test(test_bench_peer
  SOURCES test_bench_peer.cpp
  LIBS nlohmann_json::nlohmann_json
  LABELS integration
  TIMEOUT 300)
add_dependencies(test_bench_peer gazecast-bench)
