#pragma once
// MM_AVX2_CLONES: one copy of a function per instruction set (AVX2 and the baseline), picked when
// the library loads (GCC's target_clones, an IFUNC). ThreadSanitizer builds compile the baseline
// copy alone: GCC instruments the IFUNC resolver, which the loader runs before TSan's runtime is
// up (test_tsdf crashed while libmm_tsdf.so was being relocated). The copies compute the same:
// the AVX2 one has no FMA contraction.

#if defined(__SANITIZE_THREAD__)
#define MM_AVX2_CLONES
#else
#define MM_AVX2_CLONES __attribute__((target_clones("avx2", "default")))
#endif
