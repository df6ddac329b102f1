"""The `jaxja` command: train, resume, eval, attention, plot, and clear errors on bad input."""

import csv
import json

import imageio.v3 as iio
import pytest

from jaxja.cli.commands import main

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_cli")

TINY = ["--preset", "tiny", "--no-progress", "--total-steps", "256"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "ja"
    assert main(["train", "--env", "Meetup", "--method", "ja", "--seeds", "2", "--out",
                 str(out), *TINY]) == 0
    return out


def test_train_writes_the_run_directory(trained):
    for name in ("config.json", "run.json", "metrics.csv", "curves.png", "attention.png"):
        assert (trained / name).exists(), name
    assert (trained / "checkpoints").is_dir()
    header = (trained / "metrics.csv").read_text().splitlines()[0].split(",")
    for col in ("seed", "env_steps", "eval_return", "train_return", "ja_bonus", "divergence",
                "entropy", "steps_per_s"):
        assert col in header
    rows = (trained / "metrics.csv").read_text().splitlines()[1:]
    assert len(rows) == 2 * 2  # 2 seeds x 2 evaluation points
    config = json.loads((trained / "config.json").read_text())
    assert config["method"] == "ja" and config["env"] == "Meetup"


def test_existing_directory_is_refused_and_untouched(trained, capsys):
    before = (trained / "metrics.csv").read_text()
    assert main(["train", "--out", str(trained), *TINY]) == 1
    assert "--resume" in capsys.readouterr().err
    assert (trained / "metrics.csv").read_text() == before


def test_resume_of_a_finished_run_adds_nothing(trained):
    before = (trained / "metrics.csv").read_text()
    assert main(["train", "--out", str(trained), "--resume", "--no-progress",
                 "--no-attention"]) == 0
    assert (trained / "metrics.csv").read_text() == before


def test_eval_on_a_variant_writes_json(trained, tmp_path):
    out = tmp_path / "eval.json"
    assert main(["eval", "--run", str(trained), "--env", "Meetup-MultiTarget", "--env-arg",
                 "size=5", "--episodes", "3", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["env"] == "Meetup-MultiTarget" and result["episodes"] == 3
    with open(trained / "metrics.csv", newline="") as f:  # the checkpoint read is named
        assert result["env_steps"] == int(list(csv.DictReader(f))[-1]["env_steps"])
    assert len(result["per_seed"]["eval_return"]) == 2


def test_eval_with_epsilon_adds_an_epsilon_greedy_pass(trained, tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert main(["eval", "--run", str(trained), "--episodes", "2", "--epsilon", "0.05",
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["epsilon"] == 0.05
    for k in ("eval_return", "eval_stoch_return", "eval_eps_return", "eval_eps_meetings"):
        assert len(result["per_seed"][k]) == 2, k
    assert main(["eval", "--run", str(trained), "--epsilon", "2", "--json",
                 str(tmp_path / "bad.json")]) == 2
    assert "epsilon=2.0: must be in [0, 1]" in capsys.readouterr().err
    assert not (tmp_path / "bad.json").exists()


def test_eval_refuses_another_number_of_agents(trained, capsys):
    assert main(["eval", "--run", str(trained), "--env", "StagHunt", "--episodes", "2"]) == 2
    assert "agents" in capsys.readouterr().err


def test_attention_gif_and_plot(trained, tmp_path):
    gif = tmp_path / "att.gif"
    assert main(["attention", "--run", str(trained), "--out", str(gif), "--steps", "5"]) == 0
    assert gif.stat().st_size > 0
    assert main(["attention", "--run", str(trained), "--out", str(gif)]) == 2  # no overwrite
    figure = tmp_path / "att.png"  # the readable figure: steps x (scene + one panel per agent)
    assert main(["attention", "--run", str(trained), "--out", str(figure)]) == 0
    height, width = iio.imread(figure).shape[:2]
    assert width >= 600 and height >= 600, (width, height)
    assert main(["attention", "--run", str(trained), "--out", str(tmp_path / "a.jpg")]) == 2
    png = tmp_path / "cmp.png"
    assert main(["plot", "--runs", str(trained), "--out", str(png)]) == 0
    assert png.stat().st_size > 0


@pytest.mark.parametrize("argv, message", [
    (["--method", "qmix"], "method='qmix'"),
    (["--env", "Meetpu"], "Did you mean"),
    (["--total-steps", "0"], "total_steps=0"),
    (["--num-envs", "6", "--num-minibatches", "4"], "not divisible"),
    (["--preset", "huge"], "unknown preset"),
    (["--env-arg", "size"], "key=value"),
    (["--env-arg", "colour=3"], "no setting colour"),
])
def test_bad_input_fails_before_compiling(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--preset", "tiny", *argv]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    ([], "needs at least one --grid"),
    (["--grid", "lr=1e-3,x"], "could not convert"),
    (["--grid", "lr=1e-3", "--method", "qmix"], "method='qmix'"),
    (["--grid", "num_envs=8,6", "--num-minibatches", "4"], "not divisible"),
    (["--grid", "lr=1e-3", "--coordinator", "nohost"], "must be HOST:PORT"),
])
def test_bad_sweeps_fail_before_compiling(tmp_path, capsys, argv, message):
    out = tmp_path / "sweep"
    assert main(["sweep", "--out", str(out), "--preset", "tiny", *argv]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_train_and_sweep_take_the_same_flags():
    from jaxja.cli.commands import _parser

    subs = _parser()._subparsers._group_actions[0].choices
    train = {a.dest for a in subs["train"]._actions}
    sweep = {a.dest for a in subs["sweep"]._actions}
    assert train - sweep == {"no_attention", "tensorboard"}
    assert sweep - train == {"grid"}


def test_every_config_field_has_a_flag_whose_help_names_its_default():
    import dataclasses

    from jaxja.cli.commands import _NOT_FLAGS, _parser
    from jaxja.config import TrainConfig
    from jaxja.config.net import NetConfig

    train = _parser()._subparsers._group_actions[0].choices["train"]
    actions = {a.dest: a for a in train._actions}
    fields = [f for f in dataclasses.fields(TrainConfig) if f.name not in _NOT_FLAGS]
    fields += list(dataclasses.fields(NetConfig))
    assert {"clip_threshold", "conv_filters", "fc_sizes", "scan_unroll"} <= {f.name for f in fields}
    for f in fields:
        assert f.name in actions, f"no flag for {f.name}"
        action = actions[f.name]
        assert action.option_strings == ["--" + f.name.replace("_", "-")]
        default = ",".join(map(str, f.default)) if isinstance(f.default, tuple) else str(f.default)
        assert f"default {default}" in action.help, (f.name, action.help)
    for name in ("env", "method", "env_arg"):  # the fields with flags of their own
        assert name in actions


def test_net_and_train_flags_reach_the_config():
    from jaxja.cli.commands import _parser, _train_config

    args = _parser().parse_args(["train", "--out", "x", "--preset", "tiny", "--conv-filters",
                                 "6", "--fc-sizes", "5,7", "--clip-threshold", "0.3",
                                 "--scan-unroll", "true", "--env-arg", "size=6",
                                 "--env-arg", "num_clutter=[1]"])
    cfg = _train_config(args)
    assert cfg.net.conv_filters == 6 and cfg.net.fc_sizes == (5, 7)
    assert cfg.net.lstm_size == 8  # the rest of the tiny preset's network stays
    assert cfg.clip_threshold == 0.3 and cfg.net.scan_unroll is True
    assert dict(cfg.env_overrides) == {"size": 6, "num_clutter": (1,)}


def test_env_overrides_parse_the_same_everywhere():
    from jaxja_envs.overrides import parse_overrides

    assert parse_overrides(["a=8", "b=0.5", "c=true", "d=True", "e=(1, 4)", "f=[1, 4]",
                            "g=jsd"]) == dict(a=8, b=0.5, c=True, d=True, e=(1, 4), f=(1, 4),
                                              g="jsd")
    with pytest.raises(ValueError, match="--set expects key=value"):
        parse_overrides(["size"], "--set")
