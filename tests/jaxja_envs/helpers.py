"""What the env tests share: cheaper compiles, walled rooms from text, jit once per config."""

import functools

import jax
import jax.numpy as jnp

import jaxja_envs

# Cheaper XLA:CPU compiles: the programs are the same, only LLVM's effort is lower.
FAST = ({"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
        if jax.default_backend() == "cpu" else {})
jit = functools.partial(jax.jit, compiler_options=FAST)


def room(*rows: str):
    """(grid, pos, dirs) of interior rows (two characters a cell) inside a grey wall ring."""
    wall = "WE" * (len(rows[0]) // 2 + 2)
    return jaxja_envs.from_ascii("\n".join([wall, *(f"WE{r}WE" for r in rows), wall]))


@functools.cache
def compiled(env):
    """jit once per configuration (envs are frozen dataclasses: hashable)."""
    return jit(env.reset_to), jit(env.step_in_order), jit(jax.vmap(env.reset))


ROLLOUT_BATCH, ROLLOUT_STEPS = 4, 24


@functools.cache
def random_rollout(env):
    """jit(keys[B] -> (first obs, trajectory, in_space bool[3])): B envs of vmapped AutoReset
    steps, actions drawn from the action space. `in_space`: every observation, every final
    observation and every action lay in its space (computed inside the program). One program
    per configuration, shared by test_registry.py (the contract) and test_spaces.py (the
    bounds): a compile costs 2-3 s, and there are 40 configurations."""
    auto = jaxja_envs.AutoReset(env)
    obs_space, act_space = env.observation_space(), env.action_space()
    inside = jax.vmap(obs_space.contains)

    def run(keys):
        obs0, state = jax.vmap(auto.reset)(keys)
        step_keys = jax.vmap(lambda k: jax.random.split(
            jax.random.fold_in(k, 7), ROLLOUT_STEPS))(keys).swapaxes(0, 1)

        def body(state, k):
            actions = jax.vmap(act_space.sample)(jax.vmap(jax.random.fold_in, (0, None))(k, 1))
            obs, state, reward, done, info = jax.vmap(auto.step)(k, state, actions)
            ok = jnp.stack([inside(obs).all(), inside(info["final_obs"]).all(),
                            jax.vmap(act_space.contains)(actions).all()])
            return state, (ok, dict(obs=obs, reward=reward, done=done, actions=actions,
                                    terminated=info["terminated"], truncated=info["truncated"],
                                    final_obs=info["final_obs"], events=info["events"]))

        _, (ok, traj) = jax.lax.scan(body, state, step_keys)
        return obs0, traj, ok.all(0) & jnp.stack([inside(obs0).all(), True, True])

    return jax.jit(run, compiler_options=FAST)
