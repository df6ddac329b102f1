"""Placing a run's seeds on devices: a 1-D mesh over the seed axis (`NamedSharding`), one
compiled program whose seeds XLA partitions across the devices (no pmap)."""

from __future__ import annotations

import math

import jax
from jax.sharding import NamedSharding, PartitionSpec


def seed_devices(num_seeds: int, devices: int | None = None) -> int:
    """How many local devices the seeds are split over: `devices`, or (None) all local
    devices when the seeds divide evenly over them, else the most that do."""
    available = jax.local_device_count()
    if devices is None:
        return math.gcd(num_seeds, available)
    if not 1 <= devices <= available:
        raise ValueError(f"--devices {devices}: this process has {available} "
                         f"{jax.default_backend()} device(s); use 1..{available}")
    if num_seeds % devices:
        fits = [d for d in range(1, available + 1) if num_seeds % d == 0]
        raise ValueError(f"{num_seeds} seeds do not divide evenly over {devices} devices: "
                         f"use --seeds a multiple of {devices}, or --devices one of {fits}")
    return devices


def seed_sharding(num_devices: int) -> NamedSharding:
    """Leading (seed) axis split over the first `num_devices` local devices."""
    # Auto axes: XLA propagates the split through the vmapped program (Explicit axes would
    # put the sharding in every array's type and reject reshapes across it).
    mesh = jax.make_mesh((num_devices,), ("seed",), devices=jax.local_devices()[:num_devices],
                         axis_types=(jax.sharding.AxisType.Auto,))
    return NamedSharding(mesh, PartitionSpec("seed"))
