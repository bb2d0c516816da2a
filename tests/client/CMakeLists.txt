gazecast_add_test(test_protocol
  SOURCES test_protocol.cpp
  LIBS gazecast::protocol
  LABELS unit
  TIMEOUT 60)
