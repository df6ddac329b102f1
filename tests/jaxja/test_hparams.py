"""Traced settings: a chunk given its settings as inputs trains what the same chunk with them
as constants trains; attention is ja with a zero bonus weight either way; the bonus schedule
is the same for a traced warm-up."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxja.agents import bonus
from jaxja.algos.hparams import (
    MADDPG_SETTINGS,
    PPO_SETTINGS,
    MADDPGSettings,
    PPOSettings,
    hparams,
    settings,
)
from jaxja.algos.ppo import make_ppo
from jaxja.config import preset


def test_hparams_hold_every_traced_setting_and_no_bonus_for_attention():
    ja = preset("tiny", env="Meetup", method="ja", lr=3e-3, beta_max=0.05)
    att = ja.replace(method="attention")
    assert set(hparams(ja)) == set(PPO_SETTINGS)
    assert hparams(ja)["lr"] == np.float32(3e-3) and hparams(ja)["beta_max"] == np.float32(0.05)
    assert hparams(att)["beta_max"] == 0.0
    assert hparams(ja, rows=3)["gamma"].shape == (3,)
    assert settings(att).beta_max == 0.0 and settings(ja).beta_max == np.float32(0.05)
    assert settings(ja.replace(method="ippo")).beta_max == 0.0
    traced = jnp.float32(0.3)
    hs = settings(att, {"beta_max": traced})  # a traced value is used as it is
    assert hs.beta_max is traced and isinstance(hs, PPOSettings)
    assert hs.lr == np.float32(3e-3) and att.beta_max == 0.05


def test_maddpg_settings_read_the_nested_config_by_their_flat_names():
    cfg = preset("tiny", env="Meetup", method="maddpg", maddpg_lr=3e-3, maddpg_tau=0.05,
                 gamma=0.9)
    assert set(hparams(cfg)) == set(MADDPG_SETTINGS)
    hs = settings(cfg, {"maddpg_tau": jnp.float32(0.2)})
    assert isinstance(hs, MADDPGSettings)
    assert (hs.lr, hs.gamma, hs.tau) == (np.float32(3e-3), np.float32(0.9), np.float32(0.2))


@pytest.mark.parametrize("warmup", [0, 1000])
def test_the_bonus_schedule_is_the_same_for_a_traced_warm_up(warmup):
    steps = np.array([0, 250, 1000, 5000])
    expected = 0.2 * (np.clip(steps / warmup, 0, 1) if warmup else np.ones(4))
    traced = jax.jit(bonus.beta_schedule)(steps, jnp.float32(0.2), jnp.float32(warmup))
    np.testing.assert_allclose(np.asarray(traced), expected, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(bonus.beta_schedule(steps, 0.2, warmup)), expected,
                               rtol=1e-6)


@pytest.mark.slow
def test_traced_settings_train_what_constant_settings_train():
    cfg = preset("tiny", env="Meetup", method="ja", lr=2e-3, ent_coef=0.03, beta_warmup_steps=64)
    learner = make_ppo(cfg)
    state = jax.jit(learner.init)(jax.random.PRNGKey(4))
    hp = {k: jnp.asarray(v) for k, v in hparams(cfg).items()}
    const_state, const_metrics = jax.jit(learner.chunk)(state)
    traced_state, traced_metrics = jax.jit(learner.chunk)(state, hp)
    for k in const_metrics:
        np.testing.assert_allclose(np.asarray(traced_metrics[k]), np.asarray(const_metrics[k]),
                                   rtol=1e-5, atol=1e-6, err_msg=k)
    for a, b in zip(jax.tree.leaves(traced_state.params), jax.tree.leaves(const_state.params),
                    strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
    assert float(traced_metrics["beta"]) > 0
