# Tests of the encoder module (label them: unit, gpu, mpi, integration, interop, fault, slow).
gazecast_add_test(test_encoder SOURCES test_encoder.cpp LIBS gazecast::encoder LABELS unit TIMEOUT 120)
gazecast_add_test(test_encoder_interop SOURCES test_encoder_interop.cpp LIBS gazecast::encoder
                  LABELS interop TIMEOUT 120)
