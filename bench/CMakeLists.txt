# gazecast-bench: one executable, one subcommand per benchmark (render, stream, wall, adapt, peer, remote,
# qp-detail). Each subcommand lives in its own file (bench_<name>.cpp) and registers itself in main.cpp.
# The git commit the binary is built from (the reports' "commit"): rewritten at every build, and only
# when it changed (bench/build_commit.cmake), so the same commit recompiles nothing.
set(GAZECAST_BUILD_COMMIT_CPP ${CMAKE_CURRENT_BINARY_DIR}/build_commit.cpp)
add_custom_target(gazecast_build_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/build_commit.cpp.in
          -DOUT=${GAZECAST_BUILD_COMMIT_CPP} -P ${CMAKE_CURRENT_SOURCE_DIR}/build_commit.cmake
  BYPRODUCTS ${GAZECAST_BUILD_COMMIT_CPP}
  COMMENT "gazecast-bench: the git commit it is built from"
  VERBATIM)
add_executable(gazecast-bench main.cpp bench_render.cpp bench_stream.cpp bench_wall.cpp bench_adapt.cpp bench_peer.cpp
  bench_qp_detail.cpp bench_remote.cpp ${GAZECAST_BUILD_COMMIT_CPP})
add_dependencies(gazecast-bench gazecast_build_commit)
target_include_directories(gazecast-bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# bench adapt replays the shipped interaction sequences by default.
target_compile_definitions(gazecast-bench PRIVATE GAZECAST_SEQUENCES_DIR="${PROJECT_SOURCE_DIR}/renderer/sequences")
# bench peer finds scripts/vtk_peer.py (its VTK driver) in the source tree unless --vtk-script says.
target_compile_definitions(gazecast-bench PRIVATE GAZECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(gazecast-bench PRIVATE
  gazecast::common gazecast::foveation gazecast::gaze_sim gazecast::stippling gazecast::renderer
  gazecast::foveated gazecast::encoder gazecast::client gazecast::warnings)
