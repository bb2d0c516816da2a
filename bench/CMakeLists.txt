# gazecast-bench: one executable, one subcommand per benchmark (render, stream, wall). Each
# subcommand lives in its own file (bench_<name>.cpp) and registers itself in main.cpp.
add_executable(gazecast-bench main.cpp bench_render.cpp bench_stream.cpp bench_wall.cpp)
target_link_libraries(gazecast-bench PRIVATE
  gazecast::common gazecast::foveation gazecast::gaze_sim gazecast::stippling gazecast::renderer
  gazecast::foveated gazecast::encoder gazecast::client gazecast::warnings)
