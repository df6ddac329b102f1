"""The machine a benchmark ran on, recorded with every figure (shared by the bench scripts)."""

from jaxja.run.machine import machine

__all__ = ["machine"]
