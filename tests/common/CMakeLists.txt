gazecast_add_test(test_common SOURCES test_common.cpp LIBS gazecast::common LABELS unit)
