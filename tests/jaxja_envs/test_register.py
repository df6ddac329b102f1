"""register(): users' own environments under a name, seen by make() and registered(); the
README's custom-environment example runs as written (extracted from README.md)."""

import pathlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxja_envs
from jaxja_envs import constants as C
from jaxja_envs import registry
from tests.jaxja_envs.helpers import compiled

README = pathlib.Path(__file__).parents[2] / "README.md"


@pytest.fixture
def clean_registry():
    before = dict(registry._REGISTRY)
    yield
    registry._REGISTRY.clear()
    registry._REGISTRY.update(before)


def test_register_a_class_with_settings(clean_registry):
    jaxja_envs.register("Meetup-Tiny", jaxja_envs.Meetup, size=6, num_agents=2,
                        num_landmarks=1)
    assert "Meetup-Tiny" in jaxja_envs.registered()
    env = jaxja_envs.make("Meetup-Tiny")
    assert (env.size, env.num_agents, env.num_landmarks) == (6, 2, 1)
    assert jaxja_envs.make("Meetup-Tiny", size=7).size == 7  # overrides on top
    with pytest.raises(TypeError, match="no setting num_stags"):
        jaxja_envs.make("Meetup-Tiny", num_stags=1)


def test_existing_names_need_overwrite(clean_registry):
    with pytest.raises(ValueError, match="'Meetup' is already registered.*overwrite=True"):
        jaxja_envs.register("Meetup", jaxja_envs.Meetup, size=6)
    assert jaxja_envs.make("Meetup").size == 12  # unchanged
    jaxja_envs.register("Meetup", jaxja_envs.Meetup, size=6, overwrite=True)
    assert jaxja_envs.make("Meetup").size == 6


def test_bad_settings_fail_at_register_and_leave_nothing(clean_registry):
    with pytest.raises(TypeError, match="no setting num_coins"):
        jaxja_envs.register("Broken", jaxja_envs.StagHunt, num_coins=3)
    with pytest.raises(ValueError, match="size=2 is out of range"):
        jaxja_envs.register("Broken", jaxja_envs.StagHunt, size=2)
    assert "Broken" not in jaxja_envs.registered()
    with pytest.raises(ValueError, match="non-empty string"):
        jaxja_envs.register("", jaxja_envs.StagHunt)
    with pytest.raises(TypeError, match="neither"):
        jaxja_envs.register("Nothing", 3)


def test_register_a_factory(clean_registry):
    def factory(size=6, **settings):
        return jaxja_envs.StagHunt(size=size, num_stags=1, **settings)

    jaxja_envs.register("OneStag", factory, num_agents=3)
    env = jaxja_envs.make("OneStag", size=7)
    assert (env.size, env.num_agents, env.num_stags) == (7, 3, 1)


def _readme_snippet() -> str:
    text = README.read_text()
    match = re.search(r"<!-- custom-env -->\s*```python\n(.*?)```", text, re.S)
    assert match, "README.md lost its custom-environment example (<!-- custom-env -->)"
    return match.group(1)


def test_readme_custom_environment(clean_registry):
    code = _readme_snippet()
    assert len(code.strip().splitlines()) < 30
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102
    assert "Corridor" in jaxja_envs.registered()
    env = scope["env"]
    assert env == jaxja_envs.make("Corridor", max_steps=100)
    # The map as the README draws it, and its rule: agents meet -> +1 each, episode over.
    reset_to, step_in_order, _ = compiled(env)
    obs, state = env.reset(jax.random.key(0))
    assert obs.position.tolist() == [[1, 1], [4, 4]]
    assert obs.image[0, 2, 2, 0] == C.WALL
    _, state = reset_to(jax.random.key(0), state.grid, jnp.array([[1, 1], [3, 1]]),
                        jnp.array([0, 2]))
    obs, state, reward, done, info = step_in_order(jax.random.key(1), state,
                                                   jnp.array([C.FORWARD, C.LEFT]),
                                                   jnp.array([0, 1]))
    np.testing.assert_array_equal(reward, [1.0, 1.0])
    assert bool(done) and bool(info["terminated"])
