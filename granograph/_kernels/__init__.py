"""Numba kernels (private). Contiguous arrays in, arrays and status codes out.

Nothing here imports the rest of granograph; the public wrappers validate
input, call a kernel and turn its status code into a clear exception.
Kernels with large outputs or scratch come as a thin Python function that
allocates them with ``buf`` (an argument with numpy's ``empty`` and
``zeros``: numpy by default, ``granograph._pool`` from the package, which
reuses memory inside ``granograph.reuse_buffers``; numba's runtime would ask
the system for new memory on every call) and an ``_*_into`` kernel that
fills them.
"""
