"""docs/environments.md's adapter loops run as written, each in a fresh interpreter (so the
Gymnasium ids must come from the loop's own `gymnasium.make("MODULE:ID")`), and `import
jaxja_envs` alone registers nothing with Gymnasium."""

import pathlib
import re
import subprocess
import sys

import pytest

DOC = pathlib.Path(__file__).resolve().parents[2] / "docs" / "environments.md"
LOOPS = dict(re.findall(r"<!-- loop:(\w+) -->\n```python\n(.*?)```", DOC.read_text(), re.S))


def test_every_adapter_has_a_loop():
    assert sorted(LOOPS) == ["gymnasium", "jaxmarl", "pettingzoo"]


@pytest.mark.parametrize("library", sorted(LOOPS))
def test_the_loop_runs_as_written(library):
    if library != "jaxmarl":  # the JaxMARL adapter runs without jaxmarl
        pytest.importorskip(library)
    proc = subprocess.run([sys.executable, "-c", LOOPS[library]], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_importing_the_environments_registers_nothing_with_gymnasium():
    pytest.importorskip("gymnasium")
    script = ("import gymnasium, jaxja_envs\n"
              "assert not [i for i in gymnasium.registry if i.startswith('jaxja/')]\n"
              "import jaxja_envs.adapters.gymnasium\n"
              "assert 'jaxja/Empty-8x8-v0' in gymnasium.registry\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
