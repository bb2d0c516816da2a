# Tests of the gaze_sim module (label them: unit, gpu, mpi, integration, interop, fault, slow).
