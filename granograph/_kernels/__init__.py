"""Numba kernels (private). Contiguous arrays in, arrays and status codes out.

Nothing here imports the rest of granograph; the public wrappers validate
input, call a kernel and turn its status code into a clear exception.
"""
