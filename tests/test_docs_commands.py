"""Every command the docs show parses with the program's own argument parser (nothing runs):
an unknown flag or a missing required one in README.md, docs/*.md or bench/README.md fails
here, naming the file and line."""

from __future__ import annotations

import argparse
import pathlib
import re
import runpy
import shlex
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", ROOT / "bench" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# a command starts at one of these and runs to the end of its code span, line or `&&`
START = re.compile(r"(?:python3? -m jaxja_envs|python3? -m jaxja|(?<![\w/.-])jaxja(?:-envs)?"
                   r"|python3? bench/[\w/]+\.py)(?= |$)")


def commands(text: str) -> list[tuple[int, str]]:
    """(line number, command) for every command in a page's code blocks and code spans."""
    found = []
    lines = text.replace("\\\n", " ").splitlines()  # a continued line is one command
    in_block = False
    for number, line in enumerate(lines, 1):
        if line.lstrip().startswith("```"):
            in_block = not in_block
            continue
        spans = [line.split("#")[0]] if in_block else re.findall(r"`([^`]+)`", line)
        for span in spans:
            for part in re.split(r"&&|;|\|", span):
                m = START.search(part)
                # the command starts the span; in prose, a name without flags is a mention
                if m and not part[:m.start()].strip() and (in_block or " --" in part):
                    found.append((number, part[m.start():].strip()))
    return found


def _parse_jaxja(argv: list[str]) -> None:
    from jaxja.cli.commands import _parser

    _parser().parse_args(argv)


def _parse_envs(argv: list[str]) -> None:
    from jaxja_envs.cli import build_parser

    build_parser().parse_args(argv)


class _Parsed(Exception):
    pass


def _parse_bench(script: str, argv: list[str], monkeypatch) -> None:
    """Run the bench script up to its parse_args, which raises _Parsed on success."""
    original = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, args=None, namespace=None):
        original(self, args, namespace)
        raise _Parsed

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    monkeypatch.setattr(sys, "argv", [script, *argv])
    monkeypatch.syspath_prepend(str(ROOT / "bench"))
    with pytest.raises(_Parsed):
        runpy.run_path(str(ROOT / script), run_name="__main__")


def all_commands() -> list[tuple[str, int, str]]:
    return [(str(page.relative_to(ROOT)), n, cmd) for page in PAGES
            for n, cmd in commands(page.read_text())]


def test_the_docs_show_commands():
    found = all_commands()
    assert len(found) > 50
    assert any(cmd.startswith("python3 -m jaxja train") for _, _, cmd in found)


@pytest.mark.parametrize("page,line,command", all_commands(),
                         ids=[f"{page}:{line}" for page, line, _ in all_commands()])
def test_a_documented_command_parses(page, line, command, monkeypatch, capsys):
    words = shlex.split(command)
    if "..." in words:
        pytest.skip("an elided command")
    while words[0] in ("python", "python3", "-m"):
        words = words[1:]
    try:
        if words[0] in ("jaxja", "jaxja-envs", "jaxja_envs"):
            (_parse_envs if words[0] != "jaxja" else _parse_jaxja)(words[1:])
        else:
            _parse_bench(words[0], words[1:], monkeypatch)
    except SystemExit as stop:
        if stop.code not in (0, None):  # --help exits 0
            pytest.fail(f"{page}:{line}: `{command}` does not parse: "
                        f"{capsys.readouterr().err.strip().splitlines()[-1]}")
