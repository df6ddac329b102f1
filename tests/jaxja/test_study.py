"""`jaxja reproduce`: the smoke budget end to end (every claim gets a section with a verdict,
figures and numbers; a second invocation trains nothing), and the pieces its verdicts rest on."""

import json
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from jaxja.cli.commands import main
from jaxja.figures.attention import mutual_cells, pick_steps
from jaxja.study import CLAIMS, measures, reproduce, stats
from jaxja.study.execute import chunks_done, run_dir, train_runs
from jaxja.study.matrix import BUDGETS, claim_runs, parse_claims, run_specs

# Its module-scoped fixture is costly: keep the module on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_study")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "smoke"
    assert main(["reproduce", "--budget", "smoke", "--out", str(out), "--no-progress"]) == 0
    return out


def test_every_claim_has_a_section_with_a_verdict(smoke):
    report = (smoke / "REPORT.md").read_text()
    results = json.loads((smoke / "results.json").read_text())
    assert set(results["claims"]) == set(CLAIMS)
    for claim, section in results["claims"].items():
        assert section["verdict"] in (stats.REPRODUCED, stats.NOT_REPRODUCED,
                                      stats.INCONCLUSIVE), claim
        assert f'<a id="{claim}"></a>' in report
        for figure in section["figures"]:
            assert (smoke / figure).stat().st_size > 1000, figure
    assert "## What was run" in report
    for name in run_specs(BUDGETS["smoke"], 2):
        assert f"| {name} |" in report


def test_the_numbers_come_from_the_runs(smoke):
    """The Meetup table's ja row is the mean and std over seeds of its last 3 evaluations."""
    results = json.loads((smoke / "results.json").read_text())
    rows = list(csv_rows(run_dir(smoke, "meetup-ja") / "metrics.csv"))
    by_seed = {}
    for r in rows:
        by_seed.setdefault(r["seed"], []).append(float(r["eval_return"]))
    finals = np.array([np.mean(v[-3:]) for v in by_seed.values()])
    got = results["runs"]["meetup-ja"]["final_eval_return"]
    assert got["mean"] == pytest.approx(finals.mean(), abs=1e-6)
    assert got["std"] == pytest.approx(finals.std(), abs=1e-6)
    assert f"| ja | 256 | {stats.fmt(finals)} |" in (smoke / "REPORT.md").read_text()


def test_the_meetup_table_gives_the_sampled_policys_meetings(smoke):
    """Its last column is each run's stochastic meeting rate (MADDPG's greedy actors stall)."""
    from jaxja.study.claims import _label

    report = (smoke / "REPORT.md").read_text().splitlines()
    header = report.index("| run | steps | eval_return | eval_meetings | eval_length | "
                          "eval_stoch_return | eval_stoch_meetings |")
    for name in ("meetup-ja", "meetup-maddpg"):
        by_seed = {}
        for r in csv_rows(run_dir(smoke, name) / "metrics.csv"):
            by_seed.setdefault(r["seed"], []).append(float(r["eval_stoch_meetings"]))
        finals = np.array([np.mean(v[-3:]) for v in by_seed.values()])
        row = next(line for line in report[header + 2:] if line.startswith(f"| {_label(name)} |"))
        assert row.endswith(f"| {stats.fmt(finals)} |"), row


def csv_rows(path: pathlib.Path):
    import csv

    with open(path, newline="") as f:
        yield from csv.DictReader(f)


def test_generalisation_covers_the_variants(smoke):
    """Smoke evaluates the first variant of each env (the other budgets: all of them)."""
    results = json.loads((smoke / "results.json").read_text())
    numbers = results["claims"]["generalisation"]["numbers"]
    assert set(numbers["StagHunt"]["staghunt-ja"]) == {"StagHunt-Moving"}
    assert BUDGETS["cpu"].variants is None
    assert set(measures.variants("StagHunt")) == {
        "StagHunt-Moving", "StagHunt-NoStag", "StagHunt-AllStags", "StagHunt-Cluttered"}
    for env in numbers.values():
        for per_variant in env.values():
            for r in per_variant.values():
                assert "error" in r or len(r["eval_return"]) == 2


def test_the_experts_claim_keeps_the_expert_frozen(smoke):
    """The novices' run holds the expert run's agent 0 unchanged."""
    import jax

    from jaxja.run.finished import load_run

    expert_run, expert_state = load_run(run_dir(smoke, "tasklist-expert"))
    run, state = load_run(run_dir(smoke, "tasklist-novices-ja"))
    expert = jax.tree.map(lambda x: np.asarray(x[0, 0]), expert_state.params)
    for s in range(2):
        got = jax.tree.map(lambda x, s=s: np.asarray(x[s, 0]), state.params)
        jax.tree.map(np.testing.assert_array_equal, got, expert)


def test_resume_trains_nothing_and_keeps_the_report(smoke, monkeypatch):
    from jaxja.study.claims import ANALYSES

    specs = run_specs(BUDGETS["smoke"], 2)
    assert train_runs(specs.values(), smoke, progress=False) == []
    before = json.loads((smoke / "results.json").read_text())["claims"]["meetup"]
    measured = []
    counted = {c: (lambda ctx, c=c, f=f: measured.append(c) or f(ctx))
               for c, f in ANALYSES.items()}
    monkeypatch.setattr("jaxja.study.ANALYSES", counted)
    reproduce("smoke", smoke, only="meetup,staghunt", resume=True, progress=False)
    after = json.loads((smoke / "results.json").read_text())
    assert after["claims"]["meetup"]["lines"] == before["lines"]
    assert set(after["claims"]) == set(CLAIMS)  # the other claims are read back from the runs
    # regression: a claim measured for the report after an earlier claim was measured again
    # when its own turn came, its runs unchanged (the attention pictures were drawn twice)
    assert sorted(measured) == sorted(CLAIMS)


def test_a_started_study_needs_resume_and_the_same_settings(smoke, capsys):
    assert main(["reproduce", "--budget", "smoke", "--out", str(smoke), "--no-progress"]) == 2
    assert "--resume" in capsys.readouterr().err
    with pytest.raises(ValueError, match="other settings"):
        reproduce("smoke", smoke, seeds=3, resume=True, progress=False)


@pytest.mark.parametrize("args, message", [
    (["--budget", "huge"], "allowed smoke, cpu, paper"),
    (["--only", "meetup,stag"], "unknown claim"),
    (["--seeds", "1"], "at least 2 seeds"),
])
def test_bad_arguments_are_named_before_anything_runs(tmp_path, capsys, args, message):
    out = tmp_path / "study"
    assert main(["reproduce", "--out", str(out), "--no-progress", *args]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_claims_parse_in_report_order():
    assert parse_claims("cost,meetup") == ("meetup", "cost")
    assert parse_claims(None) == CLAIMS


def test_every_claim_run_is_planned_and_experts_come_first():
    specs = run_specs(BUDGETS["cpu"], 2)
    for claim in CLAIMS:
        assert set(claim_runs(claim)) <= set(specs)
    novices = specs["tasklist-novices-ja"]
    assert novices.needs == "tasklist-expert"
    assert novices.config.experts == "../tasklist-expert"  # beside it: the study can move
    assert novices.config.expert_positions(3) == (0,)
    assert specs["tasklist-alone-ja"].config.experts == ""
    assert dict(specs["meetup-ja"].config.env_overrides)["size"] == 8
    assert specs["meetup-ja-kl"].config.divergence == "kl"


class TestStats:
    def test_the_rliable_figures_match_a_direct_computation(self):
        rng = np.random.default_rng(3)
        a, b = rng.normal(1.0, 1.0, 8), rng.normal(0.0, 1.0, 8)
        c = stats.compare(a, b)
        # IQM: the mean of the middle half; P(a > b): over all pairs of seeds, ties count half
        assert c.iqm_a[0] == pytest.approx(np.mean(np.sort(a)[2:6]))
        assert c.iqm_b[0] == pytest.approx(np.mean(np.sort(b)[2:6]))
        pairs = (a[:, None] > b[None]) + 0.5 * (a[:, None] == b[None])
        assert c.improvement[0] == pytest.approx(pairs.mean())
        # the 95% intervals: percentiles of a plain bootstrap over seeds (one task, so the
        # stratified bootstrap is the plain one), computed here independently
        idx_a, idx_b = (rng.integers(0, 8, (20000, 8)) for _ in range(2))
        boot_iqm = np.mean(np.sort(a[idx_a], axis=1)[:, 2:6], axis=1)
        boot_p = [((x[:, None] > y[None]) + 0.5 * (x[:, None] == y[None])).mean()
                  for x, y in zip(a[idx_a[:4000]], b[idx_b[:4000]], strict=True)]
        for got, boot in ((c.iqm_a, boot_iqm), (c.improvement, boot_p)):
            # a bootstrap's percentiles are random and jump between few values: bracketed
            assert np.percentile(boot, 1.5) <= got[1] <= np.percentile(boot, 3.5)
            assert np.percentile(boot, 96.5) <= got[2] <= np.percentile(boot, 98.5)

    def test_the_verdict_comes_from_the_interval_of_p_improvement(self):
        a, b = np.array([1.0, 1.2, 1.1]), np.array([0.0, 0.1, 0.2])
        c = stats.compare(a, b)
        assert c.improvement == (1.0, 1.0, 1.0) and c.sign == stats.ABOVE
        assert stats.compare(b, a).sign == stats.BELOW
        overlap = stats.compare(np.array([1.0, 3.0, 2.2]), np.array([2.0, 2.5, 1.5]))
        assert overlap.improvement[1] < 0.5 < overlap.improvement[2]
        assert overlap.sign == stats.SAME
        assert stats.compare(a, b) == c  # a fixed bootstrap seed: the same digits each time

    def test_one_seed_tells_nothing_apart(self):
        assert stats.compare(np.array([5.0]), np.array([0.0])).sign == stats.SAME

    def test_iqm_curves_follow_the_evaluation_points(self):
        rows = [{"seed": s, "env_steps": t, "x": float(s + t)} for s in range(4)
                for t in (10, 20, 30)]
        steps, (iqm, low, high) = stats.iqm_curves(rows, "x")
        np.testing.assert_array_equal(steps, [10, 20, 30])
        np.testing.assert_allclose(iqm, [11.5, 21.5, 31.5])  # the middle two seeds: 1 and 2
        assert (low <= iqm).all() and (iqm <= high).all()

    def test_the_iqm_of_every_step_at_once_is_rliables_per_step(self):
        from rliable import metrics

        scores = np.random.default_rng(0).normal(size=(7, 2, 5))
        scores[3, 1, 2] = np.nan
        from scipy.stats import trim_mean

        got = stats.iqm_per_step(scores)
        np.testing.assert_allclose(got, [metrics.aggregate_iqm(scores[..., j])
                                         for j in range(5)], rtol=1e-12)  # NaN where it lacks
        np.testing.assert_array_equal(got, trim_mean(scores.reshape(14, 5), 0.25, axis=0))

    def test_the_aggregates_are_rliables_to_the_bit(self):
        """The bootstrap's IQM and P(x > y) give rliable's (scipy's) very numbers: ties,
        equal samples, NaN and one-run samples included, so reports keep their digits."""
        from rliable import metrics

        rng = np.random.default_rng(1)
        for i in range(3000):
            n, m = rng.integers(1, 11, 2)
            if i % 2:  # few distinct values: ties
                x, y = (rng.integers(0, 4, (k, 1)) * 0.1 for k in (n, m))
            else:
                x, y = rng.normal(size=(n, 1)), rng.normal(size=(m, 1))
            if i % 5 == 0:
                y = x.copy()
            if i % 7 == 0:
                x[rng.integers(n), 0] = np.nan
            for got, want in ((stats.improvement(x, y), metrics.probability_of_improvement(x, y)),
                              (stats.iqm(x), metrics.aggregate_iqm(x))):
                assert got == want or (np.isnan(got) and np.isnan(want)), (x, y, got, want)

    def test_ordered_verdict(self):
        """Every pair must hold; a gain not shown beyond the seeds' spread is not reproduced."""
        assert stats.ordered_verdict([">", ">"]) == stats.REPRODUCED
        assert stats.ordered_verdict([">", "~"]) == stats.NOT_REPRODUCED
        assert stats.ordered_verdict([">", "<"]) == stats.NOT_REPRODUCED
        assert stats.ordered_verdict([]) == stats.INCONCLUSIVE

    def test_pair_words_say_what_the_interval_says(self):
        apart = stats.compare(np.array([3.0, 4.0, 5.0]), np.array([0.0, 1.0, 2.0]))
        assert stats.pair_words("ja > ippo", apart) == "ja > ippo holds (P 1.00 [1.00, 1.00])"
        reversed_ = stats.compare(np.array([0.0, 1.0, 2.0]), np.array([3.0, 4.0, 5.0]))
        assert stats.pair_words("ja > ippo", reversed_).startswith("ja > ippo reversed (P 0.00")
        mixed = stats.compare(np.array([0.0, 2.0, 4.0]), np.array([1.0, 3.0, 5.0]))
        assert stats.pair_words("a > b", mixed).startswith("a > b not shown (P 0.33 [")

    def test_per_seed_means_over_training_or_the_last_points(self):
        rows = [{"seed": s, "env_steps": t, "x": float(s * 10 + t)}
                for s in (0, 1) for t in (3, 1, 2)]
        np.testing.assert_allclose(stats.per_seed(rows, "x"), [2.0, 12.0])
        np.testing.assert_allclose(stats.per_seed(rows, "x", last=1), [3.0, 13.0])
        np.testing.assert_allclose(stats.per_seed(rows, "x", upto=2), [1.5, 11.5])


def test_mutual_cells_are_in_every_agents_top_three():
    maps = np.zeros((2, 3, 3))
    maps[0].flat[[0, 1, 2]] = [0.5, 0.3, 0.2]
    maps[1].flat[[2, 5, 8]] = [0.6, 0.3, 0.1]
    want = np.zeros((3, 3), bool)
    want.flat[2] = True
    np.testing.assert_array_equal(mutual_cells(maps), want)


def test_pick_steps_stay_in_the_live_part_of_the_episode():
    alive = np.array([True] * 5 + [False] * 5)
    assert pick_steps(alive).tolist() == [0, 1, 3, 4]
    assert pick_steps(np.ones(250, bool)).tolist() == [0, 13, 26, 39]


def test_report_only_measures_a_partial_claim_on_its_finished_runs(smoke, tmp_path):
    """meetup-ippo without its last checkpoint (still training): the Meetup claim is measured
    on the other three and cannot be 'reproduced'; nothing is trained."""
    import shutil

    part = tmp_path / "part"
    shutil.copytree(smoke, part)
    checkpoints = run_dir(part, "meetup-ippo") / "checkpoints"
    shutil.rmtree(checkpoints / str(max(int(p.name) for p in checkpoints.iterdir()
                                        if p.name.isdigit())))
    reproduce("smoke", part, report_only=True, progress=False)
    meetup = json.loads((part / "results.json").read_text())["claims"]["meetup"]
    assert "not finished yet: meetup-ippo" in meetup["why"]
    assert meetup["verdict"] != stats.REPRODUCED
    assert "| ippo |" not in "\n".join(meetup["lines"])
    assert chunks_done(run_dir(part, "meetup-ippo")) == 1  # not trained further


@pytest.mark.slow
def test_a_study_killed_during_a_run_resumes_to_the_same_numbers(smoke, tmp_path):
    out, only = tmp_path / "study", ["--budget", "smoke", "--only", "divergences"]
    proc = subprocess.Popen([sys.executable, "-m", "jaxja", "reproduce", "--out", str(out),
                             "--no-progress", *only],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while proc.poll() is None and time.time() - t0 < 600:
        if len(list(out.glob("runs/*/checkpoints/1"))) >= 2:  # the second run has begun
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "results.json").exists()
    assert main(["reproduce", "--out", str(out), "--resume", "--no-progress", *only]) == 0
    got, want = (json.loads((d / "results.json").read_text()) for d in (out, smoke))
    assert got["claims"]["divergences"] == want["claims"]["divergences"]
    for name in claim_runs("divergences"):
        assert got["runs"][name]["final_eval_return"] == want["runs"][name]["final_eval_return"]


def test_the_paper_budgets_estimate_sums_its_matrix():
    """The header's GPU-time bound: every run's steps times its method's FLOPs per step, at
    the H100's peak; the FLOPs per step are the bench's own count (its committed results)."""
    from jaxja.study import report

    specs = run_specs(BUDGETS["paper"], BUDGETS["paper"].seeds)
    flops = sum(s.config.total_steps * s.lanes * (353e6 if s.config.method == "maddpg"
                                                  else 255e6) for s in specs.values())
    text = report._paper_budget()
    assert "20 runs of 5 seeds (tasklist-expert: 1)" in text  # the mechanism's: 4 betas x 5
    assert "2.15 billion env steps" in text
    assert f"{flops / 67e12 / 3600:.1f} hours on one H100" in text
    bench = json.loads((pathlib.Path(__file__).parents[2] / "bench" / "results"
                        / "train_throughput.json").read_text())
    for r in (r for r in bench if r["config"] == "paper" and not r.get("revision")):
        kind = "maddpg" if r["method"] == "maddpg" else "ppo"
        if r["method"] in ("ja", "maddpg"):  # attention and ippo have no bonus or fewer FLOPs
            per_step = r["flops_per_update"] / (r["num_envs"] * r["rollout_len"])
            assert per_step == pytest.approx(report.PAPER_FLOPS_PER_STEP[kind], rel=0.01)


def test_a_study_without_its_checkpoints_reports_the_same(smoke, tmp_path):
    """A committed study keeps what it measured, not its checkpoints: with every run's
    checkpoints removed, --report-only finds the runs finished, measures nothing again and
    keeps the attention pictures it drew."""
    import shutil

    bare = tmp_path / "bare"
    shutil.copytree(smoke, bare)
    for path in bare.glob("runs/*/checkpoints"):
        shutil.rmtree(path)
    evals = sorted(p.name for p in (bare / "evals").iterdir())
    reproduce("smoke", bare, report_only=True, progress=False)
    got, want = (json.loads((d / "results.json").read_text()) for d in (bare, smoke))
    assert got["claims"] == want["claims"]
    assert sorted(p.name for p in (bare / "evals").iterdir()) == evals
    assert got["claims"]["attention"]["figures"] == want["claims"]["attention"]["figures"]
    assert all(chunks_done(run_dir(bare, n)) == s.config.num_chunks
               for n, s in run_specs(BUDGETS["smoke"], 2).items())


def test_the_hours_are_counted_per_machine(tmp_path):
    """Each chunk's hours go to the machine its train call ran on (machines.jsonl); a run
    trained before machines were recorded is counted apart."""
    from jaxja.run.rundir import append_rows
    from jaxja.study.report import _chunk_hours, _hours_text

    specs = run_specs(BUDGETS["smoke"], 2)
    a, b = specs["meetup-ja"], specs["meetup-ippo"]
    steps = a.config.steps_per_chunk * a.seeds
    for spec, rates in ((a, (steps / 3600, steps / 1800)), (b, (steps / 7200,))):
        path = run_dir(tmp_path, spec.name)
        path.mkdir(parents=True)
        rows = [{"seed": s, "chunk": c, "steps_per_s": r} for c, r in enumerate(rates)
                for s in range(spec.seeds)]
        append_rows(path / "metrics.csv", ["seed", "chunk", "steps_per_s"], rows, 0)
    lines = [{"first_chunk": 0, "cpu": "X", "cores": 2}, {"first_chunk": 1, "cpu": "Y",
                                                          "cores": 1}]
    (run_dir(tmp_path, "meetup-ja") / "machines.jsonl").write_text(
        "\n".join(json.dumps(m) for m in lines) + "\n{cut short")
    hours = _chunk_hours(tmp_path, specs)
    assert hours == pytest.approx({"X, 2 cores": 1.0, "Y, 1 core": 0.5,
                                   "machine not recorded": 2.0})
    assert _hours_text(hours) == ("3.50 hours in all: 2.00 on machine not recorded, 1.00 on "
                                  "X, 2 cores, 0.50 on Y, 1 core")
    assert _hours_text({"X, 2 cores": 1.0}) == "1.00 hours in all (X, 2 cores)"


@pytest.mark.parametrize("greedy_goal, learned", [(0.4, False), (0.6, True)])
def test_the_expert_is_judged_by_the_goal_its_greedy_policy_reaches(tmp_path, greedy_goal,
                                                                     learned):
    """A high return (most of the tasks) is not the task list: the experts' verdict is
    inconclusive unless the expert's greedy policy reaches the goal in half its episodes."""
    from jaxja.study import claims

    specs = run_specs(BUDGETS["smoke"], 2)
    expert = [{"seed": 0, "chunk": c, "env_steps": 100.0 * c, "eval_return": 4.4,
               "eval_goals_reached": greedy_goal, "eval_stoch_goals_reached": 0.9}
              for c in range(4)]

    def novices(level):
        return [{"seed": s, "chunk": c, "env_steps": 100.0 * c, "eval_return": level,
                 "eval_return_agent1": level + s, "eval_return_agent2": level,
                 "eval_stoch_return": level, "eval_tasks_completed": level}
                for s in range(2) for c in range(4)]

    rows = {"tasklist-expert": expert, "tasklist-novices-ja": novices(3.0),
            "tasklist-novices-attention": novices(2.0), "tasklist-alone-ja": novices(1.0)}
    ctx = claims.Context(tmp_path, BUDGETS["smoke"], specs, _rows=rows)
    ctx.finished = lambda name: True
    section = claims.experts(ctx)
    assert ("the expert did not learn the task" in section.why) == (not learned)
    assert (section.verdict == stats.INCONCLUSIVE) == (not learned)
    assert f"in {stats.fmt(np.array([greedy_goal]))} of its greedy episodes" in section.lines[0]


def test_the_divergences_verdict_names_each_pair_and_its_interval(tmp_path):
    from jaxja.study import claims

    specs = run_specs(BUDGETS["smoke"], 2)

    def run(level):
        return [{"seed": s, "chunk": c, "env_steps": 100.0 * c, "eval_return": level + 0.1 * s,
                 "eval_meetings": 0.5} for s in range(3) for c in range(4)]

    (tmp_path / "evals").mkdir()
    (tmp_path / "evals" / "random-Meetup-meetup-ja.json").write_text('{"return": 1.0}')
    ctx = claims.Context(tmp_path, BUDGETS["smoke"], specs, _rows={
        "meetup-ja": run(9.0), "meetup-ja-kl": run(6.0), "meetup-ja-clipped_jsd": run(9.0)})
    ctx.finished = lambda name: True
    section = claims.divergences(ctx)
    assert section.verdict == stats.NOT_REPRODUCED
    same = np.array([9.0, 9.1, 9.2])
    tie = stats.interval(ctx.compare(same, same).improvement)
    assert section.why == ("a divergence differs beyond seed noise: jsd vs kl > (P 1.00 "
                           f"[1.00, 1.00]); jsd vs clipped_jsd ~ (P {tie})")


def test_the_report_says_how_much_memory_the_largest_program_needed(smoke):
    from jaxja.run.machine import read_machines
    from jaxja.run.memory import gb
    from jaxja.study.execute import run_dir

    needs = [(m["memory_bytes"], p.name) for p in (smoke / "runs").iterdir()
             for m in read_machines(p) if "memory_bytes" in m]
    assert needs, "every run records what its program needed"
    most, name = max(needs)
    assert f"The largest program, {name}'s, needed {gb(most)} of memory" in (
        smoke / "REPORT.md").read_text()
    assert run_dir(smoke, name).is_dir()


def test_the_report_names_the_code_that_trained_each_run(tmp_path):
    """machines.jsonl's code per `train` call; calls from before it was recorded are said so."""
    from jaxja.study.report import _code_text

    specs = run_specs(BUDGETS["smoke"], 2)
    lines = {"meetup-ja": ['{"first_chunk": 0, "jaxja": "0.1.0+abc1234"}',
                           '{"first_chunk": 1, "jaxja": "0.1.0+def5678"}'],
             "meetup-ippo": ['{"first_chunk": 0, "jaxja": "0.1.0+abc1234"}'],
             "staghunt-ja": ['{"first_chunk": 0}']}
    for name, text in lines.items():
        run_dir(tmp_path, name).mkdir(parents=True)
        (run_dir(tmp_path, name) / "machines.jsonl").write_text("\n".join(text) + "\n")
    assert _code_text(tmp_path, specs) == ("The runs' code: jaxja 0.1.0+abc1234 (2 runs), "
                                           "jaxja 0.1.0+def5678 (1 run), not recorded (1 run). ")
    assert _code_text(tmp_path / "none", specs) == ""


def test_what_was_run_says_how_far_each_run_trained(tmp_path):
    """A partial study's table: finished runs (from checkpoints or, committed without them,
    from metrics.csv), a run part of the way, and runs not started."""
    from jaxja.run.rundir import append_rows
    from jaxja.study.report import run_table

    specs = {n: s for n, s in run_specs(BUDGETS["cpu"], 3).items()
             if n in ("meetup-ja", "meetup-ippo", "mechanism-meetup-grad")}
    spec = specs["meetup-ja"]
    for name, chunks in (("meetup-ja", spec.config.num_chunks), ("meetup-ippo", 2)):
        run_dir(tmp_path, name).mkdir(parents=True)
        append_rows(run_dir(tmp_path, name) / "metrics.csv", ["seed", "chunk"],
                    [{"seed": s, "chunk": c} for c in range(chunks) for s in range(3)], 0)
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ")
            for line in run_table(specs, "small", tmp_path)[2:]}
    assert rows["meetup-ja"][5] == "all"
    assert rows["meetup-ippo"][5] == f"{2 * spec.config.steps_per_chunk:,}"
    assert rows["mechanism-meetup-grad"][5] == "not started"
    assert "bonus_grad_coef=0.1, beta_max=0.0" in rows["mechanism-meetup-grad"][7]


def _dose_rows(jsd_at_one: float, seeds: int = 3) -> list[dict[str, float]]:
    """A mechanism run's rows: beta 0 and 1, each seed's JSD with a little seed noise."""
    return [{"seed": s, "beta_max": b, "chunk": c, "env_steps": 100.0 * (c + 1),
             "divergence": (jsd_at_one if b else 0.6) + 0.01 * s, "eval_divergence": 0.5,
             "eval_shared_top_cell": 0.1, "attention_entropy": 1.0, "eval_meetings": 1.0,
             "eval_stags_hunted": 0.2, "eval_return": 3.0}
            for b in (0.0, 1.0) for s in range(seeds) for c in range(4)]


@pytest.mark.parametrize("meetup_jsd, staghunt_jsd, verdict", [
    (0.2, 0.3, stats.REPRODUCED), (0.2, 0.6, stats.NOT_REPRODUCED),
    (0.9, 0.9, stats.NOT_REPRODUCED)])
def test_the_mechanism_holds_where_a_beta_lowers_the_jsd_on_every_task(
        tmp_path, meetup_jsd, staghunt_jsd, verdict):
    """Beta 1's training JSD against beta 0's, per task, from one swept run each; a JSD that
    rises with beta (0.9) is no more joint than one that does not move."""
    from jaxja.study import claims

    specs = run_specs(BUDGETS["smoke"], 3)
    grad = [dict(r, divergence=0.05 + 0.01 * r["seed"], eval_stags_hunted=0.5)
            for r in _dose_rows(0.6) if r["beta_max"] == 0]
    for r in grad:
        del r["beta_max"]
    ctx = claims.Context(tmp_path, BUDGETS["smoke"], specs, _rows={
        "mechanism-meetup": _dose_rows(meetup_jsd), "mechanism-staghunt": _dose_rows(staghunt_jsd),
        "mechanism-meetup-grad": grad, "mechanism-staghunt-grad": grad})
    ctx.finished = lambda name: True
    section = claims.mechanism(ctx)
    assert section.verdict == verdict, section.why  # the reward's dose-response alone
    assert "StagHunt, gradient arm against beta 0: mean pairwise attention JSD <" in section.why
    assert "stags per greedy episode >" in section.why  # 0.5 against 0.2 on every seed
    assert "meetings per greedy episode ~" in section.why  # the same on every seed
    assert ("Meetup: lower JSD than beta 0 at the end and over training at beta 1"
            in section.why) == (meetup_jsd < 0.6)
    assert section.figures == ["figures/mechanism-meetup.png", "figures/mechanism-staghunt.png"]
    for figure in section.figures:
        assert (tmp_path / figure).stat().st_size > 1000
    iqm = section.numbers["Meetup"]["divergence"][1]["iqm"][0]
    assert iqm == pytest.approx(meetup_jsd + 0.01, abs=1e-9)  # the middle seed's, IQM of 3


def test_the_mechanism_trains_one_program_per_task_over_the_budgets_betas():
    for budget in BUDGETS.values():
        specs = run_specs(budget, 3)
        seeds = budget.mechanism_seeds or 3
        for task in ("meetup", "staghunt"):
            spec = specs[f"mechanism-{task}"]
            assert spec.config.method == "ja"
            assert spec.lanes == seeds * len(budget.betas) and budget.betas[0] == 0
            assert sorted({(r["seed"], r["beta_max"]) for r in spec.rows}) == sorted(
                (s, b) for s in range(seeds) for b in budget.betas)


def test_the_smoke_dose_response_compiles_no_program_of_its_own():
    """At the smoke budget each task's dose-response has its ja run's lanes and program
    settings, so the study compiles it once for both."""
    from jaxja.run.programs import program_config

    smoke = BUDGETS["smoke"]
    specs = run_specs(smoke, smoke.seeds)
    for task in ("meetup", "staghunt"):
        dose, ja = specs[f"mechanism-{task}"], specs[f"{task}-ja"]
        assert dose.lanes == ja.lanes == smoke.seeds
        assert program_config(dose.config) == program_config(ja.config)


def test_a_study_refuses_a_mechanism_run_of_other_betas(tmp_path):
    """A swept run already in the study must have the planned rows, not just the config."""
    from jaxja.run import rundir
    from jaxja.study.execute import check_same_run

    spec = run_specs(BUDGETS["smoke"], 2)["mechanism-meetup"]
    path = run_dir(tmp_path, spec.name)
    path.mkdir(parents=True)
    rows = [dict(r, beta_max=0.5 if r["beta_max"] else 0.0) for r in spec.rows]
    rundir.write_config(path, spec.config, spec.lanes, 0, rows)
    with pytest.raises(ValueError, match="the swept settings"):
        check_same_run(spec, path)
    rundir.write_config(path, spec.config, spec.lanes, 0, list(spec.rows))
    check_same_run(spec, path)  # the planned rows


def test_the_night_budget_answers_the_coordination_claims_within_a_night():
    """StagHunt past 3M env steps per run, ja, attention and ippo at the same steps, and
    every run of its claims planned; at the ~1,250 env-steps/s that 3 seeds of the `small`
    preset train at on 2 cores (bench/README.md), it fits in 12 hours."""
    night = BUDGETS["night"]
    specs = run_specs(night, night.seeds)
    assert night.steps["staghunt"] >= 3_000_000 and night.seeds >= 3
    for claim in night.claims:
        assert set(claim_runs(claim, night.methods)) <= set(specs), claim
    assert {s.config.method for s in specs.values()} == {"ja", "attention", "ippo"}
    assert len({specs[f"staghunt-{m}"].config.total_steps for m in night.methods}) == 1
    steps = sum(s.config.total_steps * s.lanes for s in specs.values())
    assert steps / 1250 / 3600 <= 12
    with pytest.raises(ValueError, match="unknown claim"):
        parse_claims("experts", night.claims)


def test_a_study_without_its_extra_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    """rliable is the `study` extra: without it `jaxja reproduce` stops in one line, before
    anything is written."""
    monkeypatch.setitem(sys.modules, "rliable", None)
    monkeypatch.setitem(sys.modules, "rliable.metrics", None)
    out = tmp_path / "study"
    assert main(["reproduce", "--budget", "smoke", "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "install the `study` extra" in err and 'pip install -e ".[study]"' in err, err
    assert not out.exists()
