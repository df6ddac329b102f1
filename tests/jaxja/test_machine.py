"""Where a result comes from: the code version each run records (machines.jsonl) and each
report names, with the commit only where the package runs from its own checkout."""

from __future__ import annotations

import pathlib
import subprocess
from importlib.metadata import version

import pytest

from jaxja.run import machine


def _git(repo: pathlib.Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


@pytest.fixture
def checkout(tmp_path: pathlib.Path) -> pathlib.Path:
    """A git repository with one commit holding jaxja/run/machine.py."""
    repo = tmp_path / "repo"
    (repo / "jaxja" / "run").mkdir(parents=True)
    (repo / "jaxja" / "run" / "machine.py").write_text("# a copy\n")
    _git(repo, "init", "-q")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "add", ".")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    return repo


def test_a_checkout_names_its_commit_and_its_uncommitted_changes(checkout, monkeypatch):
    monkeypatch.setattr(machine, "__file__", str(checkout / "jaxja" / "run" / "machine.py"))
    commit = _git(checkout, "rev-parse", "--short", "HEAD")
    assert machine.code_version() == f"{version('jaxja')}+{commit}"
    (checkout / "jaxja" / "run" / "machine.py").write_text("# changed\n")
    assert machine.code_version() == f"{version('jaxja')}+{commit}+dirty"


def test_an_installed_copy_inside_another_repository_claims_no_commit(checkout, monkeypatch):
    """A virtual environment inside some checkout: that checkout's commit is not the code's."""
    site = checkout / "venv" / "site-packages" / "jaxja" / "run"
    site.mkdir(parents=True)
    monkeypatch.setattr(machine, "__file__", str(site / "machine.py"))
    assert machine.code_version() == version("jaxja")


def test_without_git_the_version_alone(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # no git on the path
    assert machine.code_version() == version("jaxja")
