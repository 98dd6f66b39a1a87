#pragma once
/// The process heap set up for large buffers (frame sums, maps, particle arrays), once at start:
/// - buffers below 512 MB come from the heap, and freed ones stay there (no trim below 1 GB), so
///   the next buffer of the same size reuses touched pages instead of faulting in fresh ones;
/// - the next 448 MB of the heap are marked for transparent huge pages (madvise, the kernel's
///   "madvise" mode, Debian's default): a buffer there faults in 2 MB at a time instead of 4 kB.
///   In a VM a fault costs microseconds: the 4 kB faults of fresh sums and maps were a third of
///   an `xray invert`, and the DEM's particle arrays need fewer TLB entries. Nothing is committed
///   until it is used.
#include <cstddef>

namespace layerscope {

void tune_heap_for_large_buffers();

/// Faults in the next `bytes` (at most the marked 448 MB) of the heap from every OpenMP thread at
/// once, 2 MB pages shared out, then returns them to the heap: buffers carved from it later fault
/// nothing. A fresh page is zeroed by the thread that first writes it, and a buffer's
/// value-initialisation (std::vector's) writes it from one thread. Does nothing unless
/// tune_heap_for_large_buffers ran: an untuned heap would map the block and unmap it again.
void prefault_heap(std::size_t bytes);

}  // namespace layerscope
