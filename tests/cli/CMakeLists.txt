# Bad input end to end: every gazecast-* executable given a missing file, an unknown flag, a
# corrupted file or an out-of-range value (label fault).
gazecast_add_test(test_cli_faults SOURCES test_cli_faults.cpp LABELS fault TIMEOUT 120)
add_dependencies(test_cli_faults gazecast-foveation gazecast-gaze gazecast-stipple gazecast-render gazecast-view
                 gazecast-server gazecast-wall gazecast-bench)
