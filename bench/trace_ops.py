"""Where one gradient step's time goes, op by op (the per-op tables in bench/README.md).

    python bench/trace_ops.py                          # PPO ja and MADDPG on the small config
    python bench/trace_ops.py --configs paper --methods ja

One gradient step, jitted alone: PPO's `loss_grads` on the update's first minibatch, or
MADDPG's `train_step` on a batch from a replay buffer filled by its own rollouts. After a
warm-up it is timed (best of --repeats), then traced three times with `jax.profiler`; every
XLA op's time in the trace is summed (over both threads, so the total exceeds the wall time
when ops overlap) and put in a class by its HLO name and metadata:

* first layer matmuls / patches: ops under a `conv` scope (the 3x3 patches and their matmul);
* other matmuls: every other dot (keys and values, scalar FC, LSTM input, heads);
* time scan: the `while` loops (the recurrent part; their ops are not listed apart);
* layout: transposes and copies; elementwise/other: everything else (ReLU masks, selects,
  concatenations, the loss).
Each class is split into forward and backward (`transpose(` in the op's name: JAX's
reverse mode). Writes bench/results/trace_ops.json.
"""

from __future__ import annotations

import argparse
import collections
import functools
import glob
import gzip
import json
import os
import re
import tempfile
from pathlib import Path

import jax
from machine import machine  # bench/machine.py (scripts run from bench/)
from profile_update import best_of, update_inputs
from train_throughput import CONFIGS, make_config

from jaxja.config.compiler import jit

RESULTS = Path(__file__).parent / "results" / "trace_ops.json"
SKIP = ("ThunkExecutor", "$", "Slinky", "PjitFunction", "CommonPjRt")


def ppo_step(name: str, method: str):
    """(jitted loss_grads, its arguments)."""
    from jaxja.algos.hparams import settings
    from jaxja.algos.ppo import loss_grads

    inp = update_inputs(name, method)
    step = jit(functools.partial(loss_grads, inp.learner.agents.model, inp.cfg, settings(inp.cfg)))
    return step, (inp.state.params, inp.minibatch)


def maddpg_step(name: str, _method: str):
    """(jitted train_step on a filled buffer, its arguments)."""
    from jaxja.algos import maddpg
    from jaxja.algos.hparams import settings
    from jaxja.algos.learner import training_env

    cfg = make_config(name, "maddpg", quick=False)
    learner = maddpg.make_maddpg(cfg)
    nets = maddpg.make_nets(learner.config, learner.agents, settings(learner.config))
    collect = jit(functools.partial(maddpg.collect_and_store, nets,
                                        training_env(learner.env), learner.config))
    state = jit(learner.init)(jax.random.PRNGKey(0))
    while int(state.buffer.size) < cfg.maddpg.batch_size:
        state, _ = collect(state)
    step = jit(lambda st, buf, key: maddpg.train_step(nets, learner.config, st, buf, key))
    return step, (state._replace(buffer=None), state.buffer, jax.random.PRNGKey(1))


def op_class(name: str, op_name: str) -> str:
    kind = name.split(".")[0]
    is_dot = kind.startswith("ynn") or kind in ("dot", "custom-call")
    if kind == "while":
        part = "time scan"
    elif "/conv/" in op_name:
        part = "first layer matmuls" if is_dot else "first layer patches"
    elif is_dot:
        part = "other matmuls"
    elif "transpose" in kind or "copy" in kind:
        part = "layout (transpose, copy)"
    else:
        part = "elementwise and other"
    return f"{part}, {'backward' if 'transpose(' in op_name else 'forward'}"


def op_metadata(hlo_text: str) -> dict[str, str]:
    """HLO instruction name -> its metadata op_name (JAX's scope path)."""
    meta = {}
    for m in re.finditer(r"^\s*(?:ROOT )?%([\w.-]+) = .*?op_name=\"([^\"]+)\"", hlo_text,
                         re.MULTILINE):
        meta.setdefault(m.group(1), m.group(2))
    return meta


def trace(step, args, repeats: int) -> dict:
    best = best_of(step, args, repeats)
    calls = 3
    with tempfile.TemporaryDirectory() as out:
        jax.profiler.start_trace(out)
        for _ in range(calls):
            jax.block_until_ready(step(*args))
        jax.profiler.stop_trace()
        path = sorted(glob.glob(f"{out}/plugins/profile/*/*.trace.json.gz"))[-1]
        events = json.load(gzip.open(path))["traceEvents"]
    meta = op_metadata(step.lower(*args).compile().as_text())
    ms, layout = collections.defaultdict(float), collections.defaultdict(float)
    for e in events:
        if e.get("ph") == "X" and not e["name"].startswith(SKIP):
            part = op_class(e["name"], meta.get(e["name"], ""))
            ms[part] += e["dur"] / 1e3 / calls
            if part.startswith("layout"):  # by JAX scope: which code makes the layout ops
                layout[meta.get(e["name"], e["name"])] += e["dur"] / 1e3 / calls
    top = dict(sorted(layout.items(), key=lambda kv: -kv[1])[:8])
    return {"step_ms": best * 1e3, "op_ms": dict(sorted(ms.items(), key=lambda kv: -kv[1])),
            "layout_top": top}


def print_table(rec: dict) -> None:
    total = sum(rec["op_ms"].values())
    print(f"\n{rec['config']} {rec['method']}: one gradient step {rec['step_ms']:.1f} ms wall, "
          f"{total:.1f} ms of op time")
    print("| part | op ms | share |\n|---|---|---|")
    for part, ms in rec["op_ms"].items():
        print(f"| {part} | {ms:.1f} | {100 * ms / total:.0f}% |")
    print("\nthe largest layout ops, by JAX scope:")
    for scope, ms in rec["layout_top"].items():
        print(f"  {ms:6.1f} ms  {scope[-110:]}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--configs", nargs="+", default=["small"], choices=list(CONFIGS))
    p.add_argument("--methods", nargs="+", default=["ja", "maddpg"],
                   choices=("ippo", "attention", "ja", "maddpg"))
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", default=str(RESULTS))
    args = p.parse_args()
    load = os.getloadavg()[0]
    records = []
    for name in args.configs:
        for method in args.methods:
            make = maddpg_step if method == "maddpg" else ppo_step
            rec = {"config": name, "method": method, **trace(*make(name, method), args.repeats)}
            print_table(rec)
            records.append(rec)
    print(f"\nload {load:.1f} before, {os.getloadavg()[0]:.1f} after")
    Path(args.json).write_text(json.dumps({"records": records, "load_before": load,
                                           "machine": machine()}, indent=1))


if __name__ == "__main__":
    main()
