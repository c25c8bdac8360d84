# Filled in by the deform work: one library, mm_deform, with its public header under include/multimesh/deform/.
