"""The machine a benchmark ran on, recorded with every figure (shared by the bench scripts)."""

from jaxja.run.machine import checkout_commit, machine

__all__ = ["checkout_commit", "machine"]
