"""One seed's envs split over devices (jaxja/algos/env_split.py): the data-parallel update is
Adam on the mean of the devices' gradients, counts every device's env steps, keeps one key and one
set of parameters; on 2 host devices it computes what its emulation under `vmap` computes,
and a split run resumes bitwise and can be evaluated in a process of one device. Bad layouts
fail before anything compiles.

The emulation: `jax.vmap(..., axis_name="env")` over the state cut into K shards runs the
same collectives (pmean, psum, axis_index) as `shard_map` over K devices.
"""

import json
import os
import subprocess
import sys
import textwrap

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.sharding import PartitionSpec as P

from jaxja.algos.env_split import ENV_AXIS, ppo_state_specs
from jaxja.algos.experts import per_agent
from jaxja.algos.hparams import settings
from jaxja.algos.learner import training_env
from jaxja.algos.ppo import (
    Batch,
    collect_trajectory,
    loss_grads,
    make_ppo,
    ppo_optimizer,
    ppo_update,
    run_epochs,
)
from jaxja.config import preset

pytestmark = pytest.mark.xdist_group("test_env_split")
K = 2


def _cut(x, spec):
    """[.., N, ..] -> [K, .., N / K, ..] on the spec's env axis; replicated leaves as they are."""
    if spec is None or spec == P():
        return x
    ax = list(spec).index(ENV_AXIS)
    x = x.reshape(x.shape[:ax] + (K, x.shape[ax] // K) + x.shape[ax + 1:])
    return jnp.moveaxis(x, ax, 0)


def _join(x, spec):
    if spec is None:
        return x
    if spec == P():
        return x[0]
    ax = list(spec).index(ENV_AXIS)
    x = jnp.moveaxis(x, 0, ax)
    return x.reshape(x.shape[:ax] + (x.shape[ax] * x.shape[ax + 1],) + x.shape[ax + 2:])


def _is_spec(x):
    return isinstance(x, P)


def emulate(local_update, state):
    """`local_update` (collectives over ENV_AXIS) on K shards of `state` under vmap: (the
    whole new state, the per-shard new states, the per-shard metrics)."""
    specs = ppo_state_specs(state)
    axes = jax.tree.map(lambda sp: None if sp == P() else 0, specs, is_leaf=_is_spec)
    cut = jax.tree.map(_cut, state, specs, is_leaf=lambda x: _is_spec(x) or x is None)
    out_axes = jax.tree.map(lambda _: 0, specs, is_leaf=_is_spec)
    shards, metrics = jax.jit(jax.vmap(local_update, in_axes=(axes,), out_axes=(out_axes, 0),
                                       axis_name=ENV_AXIS))(cut)
    joined = jax.tree.map(_join, shards, specs, is_leaf=lambda x: _is_spec(x) or x is None)
    return joined, shards, metrics


@pytest.fixture(scope="module")
def tiny_learner():
    cfg = preset("tiny", env="Meetup", method="ja", beta_warmup_steps=0, num_envs=8,
                 num_minibatches=2, env_devices=K)
    learner = make_ppo(cfg)
    return learner, jax.jit(learner.init)(jax.random.PRNGKey(5))


def _local_update(learner):
    cfg, hs = learner.config, settings(learner.config)
    return lambda s: ppo_update(training_env(learner.env), learner.agents, ppo_optimizer(hs),
                                cfg, hs, s)


def test_a_gradient_step_is_adam_on_the_mean_of_the_devices_gradients(tiny_learner):
    learner, state = tiny_learner
    cfg = learner.config.replace(num_epochs=1, num_minibatches=1)
    hs = settings(cfg)
    model, tx = learner.agents.model, ppo_optimizer(hs)
    A, T, N = learner.env.num_agents, 3, cfg.num_envs // K
    rng = np.random.default_rng(0)
    # K shards of data: T steps of the learner's own rollout, random advantages and targets
    _, traj = jax.jit(lambda s: collect_trajectory(training_env(learner.env), learner.agents,
                                                   T, s))(state)
    f = lambda *shape: jnp.asarray(rng.normal(size=shape), jnp.float32)  # noqa: E731
    data = Batch(carry0=state.carry, obs=traj.obs, starts=traj.starts, actions=traj.actions,
                 log_probs=traj.log_probs, values=traj.values, advantages=f(A, T, N * K),
                 targets=f(A, T, N * K))
    shard = lambda k: jax.tree.map(  # noqa: E731
        lambda x, ax: jax.lax.slice_in_dim(x, k * N, (k + 1) * N, axis=ax), data,
        Batch(carry0=jax.tree.map(lambda _: 1, data.carry0),
              obs=jax.tree.map(lambda _: 2, data.obs)._replace(image=1), starts=1,
              actions=2, log_probs=2,
              values=2, advantages=2, targets=2))
    shards = [shard(k) for k in range(K)]
    # reference: each shard's gradient, their mean, one Adam step
    grads = [loss_grads(model, cfg, hs, state.params, s)[0] for s in shards]
    mean = jax.tree.map(lambda *g: sum(g) / K, *grads)
    updates, _ = jax.vmap(tx.update)(mean, state.opt_state, state.params)
    want = jax.tree.map(lambda p, u: p + u, state.params, updates)

    stacked = jax.tree.map(lambda *x: jnp.stack(x), *shards)
    run = lambda d: run_epochs(model, per_agent(tx), cfg, hs, state.params,  # noqa: E731
                               state.opt_state, d, jax.random.PRNGKey(0))[0]
    got = jax.vmap(run, axis_name=ENV_AXIS)(stacked)
    for k in range(K):
        chex.assert_trees_all_close(jax.tree.map(lambda x, k=k: x[k], got), want,
                                    rtol=2e-5, atol=2e-6)
    assert not np.allclose(jax.tree.leaves(grads[0])[0], jax.tree.leaves(grads[1])[0])


def test_the_split_update_counts_every_env_and_keeps_one_key_and_one_set_of_params(
        tiny_learner):
    learner, state = tiny_learner
    new, shards, metrics = emulate(_local_update(learner), state)
    cfg = learner.config
    assert int(new.env_steps) == cfg.num_envs * cfg.rollout_len
    for leaf in jax.tree.leaves((shards.params, shards.opt_state, shards.key, shards.updates)):
        np.testing.assert_array_equal(leaf[0], leaf[1])
    for name, value in metrics.items():  # reduced over the devices: the same on each
        np.testing.assert_array_equal(value[0], value[1], err_msg=name)
    assert not np.array_equal(new.key, state.key)
    # every device drew its own actions: two devices starting from the same envs differ
    after, _, _ = emulate(_local_update(learner), _twin(state))
    assert any(not np.array_equal(x[:4], x[4:]) for x in jax.tree.leaves(after.obs))


def _twin(state):
    """The first 4 envs of `state`, twice: two devices starting from the same envs."""
    twin = state._replace(**{f: jax.tree.map(lambda x: jnp.concatenate([x[:4], x[:4]]),
                                             getattr(state, f))
                             for f in ("env_state", "obs", "starts")})
    return twin._replace(carry=jax.tree.map(lambda x: jnp.concatenate([x[:, :4]] * 2, 1),
                                            state.carry))


def test_device_zero_draws_with_the_updates_own_key(tiny_learner):
    """Device 0 steps its envs as a rollout from the update's own key does, and every device
    carries on with its next key: an update over one env device draws what PPO without a
    split draws (the random stream of runs from before every update ran under the axis)."""
    learner, state = tiny_learner
    after, shards, _ = emulate(_local_update(learner), _twin(state))
    mine = jax.tree.map(lambda x: x[0], shards)  # device 0's share after the update
    first4 = lambda tree: jax.tree.map(lambda x: x[:4], tree)  # noqa: E731
    first = state._replace(env_state=first4(state.env_state), obs=first4(state.obs),
                           starts=state.starts[:4],
                           carry=jax.tree.map(lambda x: x[:, :4], state.carry))
    rolled, _ = jax.jit(lambda s: collect_trajectory(
        training_env(learner.env), learner.agents, learner.config.rollout_len, s))(first)
    chex.assert_trees_all_equal(mine.env_state, rolled.env_state)
    chex.assert_trees_all_equal(mine.obs, rolled.obs)
    np.testing.assert_array_equal(shards.key[1], jax.random.split(rolled.key)[0])
    assert any(not np.array_equal(x[4:], y)  # device 1 drew its own
               for x, y in zip(jax.tree.leaves(after.obs), jax.tree.leaves(rolled.obs),
                               strict=True))


def test_bad_env_device_layouts_are_named_before_anything_compiles():
    with pytest.raises(ValueError, match="MADDPG does not split"):
        preset("tiny", method="maddpg", env_devices=2).validate()
    with pytest.raises(ValueError, match="choose num_envs a multiple of 6"):
        preset("tiny", num_envs=8, num_minibatches=2, env_devices=3).validate()
    with pytest.raises(ValueError, match="env_devices=0"):
        preset("tiny", env_devices=0).validate()


def test_resume_reads_the_runs_own_env_devices(tmp_path):
    from jaxja.cli.commands import _parser, _run_layout

    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({"num_seeds": 3, "seed": 0}))
    (out / "config.json").write_text(json.dumps({"env_devices": 2}))
    args = _parser().parse_args(["train", "--out", str(out), "--resume"])
    assert _run_layout(args) == (3, 2, None)  # a run from before seed devices were recorded
    (out / "run.json").write_text(json.dumps({"num_seeds": 3, "seed": 0, "devices": 3}))
    assert _run_layout(args) == (3, 2, 3)  # the seed devices it was trained on
    args = _parser().parse_args(["train", "--out", str(out), "--resume", "--devices", "1"])
    assert _run_layout(args) == (3, 2, 1)  # the flag wins
    args = _parser().parse_args(["train", "--out", str(out), "--env-devices", "2",
                                      "--seeds", "4"])
    assert _run_layout(args) == (4, 2, None)


def test_a_resumed_sweep_reads_its_own_env_devices(tmp_path):
    from jaxja.cli.commands import _parser, _sweep_layout

    (tmp_path / "sweep.json").write_text(json.dumps({"num_seeds": 2, "seed": 0, "grid": {},
                                                     "config": {"env_devices": 2}}))
    args = _parser().parse_args(["sweep", "--out", str(tmp_path), "--resume"])
    assert _sweep_layout(args) == (2, 2, None)
    (tmp_path / "sweep.json").write_text(json.dumps({"num_seeds": 2, "seed": 0, "grid": {},
                                                     "config": {"env_devices": 2},
                                                     "devices": 1}))
    assert _sweep_layout(args) == (2, 2, 1)


# On 2 host devices (set before JAX starts): shard_map computes what the emulation computes,
# and a split run stopped after one chunk and resumed ends where an unbroken one does.
TWO_DEVICES = textwrap.dedent("""
    import sys, jax, numpy as np, chex
    sys.path.insert(0, sys.argv[2])
    from test_env_split import emulate, _local_update
    from jaxja.config import preset
    from jaxja.algos.env_split import ENV_AXIS, run_mesh, split_envs
    from jaxja.algos.ppo import make_ppo
    from jaxja.run.runner import Run
    assert jax.local_device_count() == 2, jax.devices()
    cfg = preset("tiny", env="Meetup", method="ja", beta_warmup_steps=0, env_devices=2)
    learner = make_ppo(cfg)
    state = jax.jit(learner.init)(jax.random.PRNGKey(5))
    local = _local_update(learner)
    split = split_envs(lambda s, _: local(s), run_mesh(1, 2))
    got, m_got = jax.jit(split)(state)
    want, _, m_want = emulate(local, state)
    chex.assert_trees_all_close(got, want, rtol=1e-5, atol=1e-6)
    shards = {s.device for s in jax.tree.leaves(got.obs)[0].addressable_shards}
    assert len(shards) == 2, shards
    for k in m_got:
        np.testing.assert_allclose(m_got[k], m_want[k][0], rtol=1e-5, atol=1e-6, err_msg=k)
    cfg = cfg.replace(total_steps=2 * cfg.eval_every)
    whole = Run(cfg, f"{sys.argv[1]}/whole", progress=False).train()
    Run(cfg, f"{sys.argv[1]}/broken", progress=False).train(stop_after=1)
    resumed = Run(None, f"{sys.argv[1]}/broken", resume=True, progress=False).train()
    chex.assert_trees_all_equal(whole, resumed)
    print("same")
""")


@pytest.mark.slow
def test_two_host_devices_compute_what_the_emulation_computes_and_resume_bitwise(tmp_path):
    env = {**os.environ, "XLA_FLAGS": os.environ.get("XLA_FLAGS", "")
           + " --xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    here = os.path.dirname(__file__)
    out = subprocess.run([sys.executable, "-c", TWO_DEVICES, str(tmp_path), here], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "same" in out.stdout
    # regression: a split run could not be evaluated in a process of one device; it
    # evaluates there as it does in a process of the two devices it trained on
    results = []
    for flags in ("", " --xla_force_host_platform_device_count=2"):
        one = {**os.environ, "JAX_PLATFORMS": "cpu",
               "XLA_FLAGS": os.environ.get("XLA_FLAGS", "") + flags}
        json_path = tmp_path / f"eval{len(results)}.json"
        out = subprocess.run([sys.executable, "-m", "jaxja", "eval", "--run",
                              str(tmp_path / "whole"), "--episodes", "2", "--json",
                              str(json_path)], env=one, capture_output=True, text=True,
                             timeout=600)
        assert out.returncode == 0, out.stderr[-3000:]
        results.append(json.loads(json_path.read_text()))
    single, split = results
    assert single["episodes"] == 2 and single["env_steps"] > 0
    assert np.isfinite(list(single["mean"].values())).all()
    for k, v in single["mean"].items():
        assert v == pytest.approx(split["mean"][k], abs=1e-5), k
