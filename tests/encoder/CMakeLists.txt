# Tests of the encoder module (label them: unit, gpu, mpi, integration, interop, fault, slow).
