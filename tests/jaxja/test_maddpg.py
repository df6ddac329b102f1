"""MADDPG: the formulas against NumPy, the replay buffer, learning, determinism and resume."""

import csv
import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja.algos import replay
from jaxja.algos.maddpg import (
    critic_targets,
    explore,
    gradient_steps_per_update,
    gumbel_softmax,
    make_maddpg,
    polyak,
)
from jaxja.config import TrainConfig
from jaxja.config.net import NetConfig
from jaxja_envs import Observation
from tests.full_opt import compiled

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_maddpg")

LOGITS = jnp.array([[1.0, 0.0, -1.0, 2.0, 0.5], [0.0, 0.0, 0.0, 0.0, 3.0]])


# ----- Gumbel-softmax ---------------------------------------------------------------------------
def test_gumbel_softmax_forward_is_one_hot_of_the_soft_argmax():
    key = jax.random.key(0)
    hard = np.asarray(gumbel_softmax(key, LOGITS, 1.0))
    soft = np.asarray(gumbel_softmax(key, LOGITS, 1.0, hard=False))
    np.testing.assert_array_equal(hard.sum(-1), 1.0)
    assert set(np.unique(hard)) <= {0.0, 1.0}
    np.testing.assert_array_equal(hard.argmax(-1), soft.argmax(-1))
    np.testing.assert_allclose(soft.sum(-1), 1.0, rtol=1e-6)
    assert (soft > 0).all() and (soft < 1).all()


def test_gumbel_softmax_straight_through_gradient_is_the_soft_samples():
    key = jax.random.key(1)
    w = jnp.array([[0.3, -1.0, 2.0, 0.1, 0.7], [1.0, 0.5, -0.2, 0.0, -1.5]])

    def f(logits, hard):
        return (gumbel_softmax(key, logits, 0.7, hard=hard) * w).sum()

    g_hard = np.asarray(jax.grad(f)(LOGITS, True))
    g_soft = np.asarray(jax.grad(f)(LOGITS, False))
    assert np.abs(g_hard).max() > 1e-3  # the gradient flows through the hard sample
    np.testing.assert_allclose(g_hard, g_soft, rtol=1e-5, atol=1e-7)
    # and it is the soft sample's analytic gradient: d/dl sum(w y), y = softmax((l + g) / t)
    y = np.asarray(gumbel_softmax(key, LOGITS, 0.7, hard=False))
    wn = np.asarray(w)
    expected = y * (wn - (y * wn).sum(-1, keepdims=True)) / 0.7
    np.testing.assert_allclose(g_hard, expected, rtol=1e-4, atol=1e-6)


def test_gumbel_softmax_temperature_sharpens_the_soft_sample():
    keys = jax.random.split(jax.random.key(2), 2000)
    logits = jnp.broadcast_to(LOGITS[0], (2000, 5))
    peak = {t: float(jax.vmap(lambda k, lg, t=t: gumbel_softmax(k, lg, t, hard=False))(
        keys, logits).max(-1).mean()) for t in (0.1, 1.0, 10.0)}
    assert peak[0.1] > 0.95 > peak[1.0] > peak[10.0]
    assert peak[10.0] < 0.35  # close to uniform (0.2) at a high temperature


def test_gumbel_softmax_samples_follow_softmax_of_the_logits():
    n = 40_000
    keys = jax.random.split(jax.random.key(3), n)
    for t in (0.5, 2.0):  # the hard sample's law does not depend on the temperature
        hard = jax.vmap(lambda k, t=t: gumbel_softmax(k, LOGITS, t))(keys)  # [n, 2, 5]
        freq = np.asarray(hard.mean(0))
        p = np.exp(np.asarray(LOGITS))
        p /= p.sum(-1, keepdims=True)
        np.testing.assert_allclose(freq, p, atol=4 * np.sqrt(0.25 / n))


# ----- Polyak, targets, schedule ----------------------------------------------------------------
def test_polyak_update_numerically():
    rng = np.random.default_rng(0)
    target = {"a": rng.normal(size=(3, 4)), "b": (rng.normal(size=5),)}
    online = {"a": rng.normal(size=(3, 4)), "b": (rng.normal(size=5),)}
    out = polyak(jax.tree.map(jnp.asarray, target), jax.tree.map(jnp.asarray, online), 0.01)
    np.testing.assert_allclose(out["a"], 0.99 * target["a"] + 0.01 * online["a"], rtol=1e-6)
    np.testing.assert_allclose(out["b"][0], 0.99 * target["b"][0] + 0.01 * online["b"][0],
                               rtol=1e-6)
    same = polyak(jax.tree.map(jnp.asarray, target), jax.tree.map(jnp.asarray, online), 0.0)
    np.testing.assert_allclose(same["a"], target["a"], rtol=1e-6)


def _obs(rng, n, a, size=4, k=1):
    return Observation(
        image=jnp.asarray(np.repeat(rng.integers(0, 11, (n, 1, size, size, 3)), a, 1), jnp.uint8),
        direction=jnp.asarray(rng.integers(0, 4, (n, a)), jnp.int32),
        position=jnp.asarray(rng.integers(0, size, (n, a, 2)), jnp.int32),
        extra=jnp.asarray(rng.normal(size=(n, a, k)), jnp.float32))


def test_critic_targets_bootstrap_from_final_obs_on_timeouts_only():
    """A hand-made vectorised AutoReset step of 5 envs: 0, 1 running, 2 and 3 timed out (the
    returned observation is the next episode's first), 4 terminated. Stored through the
    buffer, the targets must bootstrap from the true next observation (the final one on a
    time-out) and not at all after a termination."""
    rng = np.random.default_rng(0)
    n, a, gamma = 5, 2, 0.9
    obs, reached = _obs(rng, n, a), _obs(rng, n, a)
    reset_obs = _obs(rng, n, a)
    done = np.array([False, False, True, True, True])
    terminated = np.array([False, False, False, False, True])
    truncated = done & ~terminated
    returned = jax.tree.map(lambda r, s: jnp.where(
        done.reshape((-1,) + (1,) * (r.ndim - 1)), s, r), reached, reset_obs)
    info = {"final_obs": reached, "terminated": jnp.asarray(terminated),
            "truncated": jnp.asarray(truncated)}
    actions = rng.integers(0, 7, (n, a))
    rewards = rng.normal(size=(n, a)).astype(np.float32)

    trans = replay.make_transitions(obs, jnp.asarray(actions), jnp.asarray(rewards), info)
    buf = replay.add(replay.init(8, jax.tree.map(lambda x: x[0], trans)), trans)
    batch = jax.tree.map(lambda x: x[:n], buf.data)

    def q_of(stored):  # a stand-in target critic: any function of the next observation
        pos = np.asarray(stored.position, np.float32)  # [B, A, 2]
        img = np.asarray(stored.image, np.float32).mean((1, 2, 3))  # [B]
        return (np.arange(1, a + 1)[:, None] * (pos.sum(-1).T + img[None])
                + np.asarray(stored.direction, np.float32).T)  # [A, B]

    y = np.asarray(critic_targets(batch.rewards.T, batch.terminated[None],
                                  jnp.asarray(q_of(batch.next_obs)), gamma))

    # NumPy reference from the env's own outputs: the true next observation is the returned
    # one while running and the final one on a time-out; a termination has no bootstrap.
    true_next = jax.tree.map(lambda r, f: np.where(
        truncated.reshape((-1,) + (1,) * (r.ndim - 1)), f, r), returned, reached)
    q_true = q_of(replay.compress(true_next))
    expected = rewards.T + gamma * (1.0 - terminated[None]) * q_true
    np.testing.assert_allclose(y, expected, rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(batch.actions), actions)
    np.testing.assert_array_equal(np.asarray(batch.next_obs.image),
                                  np.asarray(reached.image[:, 0]))
    # the time-outs' stored next observation is not the reset one
    assert not np.array_equal(np.asarray(batch.next_obs.position[2:4]),
                              np.asarray(returned.position[2:4]))


@pytest.mark.parametrize(("num_envs", "rollout_len", "train_every", "expected"),
                         [(32, 128, 100, 40), (4, 8, 8, 4), (4, 8, 100, 1), (16, 16, 16, 16)])
def test_gradient_steps_per_update(num_envs, rollout_len, train_every, expected):
    cfg = TrainConfig().replace(method="maddpg", num_envs=num_envs, rollout_len=rollout_len,
                      maddpg_train_every=train_every)
    assert gradient_steps_per_update(cfg) == expected


# ----- replay buffer ----------------------------------------------------------------------------
def _labelled(start, n, a=2):
    """n transitions whose rewards carry their global index."""
    obs = _obs(np.random.default_rng(start), n, a, size=3, k=0)
    idx = np.arange(start, start + n, dtype=np.float32)
    info = {"final_obs": obs, "terminated": jnp.zeros((n,), bool)}
    return replay.make_transitions(obs, jnp.zeros((n, a), jnp.int32),
                                   jnp.asarray(np.stack([idx] * a, -1)), info)


def test_replay_keeps_exactly_the_last_capacity_steps():
    cap = 10
    buf = replay.init(cap, jax.tree.map(lambda x: x[0], _labelled(0, 1)))
    assert buf.data.obs.image.shape == (cap, 3, 3, 3)  # the image once per step
    assert buf.data.obs.image.dtype == jnp.uint8
    add = jax.jit(replay.add)
    written = 0
    for n in (4, 4, 4, 3):  # 15 steps into 10 slots
        buf = add(buf, _labelled(written, n))
        written += n
        assert int(buf.size) == min(written, cap)
    held = sorted(np.asarray(buf.data.rewards[:, 0]).astype(int).tolist())
    assert held == list(range(written - cap, written))
    assert int(buf.ptr) == written % cap
    # a batch longer than the buffer keeps its last `cap` rows, in ring order
    buf = add(buf, _labelled(100, 13))
    held = np.asarray(buf.data.rewards[:, 0]).astype(int)
    assert sorted(held.tolist()) == list(range(103, 113))
    assert int(buf.size) == cap and int(buf.ptr) == (written + 13) % cap
    assert held[(int(buf.ptr) - 1) % cap] == 112  # the newest sits just before the pointer


def test_replay_samples_only_written_slots():
    buf = replay.init(50, jax.tree.map(lambda x: x[0], _labelled(0, 1)))
    buf = replay.add(buf, _labelled(1, 7))  # labels 1..7; empty slots hold label 0
    batch = replay.sample(buf, jax.random.key(0), 4000)
    labels = np.asarray(batch.rewards[:, 0]).astype(int)
    assert set(labels.tolist()) == set(range(1, 8))
    counts = np.bincount(labels, minlength=8)[1:]
    assert counts.min() > 4000 / 7 * 0.8  # uniform over the written slots
    np.testing.assert_array_equal(np.asarray(batch.obs.image),
                                  np.asarray(buf.data.obs.image)[labels - 1])


def test_explore_frequencies_follow_softmax_of_the_logits():
    # acting takes the argmax of a Gumbel-softmax sample: a sample of softmax(logits), the
    # rows (agents or envs) drawn apart
    keys = jax.random.split(jax.random.key(5), 6000)
    acts = np.asarray(jax.vmap(lambda k: explore(k, LOGITS, 1.0))(keys))  # [draws, 2]
    assert acts.dtype == np.int32
    freq = np.stack([np.bincount(acts[:, r], minlength=5) for r in range(2)]) / len(acts)
    np.testing.assert_allclose(freq, np.asarray(jax.nn.softmax(LOGITS, -1)), atol=0.02)
    both = ((acts[:, 0] == 3) & (acts[:, 1] == 4)).mean()
    np.testing.assert_allclose(both, freq[0, 3] * freq[1, 4], atol=0.02)


@pytest.mark.parametrize("option,value", [("critic", "per_action"),
                                          ("target_actions", "greedy"),
                                          ("exploration", "epsilon_greedy"),
                                          ("actor_objective", "expected")])
def test_removed_switches_are_refused_and_read_when_off(option, value):
    # they were tried and did not help (docs/notes.md); an older run directory with them off
    # still reads, in the flat and the nested form
    with pytest.raises(ValueError, match=f"maddpg_{option}='{value}': this option was removed"):
        TrainConfig().replace(method="maddpg", **{f"maddpg_{option}": value})
    nested = TrainConfig(method="maddpg").to_dict()
    nested["maddpg"] |= {option: value}
    with pytest.raises(ValueError, match="this option was removed"):
        TrainConfig.from_dict(nested)
    off = {"critic": "action_input", "target_actions": "sample", "exploration": "gumbel",
           "actor_objective": "gumbel"}[option]
    nested["maddpg"] |= {option: off, "epsilon": 0.3}
    assert TrainConfig.from_dict(nested) == TrainConfig(method="maddpg")


# ----- the learner ------------------------------------------------------------------------------
TINY_NET = NetConfig(conv_filters=4, num_heads=1, head_dim=4, scalar_fc=2, lstm_size=8,
                     fc_sizes=(8,))
TINY = TrainConfig().replace(method="maddpg", env="Meetup",
                             env_overrides=(("size", 5), ("max_steps", 20)),
                   net=TINY_NET, num_envs=4, rollout_len=8, eval_every=32, total_steps=96,
                   eval_episodes=2, maddpg_batch_size=16, maddpg_buffer_episodes=2,
                   maddpg_train_every=8, maddpg_lr=1e-3)


SEEING = TINY.replace(net=dataclasses.replace(
    TINY_NET, image_encoding="onehot", own_cell_channel=True, relative_coords=True,
    position_scale="grid"))


@pytest.mark.parametrize("config", [TINY, SEEING], ids=["raw", "input-options"])
def test_learner_shapes_and_metrics(config):
    # regression: with the per-agent input options, the evaluation's sampled actions called
    # the actors without the agents' positions (a conv kernel shape error)
    learner = make_maddpg(config)
    state = jax.eval_shape(learner.init, jax.random.PRNGKey(0))
    env = learner.env
    cap = config.maddpg.buffer_episodes * env.max_steps
    assert state.buffer.data.obs.image.shape == (cap, env.height, env.width, 3)
    assert state.buffer.data.next_obs.image.dtype == jnp.uint8
    assert state.buffer.data.actions.shape == (cap, env.num_agents)
    leaves = jax.tree.leaves(state.actor_params)
    assert all(x.shape[0] == env.num_agents for x in leaves)  # one actor per agent
    _, metrics = jax.eval_shape(learner.chunk, state)
    for k in ("eval_return", "train_return", "train_episodes", "entropy", "critic_loss",
              "actor_loss", "q_mean", "ja_bonus", "divergence", "first_nonfinite_update",
              "env_steps"):
        assert k in metrics and metrics[k].shape == (), k


def _rows(path):
    with open(path / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "steps_per_s"} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    from jaxja.run.runner import Run

    full, part = tmp_path_factory.mktemp("full"), tmp_path_factory.mktemp("part")
    # two seeds, vmapped in one program as the runner does
    final_full = Run(TINY, full, num_seeds=2, progress=False).train()
    Run(TINY, part, num_seeds=2, progress=False).train(stop_after=2)
    rows_part = _rows(part)
    final_part = Run(None, part, resume=True, progress=False).train()
    return full, part, final_full, final_part, rows_part


@pytest.mark.slow
def test_same_seed_same_metrics(tiny_runs):
    full, _, _, _, rows_part = tiny_runs
    rows = _rows(full)
    assert TINY.num_chunks == 3 and len(rows) == 2 * 3 and len(rows_part) == 2 * 2
    assert rows[:4] == rows_part  # two independently built runs of the same seeds agree
    seed0, seed1 = rows[0], rows[1]
    assert (seed0["seed"], seed1["seed"]) == ("0", "1")
    assert seed0["critic_loss"] != seed1["critic_loss"]  # the seeds differ
    for r in rows:
        assert int(r["first_nonfinite_update"]) == -1
        assert np.isfinite(float(r["critic_loss"]))  # learning started in the first chunk
    assert int(rows[-1]["grad_steps"]) == 3 * gradient_steps_per_update(TINY)
    assert int(rows[-1]["buffer_size"]) == 40  # 96 steps into 2 episodes x 20 steps
    assert int(rows[-1]["env_steps"]) == 96


@pytest.mark.slow
def test_resume_equals_uninterrupted(tiny_runs):
    full, part, final_full, final_part, _ = tiny_runs
    assert _rows(full) == _rows(part)
    chex.assert_trees_all_equal(final_full, final_part)


# Berries only (+1 to the collector), 2 agents with centralised critics on a 6x6 grid. Shorter
# horizons and faster targets than the paper's (gamma 0.8, tau 0.1) so that a minute of CPU
# shows learning; the paper's lr 1e-2.
LEARN = TrainConfig().replace(
    method="maddpg", env="StagHunt-NoStag", env_overrides=(("size", 6), ("max_steps", 50)),
    net=NetConfig(conv_filters=16, num_heads=2, head_dim=16, lstm_size=16, fc_sizes=(64,)),
    num_envs=16, rollout_len=16, eval_every=4096, total_steps=14 * 4096, eval_episodes=32,
    gamma=0.8, maddpg_tau=0.1, maddpg_lr=1e-2, maddpg_batch_size=256,
    maddpg_buffer_episodes=100, maddpg_train_every=16)


@pytest.mark.slow
def test_learns_to_collect_berries():
    learner = make_maddpg(LEARN)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    evaluate = jax.jit(learner.evaluate)
    key = jax.random.PRNGKey(123)
    untrained = float(evaluate(learner.policy_params(state), key)["eval_return"])
    chunk = compiled(learner.chunk, state)
    evals, train = [], []
    for _ in range(LEARN.num_chunks):
        state, m = chunk(state)
        assert int(m["first_nonfinite_update"]) == -1
        evals.append(float(m["eval_return"]))
        train.append(float(m["train_return"]))
    learned = float(evaluate(learner.policy_params(state), key)["eval_return"])
    print(f"untrained greedy {untrained:.2f}, exploring in the first chunk {train[0]:.2f}, "
          f"evaluations {np.round(evals, 2).tolist()}, final greedy {learned:.2f}")
    assert learned > untrained + 5.0
    assert learned > 2.0 * train[0]  # also well above the near-uniform exploring policy
    assert max(evals[-3:]) > untrained + 5.0


def _actor_loss_setup():
    """A fresh actor and critic (agent 1 of 3) on a random batch: (nets, actor params, critic
    params, the loss's arguments after the key, the actor's logits)."""
    from jaxja.agents.feedforward import CentralCritic
    from jaxja.agents.networks import scalar_inputs
    from jaxja.agents.policy import FeedForwardAgents
    from jaxja.algos.hparams import settings
    from jaxja.algos.maddpg import Nets

    cfg = SEEING.net
    rng = np.random.default_rng(5)
    obs = _obs(rng, 6, 3, size=5, k=0)
    agents = FeedForwardAgents(cfg, 3)
    nets = Nets(agents, CentralCritic(cfg), None, settings(SEEING.replace(gamma=0.9)))
    scal = scalar_inputs(obs, cfg)  # [B, A, F]
    actions = jax.nn.one_hot(jnp.asarray(rng.integers(0, 7, (6, 3))), cfg.num_actions)
    k1, k2 = jax.random.split(jax.random.key(0))
    actor = agents.model.init(k1, obs.image[:, 0], scal[:, 0], obs.position[:, 0],
                              obs.direction[:, 0])
    critic = nets.critic.init(k2, obs.image[:, 0], scal, actions, obs.position, obs.direction)
    critic = jax.tree.map(lambda x: x + 0.1 * jnp.sign(x + 0.5), critic)  # a non-zero head
    logits = agents.model.apply(actor, obs.image[:, 0], scal[:, 1], obs.position[:, 1],
                                obs.direction[:, 1])
    return nets, actor, critic, (obs.image[:, 0], scal, actions, obs), logits


def test_actor_loss_puts_the_own_sampled_action_in_its_critic():
    # -Q_1(s, a_0, sample_1, a_2) + 1e-3 mean(logits^2): agent 1's buffer action replaced by
    # the one-hot Gumbel sample of its logits (the key's), the others' kept
    from jaxja.algos.maddpg import LOGIT_REG, actor_loss

    nets, actor, critic, (image, scal, actions, obs), logits = _actor_loss_setup()
    for seed in range(3):
        key = jax.random.key(seed)
        own = gumbel_softmax(key, logits, 1.0)
        q = nets.critic.apply(critic, image, scal, actions.at[:, 1].set(own), obs.position,
                              obs.direction)
        want = -float(q.mean()) + LOGIT_REG * float((logits ** 2).mean())
        got = float(actor_loss(nets, actor, critic, jnp.int32(1), key, image, scal, actions,
                               obs))
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    grad = jax.grad(actor_loss, argnums=1)(nets, actor, critic, jnp.int32(1),
                                            jax.random.key(0), image, scal, actions, obs)
    assert any(float(jnp.abs(g).max()) > 0 for g in jax.tree.leaves(grad))  # straight through


def test_targets_bootstrap_from_the_target_actors_samples_and_target_critics():
    # y_i = r_i + gamma * Q'_i(s', a'), a' the hard Gumbel samples of the target actors (one
    # draw for all of them), computed here one critic at a time
    from types import SimpleNamespace

    from jaxja.agents.networks import scalar_inputs
    from jaxja.algos.maddpg import targets_of

    nets, actor, critic, (image, scal, actions, obs), _ = _actor_loss_setup()
    rng = np.random.default_rng(9)
    num_agents, batch_size = 3, image.shape[0]
    stack = lambda p: jax.tree.map(  # noqa: E731
        lambda x: jnp.stack([x, 1.1 * x + 0.05, 0.9 * x - 0.05]), p)
    st = SimpleNamespace(target_actor_params=stack(actor), target_critic_params=stack(critic))
    nxt = _obs(rng, batch_size, num_agents, size=5, k=0)
    rewards = rng.normal(size=(batch_size, num_agents)).astype(np.float32)
    batch = replay.make_transitions(obs, jnp.asarray(rng.integers(0, 7, (batch_size, num_agents))),
                                    jnp.asarray(rewards), {"final_obs": nxt, "terminated":
                                                           jnp.zeros((batch_size,), bool)})
    discount, key = jnp.full((batch_size,), 0.9), jax.random.key(0)
    y = np.asarray(targets_of(nets, st, batch, discount, key))
    n_img, n_scal = batch.next_obs.image, scalar_inputs(batch.next_obs, SEEING.net)
    next_logits = nets.agents.logits(st.target_actor_params, n_img, n_scal.swapaxes(0, 1),
                                     batch.next_obs.position.swapaxes(0, 1),
                                     batch.next_obs.direction.swapaxes(0, 1))  # [A, B, n]
    sampled = gumbel_softmax(key, next_logits, 1.0).swapaxes(0, 1)  # [B, A, n]
    for i in range(num_agents):
        params = jax.tree.map(lambda x, i=i: x[i], st.target_critic_params)
        q = np.asarray(nets.critic.apply(params, n_img, n_scal, sampled,
                                         batch.next_obs.position, batch.next_obs.direction))
        np.testing.assert_allclose(y[i], rewards[:, i] + 0.9 * q, rtol=1e-5, atol=1e-6)
    other = np.asarray(targets_of(nets, st, batch, discount, jax.random.key(1)))
    assert not np.allclose(other, y)  # the key draws the next actions
