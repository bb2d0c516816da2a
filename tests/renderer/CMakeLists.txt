# Tests of the renderer module (label them: unit, gpu, mpi, integration, interop, fault, slow).
