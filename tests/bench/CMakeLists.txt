# Runs the built gazecast-bench (render, stream, wall) at tiny sizes and checks the invariants of
# its reports (ratios from the same run, fractions in 0..1, bytes, latency stages).
gazecast_add_test(test_bench_invariants
  SOURCES test_bench_invariants.cpp
  LIBS nlohmann_json::nlohmann_json
  LABELS integration)
add_dependencies(test_bench_invariants gazecast-bench gazecast-server gazecast-wall)

# gazecast-bench remote at 128x128 (issue 16): the issue's JSON contract and sane numbers.
gazecast_add_test(test_bench_remote
  SOURCES test_bench_remote.cpp
  LIBS gazecast::common nlohmann_json::nlohmann_json
  LABELS integration
  TIMEOUT 300)
add_dependencies(test_bench_remote gazecast-bench)
