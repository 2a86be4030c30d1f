"""Numba kernels (private). Contiguous arrays in, arrays and status codes out.

Nothing here imports the rest of granograph but the buffer pool
(``granograph._pool``); the public wrappers validate input, call a kernel
and turn its status code into a clear exception. Kernels with large outputs
or scratch come as a thin Python function that takes them from the pool
(reused buffers, no fresh pages; numba's runtime would ask the system for
new memory on every call) and an ``_*_into`` kernel that fills them.
"""
