"""Write the dose-response sweeps' results into docs/results/dose/NAME/ and the tables of
docs/joint-attention.md from them (a sweep still running gives its evaluations so far).

    python experiments/dose_results.py --sweeps sweeps --commit 67679f0
"""

from __future__ import annotations

import argparse
import pathlib

from jaxja.study.dose import fill_page, write_results

ROOT = pathlib.Path(__file__).resolve().parents[1]
STUDY = "--seeds 3 --total-steps 491520 --eval-every 40960"
BETAS = "--grid beta_max=0,0.01,0.03,0.1,0.3,1"
SHARED = "--shared-keys true --own-cell-channel false --relative-coords false"
PAPERNET = "--conv-filters 64 --num-heads 4 --head-dim 16 --lstm-size 64 --fc-sizes 64,64"
GRAD = "--beta-max 0 --grid bonus_grad_coef=0.01,0.1,1"
# name: (the swept setting, the sweep's flags)
SWEEPS = {
    "dose-meetup": ("beta_max", f"--env Meetup --method ja {BETAS} {STUDY}"),
    "grad-meetup": ("bonus_grad_coef", f"--env Meetup --method ja {GRAD} {STUDY}"),
    "shared-meetup": ("beta_max", f"--env Meetup --method ja {BETAS} {STUDY} {SHARED}"),
    "dose-staghunt": ("beta_max", f"--env StagHunt --method ja {BETAS} {STUDY}"),
    "grad-staghunt": ("bonus_grad_coef", f"--env StagHunt --method ja {GRAD} {STUDY}"),
    "shared-staghunt": ("beta_max", f"--env StagHunt --method ja {BETAS} {STUDY} {SHARED}"),
    "papernet-meetup": ("beta_max",
                        f"--env Meetup --method ja --grid beta_max=0,0.1 {STUDY} {PAPERNET}"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweeps", type=pathlib.Path, required=True, help="the sweeps' parent")
    ap.add_argument("--commit", required=True, help="the commit the sweeps trained at")
    ap.add_argument("--only", nargs="*", default=None, help="sweep names (default: all found)")
    args = ap.parse_args()
    out = ROOT / "docs" / "results" / "dose"
    for name, (setting, flags) in SWEEPS.items():
        found = (args.sweeps / name / "sweep.json").exists()
        if not found or (args.only and name not in args.only):
            continue
        command = f"jaxja sweep {flags} --out sweeps/{name}"
        write_results(args.sweeps / name, out / name, setting, command, args.commit)
        print(f"wrote {out / name}")
    page = ROOT / "docs" / "joint-attention.md"
    page.write_text(fill_page(page.read_text(), out))
    print(f"wrote {page}")


if __name__ == "__main__":
    main()
