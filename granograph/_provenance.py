"""Provenance: what a recorded result says about where it came from (the version, the libraries, the machine).

This module sits below everything that records a result (the generator's metadata, the study's calibration and
report, the CLI's ``--version``), so none of them imports the package top; it imports nothing of granograph.
"""
from __future__ import annotations

import os
import platform
from importlib.metadata import PackageNotFoundError, version as _version

__all__ = ["VERSION", "library_versions", "machine"]

try:
    VERSION = _version("granograph")
except PackageNotFoundError:  # running from a source tree without installation
    VERSION = "0.0.0+unknown"


def library_versions() -> dict:
    """The versions of granograph, Python, its libraries and the platform, as recorded in a report."""
    import matplotlib
    import networkx
    import numba
    import numpy as np
    import scipy
    import shapely

    return {"granograph": VERSION, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "networkx": networkx.__version__,
            "shapely": shapely.__version__, "matplotlib": matplotlib.__version__, "platform": platform.platform()}


def machine() -> dict:
    """What names this machine for a calibration: host, CPU model, cores, granograph version."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {"host": platform.node(), "cpu": cpu, "cores": os.cpu_count(), "granograph": VERSION}
