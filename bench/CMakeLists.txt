# gazecast-bench: one executable, one subcommand per benchmark (render, stream, wall, adapt, peer, remote,
# qp-detail). Each subcommand lives in its own file (bench_<name>.cpp) and registers itself in main.cpp.
add_executable(gazecast-bench main.cpp bench_render.cpp bench_stream.cpp bench_wall.cpp bench_adapt.cpp bench_peer.cpp
  bench_qp_detail.cpp bench_remote.cpp)
# bench adapt replays the shipped interaction sequences by default.
target_compile_definitions(gazecast-bench PRIVATE GAZECAST_SEQUENCES_DIR="${PROJECT_SOURCE_DIR}/renderer/sequences")
# bench peer finds scripts/vtk_peer.py (its VTK driver) in the source tree unless --vtk-script says.
target_compile_definitions(gazecast-bench PRIVATE GAZECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(gazecast-bench PRIVATE
  gazecast::common gazecast::foveation gazecast::gaze_sim gazecast::stippling gazecast::renderer
  gazecast::foveated gazecast::encoder gazecast::client gazecast::warnings)
