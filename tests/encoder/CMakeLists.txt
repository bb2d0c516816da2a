# Tests of the encoder module (label them: unit, gpu, mpi, integration, interop, fault, slow).
gazecast_add_test(test_encoder SOURCES test_encoder.cpp LIBS gazecast::encoder LABELS unit TIMEOUT 120)
gazecast_add_test(test_prefilter SOURCES test_prefilter.cpp LIBS gazecast::encoder LABELS unit TIMEOUT 60)
gazecast_add_test(test_encoder_interop SOURCES test_encoder_interop.cpp LIBS gazecast::encoder
                  LABELS interop TIMEOUT 120)
gazecast_add_test(test_bench_stream SOURCES test_bench_stream.cpp LIBS gazecast::common LABELS integration TIMEOUT 300)
add_dependencies(test_bench_stream gazecast-bench)
