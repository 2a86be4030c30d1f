"""Scratch arrays of the kernels, carved from one numpy allocation.

NumPy asks the system for transparent huge pages for allocations of 4 MiB and
more; numba's runtime, and numpy for smaller arrays, get 4 KiB pages. At
N ~ 1e5 - 1e6 grains the kernels' per-grain scratch arrays are 1 - 4 MiB
each, so taking them as views of one block turns thousands of page faults
per call (memory the C allocator gave back to the system in between) into a
few.
"""
import numpy as np


def scratch(dtype, *sizes):
    """Views of one uninitialised ``dtype`` allocation, of the given lengths, in order."""
    buf = np.empty(int(sum(sizes)), dtype)
    out = []
    a = 0
    for s in sizes:
        out.append(buf[a:a + s])
        a += s
    return out
