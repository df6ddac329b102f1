"""The `jaxja` command (`jaxja.cli.commands`)."""

from jaxja.cli.commands import main

__all__ = ["main"]
