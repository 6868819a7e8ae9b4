"""The C heap of a process summarising logs, kept from one log to the next instead of handed back to the system.

A one-hour 300 Hz log allocates a few hundred MiB of numpy arrays of about 8 MiB each and Arrow buffers of the
CSV reader. With glibc's defaults each array is a fresh ``mmap`` until the first is freed, and the top of the heap
is handed back (trimmed) as soon as 2 such arrays are free; Arrow's own allocator (mimalloc) holds memory apart
from it. So every log faults its memory in again, zeroed by the kernel: about 70,000 page faults and 0.4-0.9 s of
system time per log measured, against 20,000 and under 0.1 s with the heap kept and Arrow allocating from it
(the first log of a process still faults its memory in once). :func:`kept_heap` keeps it for a run and hands it
back at the end. Elsewhere than glibc the heap is left alone.

Nothing is given its own ``mmap`` while the heap is kept, not even a block above the largest threshold glibc allows
(32 MiB on 64 bits), such as the 80 MB of a one-hour log's bytes: such a block, freed, would be handed back at once,
and the first log of a process then faulted in the memory of its filtered signals afresh instead of reusing it
(86,000 page faults for the first log against 67,000 measured; 0.25 s of system time against 0.18). Every process
summarising logs pays its first log, each archive worker too.

While logs are summarised numpy asks for no transparent huge pages: it advises them for every array of 4 MiB or
more, and where the kernel grants them only on such advice (``madvise``, Debian's default) each is compacted and
zeroed when first touched, 2 MiB at a time. That made the first log of a process take 0.3-0.4 s more system time
(0.8 s against 0.45 s measured), and the first log is paid by every worker; the logs after it, served from the
kept heap, ran no faster with them.
"""

from __future__ import annotations

import contextlib
import ctypes
import platform

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_M_MMAP_MAX = -4
#: glibc's default of ``M_MMAP_MAX``: the most blocks it gives their own ``mmap``.
DEFAULT_MMAP_MAX = 65536

#: Arrays up to this size come from the heap [bytes] (glibc's largest ``M_MMAP_THRESHOLD`` on 64 bits; its own
#: dynamic threshold would rise to the size of the largest array freed, up to this).
MMAP_THRESHOLD_BYTES = 32 * 2**20
#: Free memory at the top of the heap kept while a run lasts [bytes]: more than a log of a few hours needs.
KEPT_TRIM_BYTES = 2**31 - 2**20
#: Free memory at the top of the heap kept after a run [bytes] (twice the mmap threshold, as glibc sets it).
TRIM_AFTER_BYTES = 2 * MMAP_THRESHOLD_BYTES


def _libc():
    return ctypes.CDLL(None) if platform.libc_ver()[0] == "glibc" else None


def numpy_hugepages(enabled):
    """Whether numpy advises transparent huge pages for its large arrays from now on; returns the setting before
    (None, and nothing changed, for a numpy without the setting)."""
    try:
        from numpy._core.multiarray import _set_madvise_hugepage
    except ImportError:
        return None
    return bool(_set_madvise_hugepage(bool(enabled)))


def keep_heap():
    """Keep the heap of this process from now on, and Arrow's buffers in it, numpy asking for no huge pages; returns
    Arrow's allocator and numpy's huge page setting before.

    For a process that only summarises logs (an archive's worker); :func:`kept_heap` for one run of any process.
    """
    import pyarrow

    before = pyarrow.default_memory_pool(), numpy_hugepages(False)
    libc = _libc()
    if libc is not None and libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) \
            and libc.mallopt(_M_TRIM_THRESHOLD, KEPT_TRIM_BYTES) and libc.mallopt(_M_MMAP_MAX, 0):
        pyarrow.set_memory_pool(pyarrow.system_memory_pool())  # the same kept heap
    return before


@contextlib.contextmanager
def kept_heap():
    """The heap kept while the block runs; afterwards Arrow's allocator and numpy's huge page setting are those before
    and the memory the heap holds free is handed back (``malloc_trim``)."""
    import pyarrow

    pool, hugepages = keep_heap()
    try:
        yield
    finally:
        pyarrow.set_memory_pool(pool)
        if hugepages is not None:
            numpy_hugepages(hugepages)
        libc = _libc()
        if libc is not None:
            libc.mallopt(_M_MMAP_MAX, DEFAULT_MMAP_MAX)
            libc.mallopt(_M_TRIM_THRESHOLD, TRIM_AFTER_BYTES)
            libc.malloc_trim(0)
