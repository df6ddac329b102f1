"""The environments need jax, jaxlib, chex and numpy alone: `jaxja_envs` imports, makes,
resets and steps every base task with every other third-party package made unimportable
(the learner's, the study's, the plots', the adapters' peers)."""

import subprocess
import sys
import textwrap

BLOCKED = ("flax", "optax", "distrax", "orbax", "matplotlib", "imageio", "tqdm", "rliable",
           "arch", "pandas", "scipy", "gymnasium", "pettingzoo", "jaxmarl", "tensorboardX")


def test_the_environments_run_with_jax_chex_and_numpy_alone():
    script = textwrap.dedent(f"""
        import importlib.abc, sys

        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {BLOCKED!r}:
                    raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)

        sys.meta_path.insert(0, Block())
        import jax, jax.numpy as jnp, jaxja_envs
        for name in ("Meetup", "ColorGather", "StagHunt", "TaskList"):
            env = jaxja_envs.make(name)
            obs, state = env.reset(jax.random.key(0))
            actions = jnp.zeros(env.num_agents, jnp.int32)
            obs, state, reward, done, info = jax.jit(env.step)(jax.random.key(1), state, actions)
            assert reward.shape == (env.num_agents,), (name, reward.shape)
        loaded = sorted({{m.split(".")[0] for m in sys.modules}} & set({BLOCKED!r}))
        assert not loaded, loaded
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]
