"""Numba kernels (private). Contiguous arrays in, arrays and status codes out.

Nothing here imports the rest of granograph; the public wrappers validate
input, call a kernel and turn its status code into a clear exception.
Kernels with large outputs come as a thin numpy function that allocates them
(numpy asks for transparent huge pages, numba's runtime does not) and an
``_*_into`` kernel that fills them.
"""
