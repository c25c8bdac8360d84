// Heap settings (heap.h).

#include "multimesh/data/heap.h"

#include <cstdlib>  // defines __GLIBC__ with glibc

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace mm {

void keep_freed_heap_for_reuse() {
#if defined(__GLIBC__)
  // Both or neither: setting either one turns off glibc's dynamic mmap threshold, and the trim
  // threshold alone would leave it at 128 KB, every frame buffer mapped and unmapped.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
#endif
}

}  // namespace mm
