"""Gymnasium: one-agent settings pass Gymnasium's own env checker (every warning an error), the
registered ids make, and registering them never needs gymnasium to be installed."""

import subprocess
import sys

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import jaxja_envs  # noqa: E402
from jaxja_envs.adapters.gymnasium import GYMNASIUM_IDS  # noqa: E402

CHECKED = ["jaxja/Empty-5x5-v0", "jaxja/Meetup-SingleTarget-6x6-v0", "jaxja/TaskList-8x8-v0"]


# TaskList's extra holds the carried object's state, which is always 0 (a box's contents are
# hidden): its true bounds are [0, 0], and Gymnasium's checker warns about an equal minimum and
# maximum. That one warning is allowed; every other is an error.
@pytest.mark.filterwarnings("ignore:.*Box observation space maximum and minimum values are equal")
@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("env_id", CHECKED)
def test_check_env(env_id):
    env = gymnasium.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3


@pytest.mark.filterwarnings("error")
def test_entry_point_passes_check_env():
    env = jaxja_envs.gymnasium_env("Empty", size=5)
    assert isinstance(env, gymnasium.Env)
    check_env(env)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


@pytest.mark.filterwarnings("ignore:.*Box observation space maximum and minimum values are equal")
def test_registered_ids_make_and_reset():
    assert set(GYMNASIUM_IDS) <= set(gymnasium.registry)
    for env_id, (name, settings) in GYMNASIUM_IDS.items():
        env = gymnasium.make(env_id)
        assert env.unwrapped.env == jaxja_envs.make(name, **settings)
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs), env_id


def test_an_episode_ends_at_the_goal():
    env = jaxja_envs.gymnasium_env("Empty", size=5)
    obs, _ = env.reset(seed=1)
    total, terminated, truncated = 0.0, False, False
    rng = np.random.default_rng(0)
    for _ in range(env.env.max_steps):
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(0, 3)))
        total += reward
        if terminated or truncated:
            break
    assert terminated or truncated
    assert (total > 0) == terminated  # Empty ends at the goal, with MiniGrid's reward
    assert set(info["events"]) == {"goals_reached"}


def test_several_agents_are_refused():
    with pytest.raises(ValueError, match="num_agents=3.*num_agents=1"):
        jaxja_envs.gymnasium_env("Meetup")
    env = jaxja_envs.gymnasium_env("Meetup", size=6, num_agents=1)
    assert env.observation_space["image"].shape == (6, 6, 3)
    with pytest.raises(ValueError, match="render_mode"):
        jaxja_envs.gymnasium_env("Empty", render_mode="human")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not in"):
        env.step(7)


def test_import_without_gymnasium_or_pettingzoo():
    """With gymnasium unimportable, `import jaxja_envs` works and registers nothing; the
    adapters then name the extra to install."""
    code = (
        "import sys; sys.modules['gymnasium'] = None; sys.modules['pettingzoo'] = None\n"
        "import jaxja_envs\n"
        "try:\n"
        "    jaxja_envs.gymnasium_env('Empty')\n"
        "except ModuleNotFoundError as e:\n"
        "    assert 'jaxja[gymnasium]' in str(e), e\n"
        "try:\n"
        "    jaxja_envs.pettingzoo_env('Empty')\n"
        "except ModuleNotFoundError as e:\n"
        "    assert 'jaxja[pettingzoo]' in str(e), e\n"
        "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
