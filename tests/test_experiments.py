"""The experiment scripts that docs/meetup-learning.md quotes still run against the product."""

import argparse
import importlib.util
import pathlib

EXPERIMENTS = pathlib.Path(__file__).resolve().parent.parent / "experiments"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_meetup_baselines_run_with_env_args():
    # regression: `baselines` imported a CLI helper that a refactor had renamed (ImportError)
    study = load("meetup_study")
    args = argparse.Namespace(env="Meetup", env_arg=["size=5", "max_steps=20"], episodes=8)
    out = study.baselines(args)
    walks = [v for k, v in out.items() if k.startswith("blind_forward_")]
    assert len(walks) == 5 and 0 <= out["random"]["meetings"] <= 1
    assert out["best_image_blind"]["meetings"] == max(w["meetings"] for w in walks)
    assert all(w["length"] <= 20 for w in [out["random"], *walks])
