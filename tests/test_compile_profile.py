"""The suite's compile profile (tests/compile_profile.py): JAX's events are counted per test
and program, and the summary adds them up."""

import json

import jax
import jax.numpy as jnp

from tests import compile_profile


def test_jax_events_are_counted_per_test_and_program(monkeypatch):
    monkeypatch.setattr(compile_profile, "_seconds", compile_profile.collections.Counter())
    monkeypatch.setitem(compile_profile._current, "test", "t::a")
    jax.jit(lambda x: jnp.sin(x) * 3.0).lower(jnp.ones(7)).compile()
    kinds = {(k, test) for test, k, _ in compile_profile._seconds}
    assert {("trace", "t::a"), ("lower", "t::a"), ("compile", "t::a")} <= kinds
    # the cache's saving is negative where reading the program took longer than compiling it
    assert all(s >= 0 for (_, k, _), s in compile_profile._seconds.items() if k != "cache_saved")
    assert compile_profile._seconds[("t::a", "programs", "jit(<lambda>)")] == 1


def test_the_summary_adds_the_workers_rows(tmp_path):
    rows = [dict(test="t::a", kind="trace", program="chunk", seconds=2.0),
            dict(test="t::a", kind="wall", program="", seconds=5.0),
            dict(test="t::b", kind="trace", program="init", seconds=1.5)]
    for i, row in enumerate(rows):
        (tmp_path / f"gw{i}.jsonl").write_text(json.dumps(row) + "\n")
    text = compile_profile.summary(tmp_path)
    assert text.splitlines()[0] == "over all tests: trace 4 s, wall 5 s"
    assert "5.0 s  (trace   2.0," in text.splitlines()[1] and "t::a" in text
    assert "for   0 programs)" in text.splitlines()[1]
