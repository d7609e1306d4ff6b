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
from hexaplan.task import static_profile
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
            prof = static_profile(mech, pose_to_si(pose)[None])
            key = sl.names[sl.limiting[a, b]]
            u = np.abs(judges[key].ratio(prof)).max()
            assert u > 1.0 and u == pytest.approx(sl.utilisation[a, b], rel=1e-9)


def test_check_workspace_writes_the_figure(tmp_path, capsys):
    out = tmp_path / "ws.png"
    assert main(["check", "--config", "precision", "--workspace", "--workspace-out", str(out)]) == 0
    text = capsys.readouterr().out
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert text.count("reachable") >= 4 and "task OK" in text


@pytest.mark.parametrize("args, message", [
    (["--workspace", "--workspace-span", "1e308"],
     "--workspace-span must be a half-width above 0 and at most 1e+06 mm, got 1e+308"),
    (["--workspace", "--workspace-angle-span", "200"],
     "--workspace-angle-span must be a half-width above 0 and at most 180 deg"),
    (["--workspace-span", "5"], "hexaplan check: --workspace-span needs --workspace"),
    (["--workspace-out", "w.png"], "hexaplan check: --workspace-out needs --workspace"),
])
def test_workspace_options_out_of_range_or_alone_are_refused_before_any_output(
        args, message, tmp_path, capsys, monkeypatch):
    """A span of 1e308 mm overflowed the grid and ended in a traceback after check's lines;
    a span without --workspace was ignored without a word (batch refuses --grid-x alone)."""
    monkeypatch.chdir(tmp_path)
    assert main(["check"] + args) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and message in captured.err and captured.err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_the_key_names_the_limits_that_end_the_region_and_no_other():
    """The key listed every limit of the config, three of whose colours were nowhere in the
    figure, and not the start, goal and path marks drawn on every panel."""
    from hexaplan.workspace import draw_workspace

    config = load_config()
    slices = workspace_slices(config, build_mechanism(config), grid=21)
    fig = draw_workspace(config, slices)
    keyed = [t.get_text() for t in fig.legends[0].get_texts()]
    ending = sorted({int(k) for sl in slices for k in np.unique(sl.limiting) if k >= 0})
    assert ending                                          # the paper's slices end somewhere
    assert [t for t in keyed if t.startswith("outside the limit")] == [
        f"outside the limit {slices[0].limits[k]}" for k in ending]
    assert {"reachable", "start", "goal", "straight path"} <= set(keyed)


def test_percentages_say_0_and_100_only_when_they_are():
    """``--workspace-span 5`` printed "100% reachable; ended by stroke 0%" for 99.9 %."""
    from hexaplan.workspace import _percent

    assert [_percent(p, 1000) for p in (0, 1, 3, 5, 500, 995, 997, 999, 1000)] == [
        "0%", "0.1%", "0.3%", "0.5%", "50%", "99.5%", "99.7%", "99.9%", "100%"]
    assert _percent(1, 10**5) == "<0.1%" and _percent(10**5 - 1, 10**5) == ">99.9%"


@pytest.mark.parametrize("name", ["pap", "precision"])
def test_the_orientation_slices_span_the_machine_s_tilt_reach(name):
    """The angle slices were +-10 degrees (or three times the task's turn) whatever the
    machine, so a machine that tilts 25 degrees showed no edge: they now reach past the angle
    where the first pose-only limit ends the region along alpha, beta or gamma."""
    from hexaplan.workspace import REACH_STEP, _evaluate, angle_reach

    config = load_config(name)
    mech = build_mechanism(config)
    reach = angle_reach(config, mech)
    goal = np.asarray(config.task.goal, float)
    steps = np.arange(0.0, reach + REACH_STEP / 2, REACH_STEP)
    ended_past = False
    for k in (3, 4, 5):
        for sign in (-1.0, 1.0):
            poses = np.tile(goal, (len(steps) + 1, 1))
            poses[:, k] += sign * np.append(steps, reach + REACH_STEP)
            limiting = _evaluate(config, mech, pose_to_si(poses))[0]
            inside = limiting[:-1] < 0
            if inside.all() and reach < 90.0:
                # no direction stays reachable beyond the reach
                assert limiting[-1] >= 0, (k, sign)
            ended_past |= bool(inside.all() and limiting[-1] >= 0)
    assert ended_past, "the reach is where some direction first leaves the region"
    slices = workspace_slices(config, mech, grid=5)
    half = (slices[2].u[-1] - slices[2].u[0]) / 2
    assert half >= min(1.25 * reach, 90.0) - 1e-9
    slices = workspace_slices(config, mech, span_deg=7.0, grid=5)
    assert (slices[3].v[-1] - slices[3].v[0]) / 2 == pytest.approx(7.0)
