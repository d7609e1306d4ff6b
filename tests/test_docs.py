"""The documentation: the site builds with warnings as errors, every shown output is still what
its code prints, and the guide's worked example of a new constraint works as the page says.

Evidence:

* ``sphinx-build -W`` of ``docs/`` (guide and API reference from the docstrings) into a fresh
  folder has no warning;
* ``docs/regenerate.py --check`` reruns every executable block of ``README.md`` and
  ``docs/guide/*.md`` (one test per page) and finds the shown output unchanged (the slow blocks,
  such as a full default ``hexaplan plan``, only under ``-m slow``);
* the ``platform_tilt`` constraint module of ``docs/guide/adding-a-constraint.md``, taken from
  the page, put into a copy of the package's ``constraints/`` and registered in its
  ``CONSTRAINT_TYPES`` exactly as the page says, is accepted as a ``[limits]`` key; a small
  ``hexaplan plan`` from that copy writes a ``util_platform_tilt`` column, and the tilt of every
  planned motion, recomputed independently (scipy's B-spline and rotations, 20 kHz), stays
  within the limit and within its certified utilisation; the limit bites (random motions in
  the bounds exceed it) and ``rate_bound`` bounds the tilt's true rate.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS))
import regenerate  # noqa: E402

PAGES = regenerate.default_pages()
SLOW_PAGES = [p for p in PAGES if any(b.slow and b.runs for b in
                                      regenerate.parse_blocks(p.read_text().splitlines()))]


def _name(path: Path) -> str:
    return str(path.relative_to(ROOT))


# -- (a) the site ---------------------------------------------------------------------------


@pytest.mark.slow
def test_the_site_builds_with_warnings_as_errors(tmp_path):
    out, doctrees = tmp_path / "html", tmp_path / "doctrees"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
         "-d", str(doctrees), str(DOCS), str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env=dict(os.environ, MPLBACKEND="Agg"))
    assert proc.returncode == 0, f"sphinx-build failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    for page in ["index", "guide/adding-a-constraint", "api/index", "api/constraints"]:
        assert (out / f"{page}.html").is_file(), page
    api = (out / "api" / "constraints.html").read_text(encoding="utf-8")
    assert "rate_bound" in api and "hexaplan.constraints.base.Constraint" in api
    guide = (out / "guide" / "adding-a-constraint.html").read_text(encoding="utf-8")
    assert "PlatformTilt" in guide


# -- (b) every shown output -----------------------------------------------------------------


def _check(page: Path, slow: bool) -> None:
    argv = [sys.executable, str(DOCS / "regenerate.py"), "--check", "--quiet", str(page)]
    proc = subprocess.run(argv + (["--slow"] if slow else []), cwd=ROOT, capture_output=True,
                          text=True, timeout=3600)
    assert proc.returncode == 0, (f"{_name(page)}: shown outputs differ from what the code "
                                  f"prints (python docs/regenerate.py rewrites them):\n"
                                  f"{proc.stderr[-6000:]}{proc.stdout[-2000:]}")


SHOWN_ON = ("AuthenticAMD", False)
"""The processor the guide's outputs were last generated on: its vendor, and whether it has
AVX-512 (``docs/regenerate.py``, 2026-12-23). hexaplan pins OpenBLAS's kernels and numpy's SIMD
loops to the ones every AVX2 processor runs (:mod:`hexaplan._numerics`), which should give the
same last digits everywhere; on another kind of processor that is not proven, so there the
guide's checks run but a difference is reported as an expected failure (and agreement as an
unexpected pass) instead of failing the suite. The README's shown outputs do not depend on it.
Seen agree: every page on an AMD EPYC with AVX-512 (2026-12-24, the slow suite: 14
unexpected passes, no expected failure); the blocks whose output changed since (the check
table, the exports' sizes, the report's progress lines, front.csv's digest) were regenerated
on that machine, 2026-12-24."""


def processor() -> tuple[str, bool]:
    from hexaplan._numerics import _cpu_flags

    vendor = ""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            vendor = next((line.split(":", 1)[1].strip() for line in fh
                           if line.startswith("vendor_id")), "")
    except OSError:
        pass
    return vendor, "avx512f" in _cpu_flags()


def _on_another_processor(request, page: Path) -> None:
    here = processor()
    if page.name != "README.md" and here != SHOWN_ON:
        request.applymarker(pytest.mark.xfail(strict=False, reason=(
            f"the guide's outputs were generated on {SHOWN_ON}, this processor is {here}: "
            "their last digits are not proven equal")))


def _page_param(page: Path):
    """The README is checked in the fast suite; the guide's pages (minutes in all) in the slow one."""
    return pytest.param(page, id=_name(page),
                        marks=() if page.name == "README.md" else pytest.mark.slow)


@pytest.mark.parametrize("page", [_page_param(p) for p in PAGES])
def test_shown_outputs_are_what_the_code_prints(page, request):
    _on_another_processor(request, page)
    _check(page, slow=False)


@pytest.mark.slow
@pytest.mark.parametrize("page", SLOW_PAGES, ids=_name)
def test_shown_outputs_of_the_slow_blocks_too(page, request):
    _on_another_processor(request, page)
    _check(page, slow=True)


def test_every_guide_page_is_in_the_site_and_runs_something():
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    for page in sorted((DOCS / "guide").glob("*.md")):
        assert f"guide/{page.stem}" in index, f"{page.name} is not in the toctree of docs/index.md"
        blocks = regenerate.parse_blocks(page.read_text(encoding="utf-8").splitlines())
        assert any(b.runs for b in blocks), f"{page.name} has no executable block"


def test_the_comparison_rules(tmp_path):
    first = regenerate.first_difference
    # volatile wall times, temporary paths: equal after normalisation
    assert first(["search 5/5  2 s elapsed, ~0 s left", "120 evaluations in 29.4 s",
                  "simulated 3.1 s in 1.20 s wall", "0:00:21", "/tmp/abc/x"],
                 ["search 5/5  7 s elapsed, ~3 s left", "120 evaluations in 31.0 s",
                  "simulated 3.1 s in 4.02 s wall", "0:01:02", "/tmp/zz9/x"]) is None
    # but a changed result is a difference, on the line where it is
    assert first(["front: 140 solutions", "t 9.979 s"], ["front: 140 solutions", "t 9.950 s"]) == (1, 1)
    assert first(["a", "b"], ["a"]) == (1, 1)
    # "..." stands for any number of lines, and nothing else
    assert first(["a", "...", "z"], ["a", "b", "c", "z"]) is None
    assert first(["a", "...", "z"], ["a", "z"]) is None
    assert first(["a", "...", "z"], ["a", "b", "y"]) is not None
    assert regenerate.cut_like(["a", "...", "z"], list("abcdz")) == ["a", "...", "z"]
    # numba's warnings are dropped from a new output
    assert regenerate.drop_numba_warnings(
        ["x", "f.py:3: NumbaWarning: cannot cache", "  warnings.warn(msg)", "y"]) == ["x", "y"]


def test_regenerate_rewrites_and_check_names_the_first_difference(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# t\n\n```console\n$ echo one; echo two\nstale\n```\n\n<!-- slow -->\n"
                    "```console\n$ echo slow\nkept\n```\n\n```python\nprint(6 * 7)\n```\n\n"
                    "```text\n0\n```\n\n```bash\n$ echo not run\n```\n", encoding="utf-8")
    script = [sys.executable, str(DOCS / "regenerate.py")]
    proc = subprocess.run(script + ["--check", str(page)], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "page.md: block 1 (line 3, $ echo one; echo two): output line 1 differs" in proc.stderr
    assert "shown:  stale" in proc.stderr and "actual: one" in proc.stderr
    assert "block 3 (line 14, python): output line 1 differs" in proc.stderr
    proc = subprocess.run(script + [str(page)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    text = page.read_text(encoding="utf-8")
    assert "$ echo one; echo two\none\ntwo\n```" in text
    assert "$ echo slow\nkept\n" in text                 # a slow block is left alone
    assert "```text\n42\n```" in text
    assert "$ echo not run\n```" in text                 # a bash block is not run
    proc = subprocess.run(script + ["--check", str(page)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


# -- (c) the worked example of a new constraint ---------------------------------------------

LIMIT_DEG = 5.2
GUIDE = DOCS / "guide" / "adding-a-constraint.md"


def _module_from_the_page() -> str:
    blocks = regenerate.parse_blocks(GUIDE.read_text(encoding="utf-8").splitlines())
    found = [b for b in blocks if b.file == "platform_tilt.py"]
    assert len(found) == 1, "the page must show the module once, after <!-- file: platform_tilt.py -->"
    return "\n".join(found[0].body) + "\n"


def _package_with_the_constraint(root: Path) -> Path:
    """A copy of the installed package with the page's module in ``constraints/`` and
    registered in ``CONSTRAINT_TYPES`` as the page shows."""
    import hexaplan

    src = Path(hexaplan.__file__).resolve().parent
    pkg = root / "hexaplan"
    shutil.copytree(src, pkg)                     # copy2 keeps mtimes: numba's cache stays valid
    (pkg / "constraints" / "platform_tilt.py").write_text(_module_from_the_page(), encoding="utf-8")
    init = pkg / "constraints" / "__init__.py"
    text = init.read_text(encoding="utf-8")
    imports = list(re.finditer(r"^from \.\w+ import .*$", text, flags=re.M))
    assert imports, "constraints/__init__.py imports no constraint module"
    at = imports[-1].end()
    text = text[:at] + "\nfrom .platform_tilt import PlatformTilt" + text[at:]
    tuple_ = re.search(r"^CONSTRAINT_TYPES\b[^=]*= \((?P<body>.*?)^\)", text, flags=re.M | re.S)
    assert tuple_, "constraints/__init__.py has no CONSTRAINT_TYPES = ( ... ) tuple"
    text = text[:tuple_.end("body")] + "    PlatformTilt,\n" + text[tuple_.end("body"):]
    init.write_text(text, encoding="utf-8")
    return root


def _tilt_config_text() -> str:
    from hexaplan.config import shipped_config_text

    text = shipped_config_text("precision")
    text, n1 = re.subn(r"^condition_number = 12\.0.*$", lambda m: m.group(0) +
                       f"\nplatform_tilt = {LIMIT_DEG}", text, flags=re.M)
    text, n2 = re.subn(r"^time_bounds = .*$", lambda m: m.group(0) + "\ncontrol_margin = 0.3",
                       text, flags=re.M)
    assert n1 == n2 == 1
    return text


def _tilt_deg(alpha, beta, gamma) -> np.ndarray:
    """Independent tilt: scipy's rotations, the angle of {M}'s y axis from {S}'s Y (deg)."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", np.column_stack([alpha, beta, gamma]), degrees=True).as_matrix()
    return np.degrees(np.arccos(np.clip(R[:, 1, 1], -1.0, 1.0)))


def _dense_tilt(record: dict, start, goal, rate: float = 20000.0) -> float:
    """Largest tilt (deg) of a solution record, from its control points and knots alone
    (scipy's BSpline, degree 5, rest to rest), sampled at ``rate`` Hz."""
    from scipy.interpolate import BSpline

    tf = float(record["duration"])
    knots = np.r_[[0.0] * 6, record["knots"], [tf] * 6]
    ctrl = np.vstack([[start] * 3, record["control_points"], [goal] * 3])
    t = np.linspace(0.0, tf, int(tf * rate) + 1)
    pose = BSpline(knots, ctrl, 5)(t)
    return float(_tilt_deg(pose[:, 3], pose[:, 4], pose[:, 5]).max())


CHECK_SCRIPT = r"""
import json, sys
import numpy as np
import hexaplan, hexaplan.constraints as hc
from hexaplan.config import load_config
from hexaplan.mechanism import build_mechanism
from hexaplan.problem import make_problem
from hexaplan.certify.bounds import IntervalBounds
from hexaplan.trajectory import interval_samples, samples_at, decode
from hexaplan.io import solution_from_dict

config = load_config("tilt.toml")
problem = make_problem(config, build_mechanism(config))
out = {"package": hexaplan.__file__, "keys": [c.key for c in hc.CONSTRAINT_TYPES],
       "active": list(problem.names)}
rng = np.random.default_rng(0)
lo, hi = problem.layout.lower, problem.layout.upper
X = lo + rng.random((500, problem.n_var)) * (hi - lo)
u = problem.evaluate(X).utilisation[:, problem.names.index("platform_tilt")]
out["random_over"] = int((u > 1).sum())
# a motion over the tilt limit and within every other one: infeasible, and not certified
ev = problem.evaluate(X)
k = problem.names.index("platform_tilt")
others = np.delete(ev.utilisation, k, axis=1).max(axis=1) <= 1.0
over = np.flatnonzero((u > 1) & others)
out["over_only_tilt"] = int(len(over))
out["over_feasible"] = int(ev.feasible[over].sum())
if len(over):
    from hexaplan.certify import certify_spline
    cert = certify_spline(problem, decode(problem.layout, X[over[:1]]))
    out["over_certified"] = [cert.passed, bool(cert.bound[cert.names.index("platform_tilt")] > 1)]
# rate_bound against the true rate: finite differences on a grid 100 times finer
tilt = [c for c in problem.constraints if c.key == "platform_tilt"][0]
worst = 0.0
for rec in json.load(open("run/front.json"))[:5]:
    spline = decode(problem.layout, solution_from_dict(problem.layout, rec, "front.json")[None])
    coarse = interval_samples(spline, 5)
    prof = problem.profile(spline, coarse)
    bound = tilt.rate_bound(prof, IntervalBounds(prof, spline, problem.mechanism))[:, 0]
    t = coarse.t[0]
    for j in range(len(t) - 1):
        if t[j + 1] - t[j] <= 0:
            continue
        fine = np.linspace(t[j], t[j + 1], 101)
        r = tilt.ratio(problem.profile(spline, samples_at(spline, fine)))[0, :, 0]
        rate = np.abs(np.diff(r)).max() / (fine[1] - fine[0])
        worst = max(worst, rate / bound[j] if bound[j] > 0 else (0.0 if rate == 0 else np.inf))
out["rate_over_bound"] = worst
try:
    bad = open("tilt.toml").read().replace("platform_tilt = 5.2", "platform_tilt = 200")
    from hexaplan.config import parse_config
    parse_config(bad, "bad.toml")
    out["refused"] = None
except hexaplan.UserError as exc:
    out["refused"] = str(exc)
print(json.dumps(out))
"""


@pytest.mark.slow
def test_the_guide_s_new_constraint_is_enforced(tmp_path):
    pkg = _package_with_the_constraint(tmp_path / "pkg")
    work = tmp_path / "work"
    work.mkdir()
    (work / "tilt.toml").write_text(_tilt_config_text(), encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(pkg), MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    env.pop("HEXAPLAN_TEST_SIGNAL", None)
    plan = subprocess.run(
        [sys.executable, "-m", "hexaplan.cli", "plan", "--config", "tilt.toml", "--population",
         "20", "--generations", "5", "--no-refine", "--out", "run", "--quiet"],
        cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert plan.returncode == 0, plan.stdout[-3000:] + plan.stderr[-3000:]

    # the new column, certified and within the limit
    with open(work / "run" / "front.csv", encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    body = np.loadtxt(work / "run" / "front.csv", delimiter=",", skiprows=1, ndmin=2)
    utils = [h for h in header if h.startswith("util_")]
    assert utils[-1] == "util_platform_tilt", utils
    column = body[:, header.index("util_platform_tilt")]
    assert len(column) > 0 and np.all(column <= 1.0)
    summary = json.loads((work / "run" / "summary.json").read_text())
    assert "platform_tilt" in summary["constraints"]

    # every planned motion, recomputed without hexaplan: within the limit and the certificate
    config_start = [0.0, 100.0, 0.0, 0.0, 0.0, 0.0]
    config_goal = [6.0, 103.0, -4.0, 3.0, -2.0, 4.0]
    front = json.loads((work / "run" / "front.json").read_text())
    assert len(front) == len(body)
    for i, rec in enumerate(front):
        peak = _dense_tilt(rec, config_start, config_goal)
        certified = rec["certified_utilisation"]["platform_tilt"]
        assert peak <= LIMIT_DEG * (1 + 1e-9), (i, peak)
        assert peak <= certified * LIMIT_DEG * (1 + 1e-9) + 1e-9, (i, peak, certified)
    for name in ("min_time", "min_energy", "min_jerk"):
        with open(work / "run" / "trajectories" / f"{name}.csv", encoding="utf-8") as fh:
            cols = fh.readline().strip().split(",")
        traj = np.loadtxt(work / "run" / "trajectories" / f"{name}.csv", delimiter=",",
                          skiprows=1, ndmin=2)
        tilt = _tilt_deg(*(traj[:, cols.index(c)] for c in ("alpha_deg", "beta_deg", "gamma_deg")))
        assert tilt.max() <= LIMIT_DEG * (1 + 1e-9), (name, tilt.max())

    # from the same copy: the package is the copy, the key is known, the limit bites, the
    # rate bound holds, a bad value is refused by name
    check = subprocess.run([sys.executable, "-c", CHECK_SCRIPT], cwd=work, env=env,
                           capture_output=True, text=True, timeout=900)
    assert check.returncode == 0, check.stderr[-4000:]
    out = json.loads(check.stdout.strip().splitlines()[-1])
    assert Path(out["package"]).resolve().is_relative_to(pkg.resolve()), out["package"]
    assert out["keys"][-1] == "platform_tilt" and out["active"][-1] == "platform_tilt"
    assert out["random_over"] > 0
    assert out["over_only_tilt"] > 0 and out["over_feasible"] == 0
    assert out["over_certified"] == [False, True]      # refused, and for the tilt among others
    assert out["rate_over_bound"] <= 1.0 + 1e-6, out["rate_over_bound"]
    assert out["refused"] and "limits.platform_tilt" in out["refused"] \
        and "an angle in (0, 180) degrees" in out["refused"], out["refused"]


def test_the_installed_package_does_not_know_the_example_constraint():
    """The example lives in the docs and the test's copy only: the real package refuses it."""
    from hexaplan.config import parse_config
    from hexaplan.errors import UserError

    with pytest.raises(UserError, match="unknown key limits.platform_tilt"):
        parse_config(_tilt_config_text(), "tilt.toml")


def test_a_constraint_registered_after_a_config_was_read_is_a_valid_key(monkeypatch):
    """The page's way of trying a constraint without editing the package: add it to
    ``CONSTRAINT_TYPES`` in a script. The loader reads its ``[limits]`` keys at every load, so
    the order does not matter: a config read before the registration does not freeze them."""
    import types

    import hexaplan.constraints as hc
    from hexaplan.config import parse_config
    from hexaplan.errors import UserError

    text = _tilt_config_text()
    with pytest.raises(UserError, match="unknown key limits.platform_tilt"):
        parse_config(text, "tilt.toml")                  # read once before: not yet known
    module = types.ModuleType("platform_tilt")
    exec(compile(_module_from_the_page(), "platform_tilt.py", "exec"), module.__dict__)
    monkeypatch.setattr(hc, "CONSTRAINT_TYPES", hc.CONSTRAINT_TYPES + (module.PlatformTilt,))
    config = parse_config(text, "tilt.toml")
    assert dict(config.limits.items())["platform_tilt"] == pytest.approx(LIMIT_DEG)
    monkeypatch.undo()
    with pytest.raises(UserError, match="unknown key limits.platform_tilt"):
        parse_config(text, "tilt.toml")                  # and gone again with it
