"""The figures draw with matplotlib's object API: importing jaxja and drawing every kind of
figure selects no backend and leaves pyplot untouched (a notebook keeps its own settings),
and each figure is a real PNG."""

import subprocess
import sys
import textwrap


def test_drawing_changes_nothing_in_matplotlib(tmp_path):
    script = textwrap.dedent(f"""
        import pathlib, sys
        import matplotlib
        matplotlib.use("svg")  # a backend of the user's own
        import numpy as np
        import jaxja
        from jaxja.figures.attention import attention_figure
        from jaxja.figures.curves import plot_runs
        from jaxja.figures.sweep import plot_sweep
        from jaxja.study.dose import dose_table, plot_dose

        out = pathlib.Path({str(tmp_path)!r})
        rows = [dict(seed=s, beta_max=b, env_steps=100.0 * c, eval_return=c + b + s,
                     divergence=0.5 - 0.1 * b, eval_divergence=0.5, eval_shared_top_cell=0.1,
                     attention_entropy=1.0, eval_meetings=0.2, chunk=c)
                for b in (0.0, 1.0) for s in range(3) for c in range(1, 4)]
        plot_runs({{"ja": rows}}, out / "curves.png")
        rng = np.random.default_rng(0)
        maps = rng.dirichlet(np.ones(25), (6, 2)).reshape(6, 2, 5, 5)
        images = np.zeros((6, 5, 5, 3), np.uint8)
        images[..., 0] = 1
        attention_figure(images, maps, np.ones(6, bool), out / "attention.png")
        plot_sweep([dict(beta_max=b, final_return_mean=1.0, final_return_std=0.1)
                    for b in (0.0, 1.0)], {{"beta_max": [0.0, 1.0]}}, out)
        table = dose_table(rows, "beta_max", "Meetup", reps=50)
        plot_dose(table, rows, out / "dose.png")
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
        assert "matplotlib.pyplot" not in sys.modules
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]
    for name in ("curves.png", "attention.png", "sweep_beta_max.png", "dose.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
