gazecast_add_test(test_common SOURCES test_common.cpp LIBS gazecast::common LABELS unit)
gazecast_add_test(test_image_quality SOURCES test_image_quality.cpp LIBS gazecast::common LABELS unit)
