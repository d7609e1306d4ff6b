"""Every example under examples/ runs as a script and prints what it promises."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# Text each example must print; an example without an entry must at least run cleanly.
EXPECTED = {
    "01_inverse_kinematics.py": [
        r"1312\.99", r"1445\.92",                     # leg 4 at start and goal (SPEC)
        r"condition number", r"converged: True", r"round trip OK",
    ],
    "02_evaluate_trajectory.py": [
        r"duration\s+30\.000 s",
        r"absolute \d+\.\d J, net \d+\.\d J, regenerative \d+\.\d J",
        r"max leg jerk\s+\d", r"certified\s+stroke 0\.532",
        r"wrote 3001 samples", r"1312\.99 mm at t = 0 -> 1445\.92 mm",
    ],
    "03_plan_paper_case.py": [
        r"certified Pareto solutions", r"min-time:", r"min-jerk:", r"matched or beaten",
    ],
}


def _run(script: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(script), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120)


def test_every_example_is_listed():
    found = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert found, "no examples found"
    assert set(EXPECTED) <= set(found)


SLOW_EXAMPLES = {"03_plan_paper_case.py"}       # a real plan: in the slow suite


@pytest.mark.parametrize("name", [pytest.param(p.name, marks=pytest.mark.slow)
                                  if p.name in SLOW_EXAMPLES else p.name
                                  for p in sorted(EXAMPLES.glob("*.py"))])
def test_example_runs(name, tmp_path):
    script = EXAMPLES / name
    proc = _run(script, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    for pattern in EXPECTED.get(name, []):
        assert re.search(pattern, proc.stdout), f"{name}: no {pattern!r} in:\n{proc.stdout}"
    doc = script.read_text(encoding="utf-8").lstrip()
    assert doc.startswith('"""'), f"{name} has no module docstring"


def test_trajectory_example_writes_into_a_given_folder(tmp_path):
    out = tmp_path / "out"
    proc = _run(EXAMPLES / "02_evaluate_trajectory.py", str(out), "--duration", "20",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    csv = out / "straight_line.csv"
    lines = csv.read_text().splitlines()
    from hexaplan.io import TRAJECTORY_COLUMNS

    assert lines[0].split(",") == TRAJECTORY_COLUMNS
    assert len(lines) - 1 == 20 * 100 + 1
    assert str(csv) in proc.stdout
