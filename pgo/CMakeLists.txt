# Filled in by the pgo work: one library, mm_pgo, with its public header under include/multimesh/pgo/.
