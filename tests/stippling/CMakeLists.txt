# Tests of the stippling module (label them: unit, gpu, mpi, integration, interop, fault, slow).
