# Filled in by the render work: one library, mm_render, with its public header under include/multimesh/render/.
