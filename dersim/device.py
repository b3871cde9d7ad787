"""Warp's start-up, quiet on a machine without a GPU.

Warp's native library prints "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver" on
stderr when it starts where no CUDA driver is installed. dersim runs on the CPU, so on such a machine
that line only alarms the user: ``init_warp`` starts Warp with its own messages off and, when no CUDA
driver library can be found, with the native library's stderr (file descriptor 2) held back during the
start. Where a driver exists, its warnings (an old driver, a broken install) still show.
"""

from __future__ import annotations

import ctypes.util
import os
import sys


def cuda_driver_present() -> bool:
    """Whether the CUDA driver library (libcuda / nvcuda) can be found on this machine."""
    return ctypes.util.find_library("cuda") is not None or ctypes.util.find_library("nvcuda") is not None


def init_warp() -> None:
    """Start Warp once (no-op when started): quiet, and without the no-GPU warning."""
    import warp as wp

    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)  # no banner or module-load lines
    if cuda_driver_present():
        wp.init()
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
