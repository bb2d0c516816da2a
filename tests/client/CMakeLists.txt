# Tests of the client module (label them: unit, gpu, mpi, integration, interop, fault, slow).
