"""Training throughput: agent-steps/s, compile time, peak memory and GFLOP/s of one full update.

    python bench/train_throughput.py                               # everything (10-30 minutes)
    python bench/train_throughput.py --methods ja --configs small  # a subset
    python bench/train_throughput.py --quick                       # smoke run, tiny settings

One update is what training repeats: for PPO (ippo, attention, ja) `jaxja.algos.ppo.ppo_update`, a
rollout of rollout_len steps x num_envs auto-resetting envs, the joint-attention bonus, GAE and
num_epochs x num_minibatches gradient steps; for maddpg a rollout plus its gradient steps.
Each (config, method) runs in its own subprocess (the script re-invokes itself with --worker), so
the peak RSS (getrusage ru_maxrss) is that configuration's alone. In the subprocess:

* compile: `jit(update).lower(state).compile()`, timed apart;
* speed: one untimed call, then the best of --repeats calls (each fed the previous state);
  agent-steps/s = num_envs * rollout_len * num_agents / best seconds;
* the matmul ceiling in the same process: a jitted 1024x1024x1024 fp32 matmul, best of 5 taken
  before and after the update is timed, 2 n^3 flops (the higher of the two is reported);
* FLOPs per update, counted from XLA's cost analysis, which counts a while-loop body ONCE
  whatever its trip count (and a `cond` as its costlier branch). So:
      flops = rollout_len x cost(one rollout step) + epochs x minibatches x cost(one gradient)
  where one rollout step is `collect_trajectory` compiled for a learner with rollout_len=1 (its
  scans then run once), less the value-net run of the time-out `cond` (which XLA counts on every
  step but which runs about rollout_len / max_steps times per update, and is added back so), and
  one gradient is `loss_grads` compiled on minibatch-shaped inputs with the network's time
  scan fully unrolled (NetConfig.scan_unroll=True); plus one value-net run for the bootstrap
  value. GAE, the bonus and Adam are left out (about 2% of the update at rollout_len=1, less
  at the benchmark's rollout_len). GFLOP/s = flops / measured update seconds, where the
  measured update is the normal compiled one (with scans).
* for ja on the small config, also 1 vs --seeds seeds in one program
  (`jit(jax.vmap(update))` over states from `jax.vmap(learner.init)`), timed alternately in
  the same process, and the ratio time(seeds) / time(1).

MADDPG is timed through `chunk` with updates_per_chunk = 4
and one evaluation episode: update seconds = (chunk seconds - evaluation seconds, the evaluation
jitted and timed alone) / 4, and its FLOPs come from compiling `chunk` with rollout_len=1 for
num_envs N and 2N (the difference is one rollout step of N envs; the rest, less the evaluation,
is one gradient step): flops = rollout_len x step + gradient steps x gradient.

Every record carries the load average (the machine is shared: compare only figures from one
run) and the machine. See bench/README.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
from machine import machine  # bench/machine.py (scripts run from bench/)

from jaxja.config import PRESETS, preset
from jaxja.config.compiler import jit

DEFAULT_JSON = Path(__file__).resolve().parent / "results" / "train_throughput.json"
METHODS = ("ippo", "attention", "ja", "maddpg")
PPO_METHODS = ("ippo", "attention", "ja")
# The paper's network on the paper's 12x12 Meetup (3 agents), with a smaller batch than the
# paper's (32 envs x 128 steps, 4 x 4 minibatches) to stay affordable on 2 cores.
CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "paper": ("paper", dict(num_envs=8, rollout_len=32, num_epochs=4, num_minibatches=2)),
    "small": ("small", {}),  # the preset as shipped (on Meetup: 8x8, one-hot inputs, 64 envs)
    # the small preset as it was at f042a45 (6x6 Meetup, raw inputs, 32 envs x 32 steps): the
    # generic small settings without the Meetup ones, to compare the same work
    "small6raw": ("small", dict(PRESETS["small"])),
}
# --baseline REV: the config of REV's own bench that does the same work as ours ("small" is
# REV's small preset as REV shipped it: the same work only from 88c3003's parent on, where the
# Meetup small preset is already 8x8 with one-hot inputs; at f042a45 compare small6raw)
BASELINE_CONFIG = {"paper": "paper", "small6raw": "small", "small": "small"}
QUICK: dict[str, dict[str, Any]] = {
    "paper": dict(num_envs=4, rollout_len=4, num_epochs=1, num_minibatches=2),
    "small": dict(num_envs=8, rollout_len=8, num_epochs=1, num_minibatches=2),
}
QUICK["small6raw"] = QUICK["small"]
MADDPG_UPDATES_PER_CHUNK = 4
MATMUL_N = 1024
FLOPS_METHOD = (
    "XLA cost_analysis counts a loop body once: flops = rollout_len x cost(collect_trajectory "
    "compiled with rollout_len=1, less the time-out value-net cond branch, plus that branch x "
    "rollout_len/max_steps) + num_epochs x num_minibatches x cost(loss_grads on minibatch "
    "shapes with NetConfig.scan_unroll=True) + one bootstrap value-net run; GAE, bonus and "
    "Adam left out")
MADDPG_FLOPS_METHOD = (
    "MADDPG: chunk compiled with rollout_len=1 for num_envs N and 2N; "
    "step = f(2N) - f(N), gradient = f(N) - step - cost(evaluate); "
    "flops = rollout_len x step + gradient_steps x gradient")


# ----- small helpers -----------------------------------------------------------------------------
def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def flops_of(compiled: Any) -> float:
    cost = compiled.cost_analysis()
    if isinstance(cost, list | tuple):  # older JAX: one dict per computation
        cost = cost[0]
    return float(cost.get("flops", 0.0))


def shapes(tree: Any) -> Any:
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), tree)


def block(x: Any) -> Any:
    return jax.block_until_ready(x)


def matmul_gflops(repeats: int = 5) -> float:
    """GFLOP/s of a jitted n^3 fp32 matmul, best of `repeats`."""
    n = MATMUL_N
    ka, kb = jax.random.split(jax.random.PRNGKey(1))
    a = jax.random.normal(ka, (n, n), jnp.float32)
    b = jax.random.normal(kb, (n, n), jnp.float32)
    f = jit(jnp.matmul).lower(a, b).compile()
    block(f(a, b))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        block(f(a, b))
        best = min(best, time.perf_counter() - t0)
    return 2 * n**3 / best / 1e9


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def make_config(name: str, method: str, quick: bool):
    base, overrides = CONFIGS[name]
    overrides = {**overrides, **(QUICK[name] if quick else {})}
    cfg = preset(base, method=method, **overrides)
    return cfg.replace(eval_every=cfg.steps_per_update)  # one update per chunk (PPO never runs
    # chunk here; the value only has to pass validation)


def compile_timed(fn, *args, **jit_kw) -> tuple[Any, float, float]:
    t0 = time.perf_counter()
    lowered = jit(fn, **jit_kw).lower(*args)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    return compiled, t1 - t0, t2 - t0


def time_calls(step, state, repeats: int) -> tuple[Any, float, list[float]]:
    """One untimed call, then `repeats` timed ones, each fed the previous state."""
    t0 = time.perf_counter()
    state = block(step(state))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        state = block(step(state))
        times.append(time.perf_counter() - t0)
    return state, first, times


# ----- FLOPs -------------------------------------------------------------------------------------
def ppo_pieces(cfg):
    """(learner, update(state) -> (state, metrics), rollout(state), grad(params, batch)): the
    learner's update (its envs split over `cfg.env_devices` host devices) and the module-level
    functions of jaxja/algos/ppo.py wired as make_ppo wires them."""
    from jaxja.algos.hparams import settings
    from jaxja.algos.learner import training_env
    from jaxja.algos.ppo import collect_trajectory, loss_grads, make_ppo

    learner = make_ppo(cfg)
    env, agents, cfg = training_env(learner.env), learner.agents, learner.config
    hs = settings(cfg)
    return (learner, learner.update,
            lambda s: collect_trajectory(env, agents, cfg.rollout_len, s),
            lambda params, batch: loss_grads(agents.model, cfg, hs, params, batch))


def ppo_flops(cfg) -> dict:
    """FLOPs of one PPO update as described in the module docstring."""
    from jaxja.agents.io import add_time, agent_major
    from jaxja.algos.ppo import Batch

    key = jax.random.PRNGKey(0)
    N, T, E, M = cfg.num_envs, cfg.rollout_len, cfg.num_epochs, cfg.num_minibatches
    # One rollout step: the rollout with rollout_len=1.
    one, _, one_rollout, _ = ppo_pieces(cfg.replace(rollout_len=1, eval_every=N))
    st = jax.eval_shape(one.init, key)
    step = flops_of(jit(one_rollout).lower(st).compile())
    # The time-out branch: the value net on [A, 1, N] (counted by XLA on every step).
    obs1 = jax.eval_shape(lambda o: add_time(agent_major(o)), st.obs)  # [A, 1, N, ...]
    fv = flops_of(jit(one.agents.value).lower(
        st.params, st.carry, obs1, jax.ShapeDtypeStruct((1, N), jnp.bool_)).compile())
    max_steps = one.env.max_steps
    rollout = T * (step - fv) + T / max_steps * fv + fv  # + the bootstrap value, once
    # One minibatch gradient, the time scan unrolled so that every step is counted.
    net = dataclasses.replace(cfg.net, scan_unroll=True)
    un, _, _, un_grad = ppo_pieces(cfg.replace(net=net))
    A, mb = un.env.num_agents, N // M
    ust = jax.eval_shape(un.init, key)
    obs = jax.tree.map(lambda x: jax.ShapeDtypeStruct((A, T, mb) + x.shape[2:], x.dtype),
                       ust.obs)  # ust.obs is [N, A, ...]
    carry = shapes(un.agents.initial_carry(mb))
    f32 = jax.ShapeDtypeStruct((A, T, mb), jnp.float32)
    batch = Batch(carry0=carry, obs=obs, starts=jax.ShapeDtypeStruct((T, mb), jnp.bool_),
                  actions=jax.ShapeDtypeStruct((A, T, mb), jnp.int32), log_probs=f32,
                  values=f32, advantages=f32, targets=f32)
    grad = flops_of(jit(un_grad).lower(ust.params, batch).compile())
    return {"flops_per_update": rollout + E * M * grad, "rollout_step_flops": step,
            "final_value_flops": fv, "grad_flops": grad, "rollout_flops": rollout,
            "grad_steps_per_update": E * M, "flops_method": FLOPS_METHOD}


def maddpg_chunk_config(cfg, updates: int):
    return cfg.replace(eval_every=updates * cfg.steps_per_update, eval_episodes=1)


def maddpg_flops(cfg) -> dict:
    from jaxja.algos.maddpg import gradient_steps_per_update, make_maddpg

    key = jax.random.PRNGKey(0)
    N, T = cfg.num_envs, cfg.rollout_len

    def chunk_flops(n):
        c = maddpg_chunk_config(cfg.replace(num_envs=n, rollout_len=1), 1)
        learner = make_maddpg(c)
        st = jax.eval_shape(learner.init, key)
        return flops_of(jit(learner.chunk).lower(st).compile()), learner, st

    f1, learner, st = chunk_flops(N)
    f2, _, _ = chunk_flops(2 * N)
    ev = flops_of(jit(learner.evaluate).lower(
        learner.policy_params(st), jax.ShapeDtypeStruct(key.shape, key.dtype)).compile())
    step = f2 - f1
    grad = f1 - step - ev
    G = gradient_steps_per_update(cfg)
    return {"flops_per_update": T * step + G * grad, "rollout_step_flops": step,
            "grad_flops": grad, "eval_flops": ev, "rollout_flops": T * step,
            "grad_steps_per_update": G, "flops_method": MADDPG_FLOPS_METHOD}


# ----- one configuration (in a subprocess) ------------------------------------------------------
def base_record(cfg, name: str, method: str, env: Any, seeds: int) -> dict:
    return {
        "method": method, "env": cfg.env, "config": name, "seeds": seeds,
        "num_envs": cfg.num_envs, "rollout_len": cfg.rollout_len,
        "num_epochs": cfg.num_epochs, "num_minibatches": cfg.num_minibatches,
        "num_agents": env.num_agents, "grid": [env.height, env.width],
        "env_overrides": dict(cfg.env_overrides), "net": dataclasses.asdict(cfg.net),
    }


def finish(rec: dict, update_s: float, env_steps: int, num_agents: int, ceiling: float) -> dict:
    rec["update_s"] = update_s
    rec["env_steps_per_update"] = env_steps
    rec["agent_steps_per_s"] = env_steps * num_agents / update_s
    rec["env_steps_per_s"] = env_steps / update_s
    rec["gflops_per_s"] = rec["flops_per_update"] / update_s / 1e9
    rec["matmul_gflops_per_s"] = ceiling
    rec["fraction_of_matmul"] = rec["gflops_per_s"] / ceiling
    return rec


def work_ppo(name: str, method: str, quick: bool, repeats: int, env_devices: int = 1) -> dict:
    """One seed's update; with `env_devices` > 1 its envs split over that many (host) devices
    (`jaxja.algos.env_split`, as `jaxja train --env-devices`)."""
    cfg = make_config(name, method, quick).replace(env_devices=env_devices)
    split = env_devices > 1
    learner, update, _, _ = ppo_pieces(cfg)
    rec = base_record(cfg, name, method, learner.env, 1)
    rec["loadavg"] = load()
    mm_before = matmul_gflops()
    state = block(learner.init(jax.random.PRNGKey(0)))
    if split:
        rec["env_devices"] = env_devices
    compiled, lower_s, compile_s = compile_timed(update, state)
    _, first, times = time_calls(lambda s: compiled(s)[0], state, repeats)
    rec["peak_rss_mb"] = peak_rss_mb()  # before the FLOP counting compiles anything else
    mm_after = matmul_gflops()
    rec["loadavg_after"] = load()
    rec.update(lower_s=lower_s, compile_s=compile_s, first_run_s=first, times_s=times,
               matmul_gflops_before=mm_before, matmul_gflops_after=mm_after)
    rec.update(ppo_flops(cfg))
    rec["peak_rss_total_mb"] = peak_rss_mb()
    return finish(rec, min(times), cfg.steps_per_update, learner.env.num_agents,
                  max(mm_before, mm_after))


def work_maddpg(name: str, quick: bool, repeats: int) -> dict:
    from jaxja.algos.maddpg import make_maddpg

    U = MADDPG_UPDATES_PER_CHUNK
    cfg = make_config(name, "maddpg", quick)
    ccfg = maddpg_chunk_config(cfg, U)
    learner = make_maddpg(ccfg)
    rec = base_record(cfg, name, "maddpg", learner.env, 1)
    rec["loadavg"] = load()
    mm_before = matmul_gflops()
    key = jax.random.PRNGKey(0)
    state = block(learner.init(key))
    compiled, lower_s, compile_s = compile_timed(learner.chunk, state)
    # Warm up until the buffer holds a batch, so that every timed update takes its gradients.
    t0 = time.perf_counter()
    state = block(compiled(state)[0])
    first = time.perf_counter() - t0
    while int(state.buffer.size) < cfg.maddpg.batch_size:
        state = block(compiled(state)[0])
    _, _, times = time_calls(lambda s: compiled(s)[0], state, repeats)
    params = learner.policy_params(state)
    ev = jit(learner.evaluate).lower(params, key).compile()
    block(ev(params, key))
    ev_times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        block(ev(params, key))
        ev_times.append(time.perf_counter() - t0)
    rec["peak_rss_mb"] = peak_rss_mb()
    mm_after = matmul_gflops()
    rec["loadavg_after"] = load()
    rec.update(lower_s=lower_s, compile_s=compile_s, first_run_s=first, chunk_times_s=times,
               eval_times_s=ev_times, updates_per_chunk=U,
               times_s=[(t - min(ev_times)) / U for t in times],
               matmul_gflops_before=mm_before, matmul_gflops_after=mm_after,
               timing_note="timed through chunk: (chunk - evaluation) / "
                           f"{U}; compile_s includes the 1-episode evaluation")
    rec.update(maddpg_flops(cfg))
    rec["peak_rss_total_mb"] = peak_rss_mb()
    update_s = (min(times) - min(ev_times)) / U
    return finish(rec, update_s, cfg.steps_per_update, learner.env.num_agents,
                  max(mm_before, mm_after))


def work_seeds(name: str, method: str, quick: bool, repeats: int, seeds: int) -> list[dict]:
    """1 vs `seeds` seeds in one program, timed alternately in this process."""
    cfg = make_config(name, method, quick)
    learner, update_with_metrics, _, _ = ppo_pieces(cfg)
    update = lambda s: update_with_metrics(s)[0]  # noqa: E731
    rec = base_record(cfg, name, method, learner.env, seeds)
    rec["loadavg"] = load()
    mm_before = matmul_gflops()
    state1 = block(learner.init(jax.random.PRNGKey(0)))
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(seeds))
    stateS = block(jax.vmap(learner.init)(keys))
    c1, _, s1 = compile_timed(update, state1)
    cS, lS, sS = compile_timed(jax.vmap(update), stateS)
    rec.update(lower_s=lS, compile_s=sS)
    # the same seeds split over host devices, one per seed (what `jaxja train` does on CPU)
    split = jax.local_device_count() == seeds
    if split:
        from jaxja.run.devices import seed_sharding

        sh = seed_sharding(seeds)  # as jaxja.run.runner: every leaf split on its seed axis
        stateD = block(jax.device_put(stateS, sh))
        cD, _, sD = compile_timed(jax.vmap(update), stateD, in_shardings=sh, out_shardings=sh)
        stateD = block(cD(stateD))
    state1, stateS = block(c1(state1)), block(cS(stateS))
    t1, tS, tD = [], [], []
    for _ in range(repeats):  # alternate, so that load changes hit all alike
        t0 = time.perf_counter()
        state1 = block(c1(state1))
        t1.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        stateS = block(cS(stateS))
        tS.append(time.perf_counter() - t0)
        if split:
            t0 = time.perf_counter()
            stateD = block(cD(stateD))
            tD.append(time.perf_counter() - t0)
    if split:
        rec.update(update_s_devices=min(tD), times_devices_s=tD, compile_s_devices=sD,
                   seed_devices=seeds, seed_ratio_devices=min(tD) / min(t1))
    rss = peak_rss_mb()
    mm_after = matmul_gflops()
    rec.update(ppo_flops(cfg))
    rec["flops_per_update"] *= seeds  # one update of every seed
    rec.update(times_s=tS, peak_rss_mb=rss, peak_rss_total_mb=peak_rss_mb(),
               loadavg_after=load(), matmul_gflops_before=mm_before,
               matmul_gflops_after=mm_after, update_s_1seed=min(t1), times_1seed_s=t1,
               compile_s_1seed=s1, seed_ratio=min(tS) / min(t1),
               seed_ratio_note=f"time({seeds} seeds) / time(1 seed), both compiled and timed "
                               "alternately in this process; peak_rss_mb covers both programs")
    return [finish(rec, min(tS), cfg.steps_per_update * seeds, learner.env.num_agents,
                   max(mm_before, mm_after))]


def worker(spec: dict) -> list[dict]:
    kind = spec["kind"]
    if kind == "seeds":
        return work_seeds(spec["config"], spec["method"], spec["quick"], spec["repeats"],
                          spec["seeds"])
    if spec["method"] == "maddpg":
        return [work_maddpg(spec["config"], spec["quick"], spec["repeats"])]
    return [work_ppo(spec["config"], spec["method"], spec["quick"], spec["repeats"],
                     spec.get("env_devices", 1))]


# ----- the driver -------------------------------------------------------------------------------
MARK = "@@RECORDS@@ "


def run_worker(spec: dict, timeout: float) -> list[dict]:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)]
    try:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return [{**spec, "error": f"timed out after {timeout:.0f} s"}]
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith(MARK):
            return json.loads(line[len(MARK):])
    return [{**spec, "error": f"worker exited with {proc.returncode} and no records"}]


def _si(x: float) -> str:
    for div, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(x) >= div:
            return f"{x / div:.3g}{suffix}"
    return f"{x:.3g}"


HEADER = (f"{'config':<6} {'method':<9} {'seeds':>5} {'N x T':>7} {'agent-st/s':>10} "
          f"{'update s':>8} {'compile s':>9} {'GFLOP/upd':>9} {'GFLOP/s':>7} "
          f"{'matmul':>6} {'% ceil':>6} {'RSS MB':>7} {'load':>5}")


def row(r: dict) -> str:
    if "error" in r or "skipped" in r:
        return f"{r['config']:<6} {r['method']:<9} {r.get('error') or r.get('skipped')}"
    return (f"{r['config']:<6} {r['method']:<9} {r['seeds']:>5} "
            f"{str(r['num_envs']) + 'x' + str(r['rollout_len']):>7} "
            f"{_si(r['agent_steps_per_s']):>10} {r['update_s']:>8.3f} {r['compile_s']:>9.1f} "
            f"{r['flops_per_update'] / 1e9:>9.2f} {r['gflops_per_s']:>7.2f} "
            f"{r['matmul_gflops_per_s']:>6.0f} {100 * r['fraction_of_matmul']:>5.2f}% "
            f"{r['peak_rss_mb']:>7.0f} {r['loadavg'][0]:>5.2f}")


def maddpg_available() -> str | None:
    """None when jaxja.algos.maddpg imports, else why not."""
    try:
        import jaxja.algos.maddpg  # noqa: F401
    except Exception as exc:  # noqa: BLE001  (any failure means: skip it)
        return f"jaxja.algos.maddpg does not import ({type(exc).__name__}: {exc})"
    return None


def merge(path: Path, records: list[dict], overwrite: bool) -> list[dict]:
    """Replace the records of the same (config, method, seeds); keep the others."""
    old = []
    if path.exists() and not overwrite:
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            old = []
    ident = lambda r: (r.get("config"), r.get("method"), r.get("seeds"),  # noqa: E731
                       r.get("revision"), r.get("env_devices", 1))
    new = {ident(r) for r in records}
    return [r for r in old if ident(r) not in new] + records


def baseline_tree(rev: str) -> Path:
    """REV's files (git archive) in a fresh temporary directory."""
    repo = Path(__file__).resolve().parent.parent
    check = subprocess.run(["git", "-C", str(repo), "rev-parse", "--verify", f"{rev}^{{commit}}"],
                           capture_output=True, text=True)
    if check.returncode:
        raise SystemExit(f"--baseline {rev!r}: not a commit of {repo} ({check.stderr.strip()})")
    tree = Path(tempfile.mkdtemp(prefix=f"jaxja-{rev[:12]}-"))
    subprocess.run(f"git -C '{repo}' archive {rev} | tar -x -C '{tree}'", shell=True, check=True)
    return tree


def run_baseline(tree: Path, rev: str, config: str, method: str, args: Any) -> list[dict]:
    """REV's own bench (its code on PYTHONPATH) for the config doing our `config`'s work."""
    out = tree / "baseline.json"
    cmd = [sys.executable, str(tree / "bench" / "train_throughput.py"), "--methods", method,
           "--configs", BASELINE_CONFIG[config], "--seeds", "0", "--repeats", str(args.repeats),
           "--json", str(out), "--overwrite", "--timeout", str(args.timeout)]
    if args.quick:
        cmd.append("--quick")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run(cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, timeout=args.timeout + 60)
    try:
        records = json.loads(out.read_text())
    except (OSError, json.JSONDecodeError):
        records = [{"config": config, "method": method, "seeds": 1, "error": "no records"}]
    return [{**r, "config": config, "baseline_config": r.get("config"), "revision": rev}
            for r in records]


def print_comparison(pairs: list[tuple[dict, dict]], rev: str) -> None:
    print(f"\nagainst {rev} (the same work, measured in turn in this run):")
    print("| config | method | {rev} agent-steps/s | this tree | speed-up |".replace("{rev}", rev))
    print("|---|---|---|---|---|")
    for base, ours in pairs:
        if "error" in base or "error" in ours:
            print(f"| {ours['config']} | {ours['method']} | failed | | |")
            continue
        a, b = base["agent_steps_per_s"], ours["agent_steps_per_s"]
        print(f"| {ours['config']} | {ours['method']} | {a:,.0f} | {b:,.0f} | {b / a:.2f}x |")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS,
                   help="default: all (maddpg skipped with a note if jaxja.algos.maddpg is "
                        "missing)")
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS),
                   help="default: paper small")
    p.add_argument("--quick", action="store_true",
                   help="tiny batches (smoke test; figures not comparable with a full run)")
    p.add_argument("--repeats", type=int, default=3, help="timed updates, best kept (default 3)")
    p.add_argument("--seeds", type=int, default=5,
                   help="seeds for the ja/small multi-seed measurement (default 5; 0 skips it)")
    p.add_argument("--json", type=Path, default=DEFAULT_JSON,
                   help=f"where the records go (default {DEFAULT_JSON}); records of the same "
                        "(config, method, seeds) are replaced, others kept")
    p.add_argument("--overwrite", action="store_true", help="start the --json file afresh")
    p.add_argument("--timeout", type=float, default=3600, help="seconds per subprocess")
    p.add_argument("--baseline", metavar="REV",
                   help="also time git revision REV's own bench on the same work, in turn with "
                        f"ours (configs {', '.join(BASELINE_CONFIG)} only), and print the "
                        "speed-ups")
    p.add_argument("--env-devices", type=int, default=2, metavar="K",
                   help="also time each PPO job with one seed's envs split over K host "
                        "devices (jaxja.algos.env_split; default 2; 1 skips it)")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    args = p.parse_args(argv)

    if args.worker:
        spec = json.loads(args.worker)
        if spec["kind"] in ("seeds", "env_split"):  # before JAX starts: a host device per
            from jaxja.run.devices import use_host_devices  # seed, or per share of the envs

            use_host_devices(spec.get("seeds", 1), env_devices=spec.get("env_devices", 1))
        records = worker(spec)
        info = machine()
        for r in records:
            r["machine"] = info
            r["time"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            r["quick"] = json.loads(args.worker)["quick"]
        print(MARK + json.dumps(records), flush=True)
        return 0
    if args.repeats < 1 or args.seeds < 0:
        p.error("--repeats must be >= 1 and --seeds >= 0")
    if args.baseline and not set(args.configs) <= set(BASELINE_CONFIG):
        p.error(f"--baseline compares the configs {', '.join(BASELINE_CONFIG)} only; got "
                f"{' '.join(args.configs)}")
    tree = baseline_tree(args.baseline) if args.baseline else None

    info = machine()
    print(f"jax {info['jax']} on {info['backend']} ({info['device']}), nproc {info['nproc']}, "
          f"{info['cpu']}; load {load()}")
    for name in args.configs:
        cfg = make_config(name, "ja", args.quick)
        print(f"config {name}: preset {CONFIGS[name][0]!r}, {cfg.env} "
              f"{dict(cfg.env_overrides) or '(defaults)'}, num_envs={cfg.num_envs}, "
              f"rollout_len={cfg.rollout_len}, num_epochs={cfg.num_epochs}, "
              f"num_minibatches={cfg.num_minibatches}, net={cfg.net}")
    print(f"update: best of {args.repeats} after a compile call and one untimed call; "
          "each configuration in its own subprocess")
    print("FLOPs: " + FLOPS_METHOD)
    methods = list(args.methods)
    skipped = []
    if "maddpg" in methods:
        why = maddpg_available()
        if why:
            methods.remove("maddpg")
            print(f"note: skipping maddpg: {why}")
            skipped = [{"method": "maddpg", "config": c, "seeds": 1, "skipped": why}
                       for c in args.configs]
        else:
            print("maddpg: " + MADDPG_FLOPS_METHOD + "; timed through chunk, see records")
    print(HEADER, flush=True)

    records = list(skipped)
    jobs = []
    for c in args.configs:  # each PPO job followed by the same work with its envs split
        for m in methods:
            jobs.append({"kind": "single", "config": c, "method": m})
            if args.env_devices > 1 and m != "maddpg":
                jobs.append({"kind": "env_split", "config": c, "method": m,
                             "env_devices": args.env_devices})
    small = next((c for c in ("small", "small6raw") if c in args.configs), None)
    if args.seeds > 1 and small and "ja" in methods:
        jobs.append({"kind": "seeds", "config": small, "method": "ja", "seeds": args.seeds})
    pairs = []
    for job in jobs:
        spec = {**job, "quick": args.quick, "repeats": args.repeats}
        if tree is not None and job["kind"] == "single":
            base = run_baseline(tree, args.baseline, job["config"], job["method"], args)
            records.extend(base)
            for r in base:
                print(f"{args.baseline}: " + row(r), flush=True)
        out = run_worker(spec, args.timeout)
        if tree is not None and job["kind"] == "single":
            pairs.append((base[0], out[0]))
        for r in out:
            print(row(r), flush=True)
            if "seed_ratio" in r:
                print(f"  {r['seeds']} seeds in one program: time({r['seeds']}) / time(1) = "
                      f"{r['seed_ratio']:.2f} on one device (1 seed: "
                      f"{r['update_s_1seed']:.3f} s in the same process)", flush=True)
            single = next((x for x in records if x.get("config") == r.get("config")
                           and x.get("method") == r.get("method") and x.get("seeds") == 1
                           and "env_devices" not in x and "revision" not in x
                           and "update_s" in x), None)
            if "env_devices" in r and "update_s" in r and single:
                print(f"  envs split over {r['env_devices']} host devices: "
                      f"{single['update_s'] / r['update_s']:.2f}x the one-device update "
                      "(separate processes, in turn)", flush=True)
            if "seed_ratio_devices" in r:
                print(f"  the same program split over {r['seed_devices']} host devices: "
                      f"{r['seed_ratio_devices']:.2f} (aim for 5 seeds: <= 4)", flush=True)
        records.extend(out)

    if pairs:
        print_comparison(pairs, args.baseline)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(merge(args.json, records, args.overwrite), indent=1) + "\n")
    print(f"wrote {len(records)} records to {args.json}")
    return 0 if all("error" not in r for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
