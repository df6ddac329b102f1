"""Command line: `python -m jaxja_envs list` and `python -m jaxja_envs render ...`.

    python -m jaxja_envs list
    python -m jaxja_envs render --env Meetup --steps 50 --seed 0 --out meetup.gif --tile 24
    python -m jaxja_envs render --env Meetup --set size=8 --set num_clutter=5 --out m8.gif

Bad input (an unknown environment, a bad setting, an existing output file, a missing
directory) prints one `error:` line and exits with code 2, before anything compiles.
"""

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from jaxja_envs.overrides import parse_overrides
from jaxja_envs.registry import make, registered


def _settings(env) -> str:
    return ", ".join(f"{f.name}={getattr(env, f.name)!r}" for f in dataclasses.fields(env))


def _list(args: argparse.Namespace) -> int:
    names = registered()
    sections = [("The paper's environments and variants:",
                 [n for n in names if not n.startswith("MultiGrid-")]),
                ("The original gym_multigrid ids (aliases with the original settings):",
                 [n for n in names if n.startswith("MultiGrid-")])]
    for i, (title, group) in enumerate(s for s in sections if s[1]):
        print(("\n" if i else "") + title)
        width = min(max(map(len, group)), 40)
        for name in group:
            env = make(name)
            print(f"  {name:<{width}}  {type(env).__name__}({_settings(env)})")
    return 0


def _render(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if not out.parent.is_dir():
        raise ValueError(f"cannot write {out}: directory {out.parent} does not exist")
    if out.exists() and not args.overwrite:
        raise ValueError(f"{out} already exists; pass --overwrite to replace it")
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    if args.tile < 3:
        raise ValueError(f"--tile must be >= 3, got {args.tile}")
    if not args.fps > 0:
        raise ValueError(f"--fps must be > 0, got {args.fps}")
    env = make(args.env, **parse_overrides(args.set, "--set"))

    import jax  # after the checks: bad input fails without starting JAX

    from jaxja_envs import render

    ro = render.rollout(env, jax.random.key(args.seed), args.steps)
    frames = render.render_rollout(ro, tile=args.tile)
    render.write_gif(frames, out, fps=args.fps, overwrite=args.overwrite)
    episodes = int(ro.done.sum())
    print(f"wrote {out}: {args.env}, {args.steps} random steps, {len(frames)} frames "
          f"({frames[0].shape[1]}x{frames[0].shape[0]} px), {episodes} episode end(s), "
          f"return per agent {ro.reward.sum(0).round(3).tolist()}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m jaxja_envs",
        description="Multi-agent MiniGrid worlds in JAX: list them, render random rollouts.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="print every registered environment with its settings")
    p.set_defaults(func=_list)
    p = sub.add_parser("render", help="render a random-policy rollout to a GIF")
    p.add_argument("--env", required=True, help="a registered name (see `list`)")
    p.add_argument("--steps", type=int, default=50, help="environment steps (default 50)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    p.add_argument("--out", required=True, help="the GIF to write")
    p.add_argument("--tile", type=int, default=32, help="pixels per cell (default 32)")
    p.add_argument("--fps", type=float, default=4, help="frames per second (default 4)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a setting of the env, e.g. --set size=8 (repeatable)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=_render)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, FileExistsError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `... list | head`: stop quietly
        sys.stdout = open(os.devnull, "w")  # closed at exit
        return 0


if __name__ == "__main__":
    sys.exit(main())
