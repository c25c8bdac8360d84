# Filled in by the tsdf work: one library, mm_tsdf, with its public header under include/multimesh/tsdf/.
