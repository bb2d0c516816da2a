gazecast_add_test(test_foveation SOURCES test_foveation.cpp LIBS gazecast::foveation LABELS unit)
