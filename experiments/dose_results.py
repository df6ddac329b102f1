"""Write the dose-response sweeps' results into docs/results/dose/NAME/ and the tables of
docs/joint-attention.md from them (a sweep still running gives its evaluations so far).

    python experiments/dose_results.py --sweeps sweeps            # every sweep found
    python experiments/dose_results.py --sweeps sweeps --only grad-meetup

Each result is one or more `jaxja sweep` directories under --sweeps (the commands below, at
the commit named beside them), read together: values of one setting swept apart.
"""

from __future__ import annotations

import argparse
import pathlib

from jaxja.study.dose import fill_page, write_results

ROOT = pathlib.Path(__file__).resolve().parents[1]
STUDY = "--seeds 3 --total-steps 491520 --eval-every 40960"
SHORT = "--seeds 3 --total-steps 245760 --eval-every 40960"
SHARED = "--shared-keys true --own-cell-channel false --relative-coords false"
NO_BONUS = "--method ja --beta-max 0"
# the paper's network (appendix A) on the `small` preset's inputs and optimiser
PAPER_NET = "--conv-filters 64 --num-heads 4 --head-dim 16 --lstm-size 64 --fc-sizes 64,64"
# name: (the swept setting, the commit they trained at, {sweep directory: its flags})
SWEEPS = {
    "dose-meetup": ("beta_max", "67679f0", {
        "dose-meetup": f"--env Meetup --method ja --grid beta_max=0,0.01,0.03,0.1,0.3,1 {STUDY}"}),
    "grad-meetup": ("bonus_grad_coef", "9ba7537", {
        "grad0-meetup": f"--env Meetup {NO_BONUS} --grid bonus_grad_coef=0 {SHORT}",
        "grad-meetup": f"--env Meetup {NO_BONUS} --grid bonus_grad_coef=0.1,1 {SHORT}"}),
    "shared-meetup": ("beta_max", "9ba7537", {
        "shared-meetup": f"--env Meetup --method ja --grid beta_max=0,0.1,1 {SHORT} {SHARED}"}),
    "grad-staghunt": ("bonus_grad_coef", "9ba7537", {
        "grad-staghunt": f"--env StagHunt {NO_BONUS} --grid bonus_grad_coef=0,0.1 {SHORT}",
        "grad-staghunt-s34": f"--env StagHunt {NO_BONUS} --grid bonus_grad_coef=0,0.1 --seeds 2 "
                             "--seed 3 --total-steps 245760 --eval-every 40960",
        "grad-staghunt-s59": f"--env StagHunt {NO_BONUS} --grid bonus_grad_coef=0,0.1 --seeds 5 "
                             "--seed 5 --total-steps 245760 --eval-every 40960"}),
    "dose-staghunt": ("beta_max", "9ba7537", {
        "dose-staghunt": f"--env StagHunt --method ja --grid beta_max=0,0.01,0.1,1 {SHORT}"}),
    "paper-net-staghunt": ("beta_max", "d6802d2", {
        "paper-net-staghunt": f"--env StagHunt --method ja --grid beta_max=0,0.01 {SHORT} "
                              f"{PAPER_NET}",
        "paper-net-staghunt-s34": "--env StagHunt --method ja --grid beta_max=0,0.01 --seeds 2 "
                                  f"--seed 3 --total-steps 245760 --eval-every 40960 {PAPER_NET}"}),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweeps", type=pathlib.Path, required=True, help="the sweeps' parent")
    ap.add_argument("--only", nargs="*", default=None, help="result names (default: all found)")
    args = ap.parse_args()
    out = ROOT / "docs" / "results" / "dose"
    for name, (setting, commit, parts) in SWEEPS.items():
        dirs = [args.sweeps / d for d in parts if (args.sweeps / d / "sweep.json").exists()]
        if not dirs or (args.only and name not in args.only):
            continue
        command = "; ".join(f"jaxja sweep {flags} --out sweeps/{d}" for d, flags in parts.items()
                            if args.sweeps / d in dirs)
        write_results(dirs, out / name, setting, command, commit)
        print(f"wrote {out / name}")
    page = ROOT / "docs" / "joint-attention.md"
    page.write_text(fill_locality(fill_page(page.read_text(), out), out))
    print(f"wrote {page}")


def fill_locality(text: str, results: pathlib.Path) -> str:
    """Each `<!-- locality:NAME SETTING -->...<!-- /locality -->` block written anew from
    results/NAME/locality.json, by attention_locality.py's table."""
    import json
    import re
    import sys

    sys.path.insert(0, str(ROOT / "experiments"))
    from attention_locality import table

    def block(m: re.Match) -> str:
        name, setting = m.group(1), m.group(2)
        data = json.loads((results / name / "locality.json").read_text())
        lines = [f"**{name}** at {data['env_steps']:,} env steps:", "",
                 *table(data["lanes"], setting)]
        return f"<!-- locality:{name} {setting} -->\n" + "\n".join(lines) + "\n<!-- /locality -->"

    return re.sub(r"<!-- locality:([\w.-]+) (\w+) -->.*?<!-- /locality -->", block, text,
                  flags=re.S)


if __name__ == "__main__":
    main()
