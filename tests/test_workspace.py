"""``hexaplan check --workspace``: the reachable region around the goal.

Evidence: the goal itself is reachable (check passed); a pose the slices mark as ended by a
limit really violates that limit when judged on its own; the figure is written; the command
prints one line per slice.
"""

import numpy as np
import pytest

from hexaplan.cli import main
from hexaplan.config import load_config
from hexaplan.constraints import build_constraints
from hexaplan.mechanism import build_mechanism
from hexaplan.task import _path_profile
from hexaplan.units import pose_to_si
from hexaplan.workspace import workspace_slices


@pytest.mark.parametrize("name", ["pap", "precision"])
def test_slices_mark_the_limit_that_ends_the_region(name):
    config = load_config(name)
    mech = build_mechanism(config)
    slices = workspace_slices(config, mech, grid=21)
    goal = np.asarray(config.task.goal, float)
    judges = {c.key: c for c in build_constraints(config, mech)}
    for sl in slices:
        mid = len(sl.u) // 2
        assert sl.limiting[mid, mid] == -1                 # the goal is reachable
        assert sl.utilisation[mid, mid] <= 1.0
        ended = np.argwhere(sl.limiting >= 0)
        for a, b in ended[:: max(1, len(ended) // 15)]:
            pose = goal.copy()
            pose[sl.axes[0]], pose[sl.axes[1]] = sl.u[a], sl.v[b]
            prof = _path_profile(mech, pose_to_si(pose)[None])
            key = sl.names[sl.limiting[a, b]]
            u = np.abs(judges[key].ratio(prof)).max()
            assert u > 1.0 and u == pytest.approx(sl.utilisation[a, b], rel=1e-9)


def test_check_workspace_writes_the_figure(tmp_path, capsys):
    out = tmp_path / "ws.png"
    assert main(["check", "--config", "precision", "--workspace", "--workspace-out", str(out)]) == 0
    text = capsys.readouterr().out
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert text.count("reachable") >= 4 and "task OK" in text


def test_percentages_say_0_and_100_only_when_they_are():
    """``--workspace-span 5`` printed "100% reachable; ended by stroke 0%" for 99.9 %."""
    from hexaplan.workspace import _percent

    assert [_percent(p, 1000) for p in (0, 1, 3, 5, 500, 995, 997, 999, 1000)] == [
        "0%", "0.1%", "0.3%", "0.5%", "50%", "99.5%", "99.7%", "99.9%", "100%"]
    assert _percent(1, 10**5) == "<0.1%" and _percent(10**5 - 1, 10**5) == ">99.9%"
