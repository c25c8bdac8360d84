#pragma once
// Process-wide heap settings, for a program's main() to call once, first.

namespace mm {

/// Makes glibc's malloc keep freed memory of up to 32 MB allocations for reuse instead of giving
/// it back to the kernel. Every frame allocates and frees a few MB (file bytes, decoded images,
/// scratch); with glibc's defaults, a free that leaves more than twice the (dynamic) mmap
/// threshold at the top of the heap returns it, and the next frame faults every page in again.
/// On 640 x 480 frames that was 2.3 of 7.5 ms of reading each one (page faults cost about 1.6 us
/// each on the machine measured). Larger allocations (meshes, grids) are still mapped and
/// unmapped on their own, and free memory above 64 MB at the top of a heap is still returned.
/// Does nothing with another C library.
void keep_freed_heap_for_reuse();

}  // namespace mm
