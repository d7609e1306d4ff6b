"""The default study's wall time, stage by stage: this release beside a pinned earlier one.

Runs ``hexaplan plan`` on the embedded default (the paper's case: AIA, 180 x 500, seed 1,
refinement on, figures and report) as a user does, in a subprocess, and reads the stage
timings from ``summary.json`` (search, refinement, certification; the rest of the wall time
is writing the run folder, the figures and the report). Side by side, in the same run:

* ``this``: the current code (numba kernels, warm: a tiny run first fills numba's on-disk
  cache, whose one-time cost is printed separately);
* ``this, no safety limits``: the same with the four mechanism-safety limits removed from the
  config, the same problem as release 0.1.0 solved (it had only the five actuator limits);
* ``numpy path`` (``--numpy``): the current code with ``HEXAPLAN_NO_NUMBA=1``;
* ``0.1.0``: release 0.1.0 (commit 176eb1d), checked out into
  ``benchmarks/out/baseline-176eb1d`` with its own virtual environment (made once; pass
  ``--baseline-python PATH`` to use an existing installation instead, ``--no-baseline`` to
  skip it).

Then the ratio of each stage and of the total, and the fronts' quality in the task's own
hypervolume box (so that both are measured the same way), fastest time and smallest jerk; with
``--seeds N`` (default 3) also this release's and 0.1.0's fronts on seeds 2..N (untimed).
Machines are shared: run it on a quiet machine and repeat (``--repeats``) to see the spread;
the medians are printed.

Usage::

    python benchmarks/bench_speed.py [--repeats 1] [--numpy] [--no-baseline] [--seeds 3]
                                     [--baseline-python PATH] [--generations 500]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "out" / "speed"
BASELINE_COMMIT = "176eb1d"


def run_plan(python: str, out: Path, extra: list[str], env: dict | None = None) -> dict:
    """One ``hexaplan plan`` as a subprocess: wall time and the summary's timings."""
    cmd = [python, "-m", "hexaplan.cli", "plan", "--out", str(out), "--quiet"] + extra
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    summary = json.loads((out / "summary.json").read_text())
    t = summary["timings_s"]
    return {"search": t["search"], "refine": t["refine"], "certify": t["certify"],
            "plan": t["total"], "output": wall - t["total"], "wall": wall, "folder": out}


def front(folder: Path):
    import numpy as np

    with open(folder / "front.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    return np.array(rows[1:], dtype=float)[:, :3]


def quality(folder: Path, box) -> dict:
    from hexaplan.optimize.pareto import hypervolume

    F = front(folder)
    return {"hv": hypervolume(F, box), "t_min": float(F[:, 0].min()),
            "j_min": float(F[:, 2].min()), "e_min": float(F[:, 1].min()), "size": len(F)}


def uncertified(folder: Path) -> int:
    """Members of a saved front that this release's rigorous certification rejects (0.1.0
    checked its fronts on a 1 kHz grid only)."""
    import numpy as np

    from hexaplan.certify import certify_x
    from hexaplan.config import load_config
    from hexaplan.io import solution_from_dict
    from hexaplan.problem import make_problem

    problem = make_problem(load_config())
    members = json.loads((folder / "front.json").read_text())
    keys = ("control_points", "knots", "duration")
    X = [solution_from_dict(problem.layout, {k: m[k] for k in keys}, str(folder)) for m in members]
    return sum(not certify_x(problem, np.asarray(x)).passed for x in X)


def baseline_python(args) -> str | None:
    if args.no_baseline:
        return None
    if args.baseline_python:
        return args.baseline_python
    tree = HERE / "out" / f"baseline-{BASELINE_COMMIT}"
    py = tree / ".venv" / "bin" / "python"
    if not py.exists():
        print(f"building release 0.1.0 ({BASELINE_COMMIT}) in {tree} (once)...", flush=True)
        if not tree.exists():
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree),
                            BASELINE_COMMIT], check=True, capture_output=True)
        subprocess.run([sys.executable, "-m", "venv", str(tree / ".venv")], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "-e", str(tree)], check=True)
    return str(py)


def no_safety_config(path: Path) -> Path:
    from hexaplan.config import default_config_text

    text = default_config_text()
    text = re.sub(r"(?m)^(base_joint_angle|platform_joint_angle|leg_clearance|condition_number)"
                  r" = .*$", "", text)
    path.write_text(text)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--numpy", action="store_true", help="also the pure-numpy path")
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--baseline-python")
    parser.add_argument("--generations", type=int, default=None,
                        help="override the default 500 (all variants alike)")
    parser.add_argument("--seeds", type=int, default=3,
                        help="front quality of this release and 0.1.0 on seeds 1..N (default 3)")
    args = parser.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    extra = ["--generations", str(args.generations)] if args.generations else []

    # warm numba's cache (the first run on a machine compiles the kernels once)
    t0 = time.perf_counter()
    run_plan(sys.executable, OUT / "warmup", ["--population", "8", "--generations", "1",
                                               "--no-refine"])
    print(f"warm-up run (fills numba's cache on a first run): {time.perf_counter() - t0:.1f} s",
          flush=True)

    variants = {"this": (sys.executable, [], None),
                "this, no safety": (sys.executable,
                                    ["--config", str(no_safety_config(OUT / "no-safety.toml"))], None)}
    if args.numpy:
        variants["numpy path"] = (sys.executable, [], dict(os.environ, HEXAPLAN_NO_NUMBA="1"))
    base = baseline_python(args)
    if base:
        variants["0.1.0"] = (base, [], None)
    runs: dict[str, list[dict]] = {name: [] for name in variants}
    for k in range(args.repeats):
        for name, (python, more, env) in variants.items():
            folder = OUT / f"{name.replace(' ', '_').replace(',', '')}-{k}"
            r = run_plan(python, folder, more + extra, env)
            runs[name].append(r)
            print(f"  {name:<16} run {k + 1}: {r['wall']:.1f} s wall (search {r['search']:.1f}, "
                  f"refine {r['refine']:.1f}, certify {r['certify']:.1f}, files/figures/report "
                  f"{r['output']:.1f})", flush=True)

    from hexaplan.config import load_config
    from hexaplan.mechanism import build_mechanism
    from hexaplan.task import analyse_task, hypervolume_box

    config = load_config()
    box = hypervolume_box(analyse_task(config, build_mechanism(config)), config)
    med = {name: {key: statistics.median(r[key] for r in rs) for key in
                  ("search", "refine", "certify", "output", "wall")} for name, rs in runs.items()}
    names = list(variants)
    print()
    print(f"medians of {args.repeats} run(s); stage times in s" + (
        "; ratio = 0.1.0 / this" if base else ""))
    head = f"{'stage':<26}" + "".join(f"{n:>18}" for n in names) + (f"{'ratio':>9}" if base else "")
    print(head)
    print("-" * len(head))
    labels = {"search": "search", "refine": "refinement", "certify": "certification",
              "output": "files, figures, report", "wall": "total (wall)"}
    for key, label in labels.items():
        line = f"{label:<26}" + "".join(f"{med[n][key]:>18.1f}" for n in names)
        if base:
            line += f"{med['0.1.0'][key] / med['this'][key]:>9.2f}"
        print(line)
    print()
    print("front quality (the first run of each), hypervolume in the task's box: " + ", ".join(
        f"{'log10 ' if b['log'] else ''}{b['name']} [{b['lo']:.4g}, {b['hi']:.4g}]" for b in box))
    print(f"{'variant':<18}{'HV':>9}{'fastest s':>11}{'min jerk':>11}{'least E J':>11}{'size':>6}")
    for name in names:
        q = quality(runs[name][0]["folder"], box)
        print(f"{name:<18}{q['hv']:>9.4f}{q['t_min']:>11.4f}{q['j_min']:>11.5f}{q['e_min']:>11.2f}"
              f"{q['size']:>6d}")
    if base and args.seeds > 1:
        print()
        print(f"front quality on seeds 1..{args.seeds}, this release against 0.1.0 (same box)")
        print(f"{'seed':<6}{'variant':<10}{'HV':>9}{'fastest s':>11}{'min jerk':>11}{'least E J':>11}"
              f"{'size':>6}")
        for seed in range(1, args.seeds + 1):
            q = {}
            for name in ("this", "0.1.0"):
                folder = runs[name][0]["folder"] if seed == 1 else OUT / f"{name}-seed{seed}"
                if seed > 1:
                    python, more, env = variants[name]
                    run_plan(python, folder, more + extra + ["--seed", str(seed)], env)
                q[name] = quality(folder, box)
                print(f"{seed:<6}{name:<10}{q[name]['hv']:>9.4f}{q[name]['t_min']:>11.4f}"
                      f"{q[name]['j_min']:>11.5f}{q[name]['e_min']:>11.2f}{q[name]['size']:>6d}",
                      flush=True)
            better = {key: q["this"][key] >= q["0.1.0"][key] if key == "hv" else
                      q["this"][key] <= q["0.1.0"][key] for key in ("hv", "t_min", "j_min")}
            words = {"hv": "hypervolume", "t_min": "fastest", "j_min": "smoothest"}
            print(f"{'':<6}this release equals or beats 0.1.0 on: "
                  + (", ".join(words[k] for k, v in better.items() if v) or "none")
                  + "; not on: " + (", ".join(words[k] for k, v in better.items() if not v) or "none")
                  + f"; 0.1.0 members that fail this release's rigorous certification: "
                  f"{uncertified(runs['0.1.0'][0]['folder'] if seed == 1 else OUT / f'0.1.0-seed{seed}')}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
