# Filled in by the meshing work: one library, mm_meshing, with its public header under include/multimesh/meshing/.
