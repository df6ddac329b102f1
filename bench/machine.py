"""The machine a benchmark ran on, recorded with every figure (shared by the bench scripts)."""

import os
import platform

import jax
import jaxlib
import numpy as np


def machine() -> dict:
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")),
                       cpu)
    except OSError:
        pass
    dev = jax.devices()[0]
    return {
        "nproc": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
        else os.cpu_count(),
        "cpu_count": os.cpu_count(), "cpu": cpu,
        "jax": jax.__version__, "jaxlib": jaxlib.__version__,
        "backend": jax.default_backend(), "device": dev.device_kind,
        "num_devices": jax.device_count(), "platform": platform.platform(),
        "python": platform.python_version(), "numpy": np.__version__,
    }
