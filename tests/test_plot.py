"""``hexaplan plot`` and ``hexaplan animate``: the figures of any solution and the machine
moving, on the solution's own machine; no text cut off at a figure's edge."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hexaplan.cli import main

ARTIFACTS = Path(__file__).parent / "artifacts"


def _solution(path: Path, duration: float = 10.0, config=None, extra: dict | None = None) -> Path:
    """A smooth rest-to-rest solution file (free control points spread from start to goal),
    written the way hexaplan writes one: with its config."""
    from hexaplan.config import load_config
    from hexaplan.io import solution_to_dict, write_json
    from hexaplan.problem import make_problem
    from hexaplan.trajectory import encode

    config = config or load_config()
    problem = make_problem(config)
    lay = problem.layout
    frac = np.linspace(0.15, 0.85, lay.n_free)[:, None]
    ctrl = lay.start + frac * (lay.goal - lay.start)
    knots = duration * np.linspace(0.2, 0.8, lay.n_times - 1)
    x = encode(lay, ctrl, knots, duration)
    write_json(path, solution_to_dict(problem, x, problem.evaluate(x[None]), config=config,
                                      extra=extra))
    return path


@pytest.fixture(scope="module")
def solution(tmp_path_factory) -> Path:
    return _solution(tmp_path_factory.mktemp("plot") / "solution.json")


def _leftovers(folder: Path) -> list[Path]:
    return list(folder.rglob(".*.tmp*"))


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


# ---------------------------------------------------------------------------------------------
# plot


def test_plot_writes_the_four_figures(solution, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["plot", str(solution), "--out", str(out)]) == 0
    assert "10001 samples (1 kHz, at least 2000)" in capsys.readouterr().out
    for stem in ("pose", "legs", "limits", "safety"):
        assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "<svg" in (out / f"{stem}.svg").read_text(encoding="utf-8")[:2000]
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{s}.{e}" for s in ("pose", "legs", "limits", "safety") for e in ("png", "svg"))
    assert not _leftovers(out)


def test_plot_default_folder_and_bad_input(solution, tmp_path, capsys):
    sol = shutil.copyfile(solution, tmp_path / "mine.json")
    assert main(["plot", str(sol)]) == 0
    assert (tmp_path / "mine-figures" / "limits.png").is_file()
    capsys.readouterr()
    assert main(["plot", str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in _one_line_error(capsys)
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["plot", str(tmp_path / "bad.json"), "--out", str(tmp_path / "x")]) == 2
    assert "bad.json" in _one_line_error(capsys)
    assert not (tmp_path / "x").exists()
    (tmp_path / "afile").write_text("")
    assert main(["plot", str(sol), "--out", str(tmp_path / "afile")]) == 2
    assert "must be a folder" in _one_line_error(capsys)


def test_plot_of_a_motion_beyond_its_limits_warns_and_says_so_in_the_titles(solution, tmp_path,
                                                                             capsys):
    """A trial: plotted on a config of a lower velocity limit, a motion at 133 % of it was
    drawn with only the limit panel's figure to say so; ``evaluate`` said INFEASIBLE."""
    from hexaplan.config import default_config_text

    text = default_config_text()
    assert text.count("velocity = 15.0") == 1
    (tmp_path / "slow.toml").write_text(text.replace("velocity = 15.0", "velocity = 12.0"))
    out = tmp_path / "figs"
    assert main(["plot", str(solution), "--config", str(tmp_path / "slow.toml"),
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: INFEASIBLE: velocity reaches" in err and "not safe to run" in err
    assert "(INFEASIBLE)" in (out / "limits.svg").read_text(encoding="utf-8")
    # the fixture's 10 s motion exceeds the default's velocity limit too; a 40 s one does not
    slow = _solution(tmp_path / "slow.json", duration=40.0)
    assert main(["plot", str(slow), "--out", str(tmp_path / "ok")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_plot_that_fails_part_way_leaves_nothing(solution, tmp_path, capsys, monkeypatch):
    """A full disk left 3 of a plot's 8 figures in a new folder: the folder, new files and
    new sub-folders of failed work go, and what was there before stays."""
    from hexaplan.errors import UserError
    from hexaplan.io import new_files_removed_on_failure
    from hexaplan.report import figures

    def fail_after_two(jobs, folder):
        folder.mkdir(parents=True, exist_ok=True)
        for name in ("pose.png", "pose.svg"):
            (folder / name).write_bytes(b"x")
        raise UserError(f"{folder}/legs.png: cannot write: No space left on device")

    monkeypatch.setattr(figures, "render_jobs", fail_after_two)
    out = tmp_path / "new" / "figs"
    assert main(["plot", str(solution), "--out", str(out)]) == 2
    assert "No space left" in capsys.readouterr().err and not (tmp_path / "new").exists()
    kept = tmp_path / "kept"
    (kept / "old").mkdir(parents=True)
    (kept / "old" / "a.png").write_text("a")
    with pytest.raises(KeyboardInterrupt), new_files_removed_on_failure(kept):
        (kept / "old" / "b.png").write_text("b")
        (kept / "sub").mkdir()
        (kept / "sub" / "c.csv").write_text("c")
        (kept / "notes.txt").write_text("not a kind of file hexaplan writes: not its to remove")
        raise KeyboardInterrupt
    assert sorted(p.relative_to(kept).as_posix() for p in kept.rglob("*")) == [
        "notes.txt", "old", "old/a.png"]


def test_plot_record_is_the_solution_on_its_machine(solution):
    """The record plot draws: 1 kHz samples of the spline, its peaks the Python model's over
    every sample, its energy the problem's own definition."""
    from hexaplan.report.records import solution_record
    from hexaplan.solutions import open_solution

    rec = solution_record(solution)
    opened = open_solution(solution)
    assert rec.samples == 10001 and rec.t[-1] == pytest.approx(10.0)
    ev = opened.problem.evaluate_dense(opened.file.x(opened.problem.layout), rate=1000.0)
    t, e, j = ev.objectives_out[0]
    assert rec.objectives[0] == pytest.approx(t)
    assert rec.objectives[1] == pytest.approx(e, rel=1e-9)
    assert rec.objectives[2] == pytest.approx(j, rel=1e-9)
    util = dict(zip(ev.names, ev.utilisation[0]))
    assert rec.peaks["vel"].max() / rec.limits["velocity"] == pytest.approx(util["velocity"], rel=1e-9)
    assert rec.peaks["force"].max() / rec.limits["force"] == pytest.approx(util["force"], rel=1e-9)
    assert rec.label == "solution" and rec.euler == opened.config.mechanism.euler


def test_the_leg_length_stops_are_drawn_on_the_stroke_plot(solution):
    """A leg_length range (a limit that can bind) was in no figure: the stroke plot draws each
    leg's two stops, ``lo - l_i(home)`` and ``hi - l_i(home)``, dotted in its colour, and its
    title says so."""
    import dataclasses

    import matplotlib

    from hexaplan.report.histories import legs_figure
    from hexaplan.report.records import LimitInfo, solution_record
    from hexaplan.report.style import rc

    rec = solution_record(solution)
    home = rec.legs["len"][0] - rec.legs["stroke"][0]
    stops = (float(home.min()) - 30.0, float(home.max()) + 40.0)
    rec = dataclasses.replace(rec, limit_info=rec.limit_info | {"leg_length": LimitInfo(
        "leg_length", "leg length", "mm", stops, "leg length in range")})
    with matplotlib.rc_context(rc()):
        ax = legs_figure(rec).axes[0]
    from matplotlib.colors import same_color

    from hexaplan.report.style import LEG_COLOURS

    # axhline: two equal y values; in a leg's colour (the stroke limit's lines are black)
    dotted = sorted(round(float(line.get_ydata()[0]), 9) for line in ax.get_lines()
                    if len(set(line.get_ydata())) == 1
                    and any(same_color(line.get_color(), c) for c in LEG_COLOURS))
    expected = sorted(round(float(b - h), 9) for h in home for b in stops)
    assert dotted == expected, (dotted, expected)
    assert "leg_length stops" in ax.get_title(loc="left")
    lo, hi = ax.get_ylim()
    assert lo < min(expected) and max(expected) < hi           # all within 1.5 x the view


def test_a_micrometre_motion_is_drawn_on_its_own_scale(solution):
    """A new user's 6 um move on a precision stage: the leg_length stops 15 mm away made the
    stroke a flat line, the joint cones (25 deg) did the same to 0.01 deg of joint angle, the
    key named a "+-limit" no panel drew, and a 10 N force read as 0.01 N under an offset
    "+1e1". Stops and limits far off the signal's scale are noted instead of drawn, the key
    names only what is drawn, and tick labels carry no offset."""
    import dataclasses

    import matplotlib

    from hexaplan.report.histories import legs_figure, limits_figure, safety_figure
    from hexaplan.report.records import LimitInfo, solution_record
    from hexaplan.report.style import rc

    rec = solution_record(solution)
    home = rec.legs["len"][0] - rec.legs["stroke"][0]
    stops = (float(home.min()) - 200.0, float(home.max()) + 200.0)
    # the same record with every motion a thousandth as large (forces keep their mean)
    small = {k: (v * 1e-3 if k in ("stroke", "vel", "acc", "jerk", "base_angle",
                                   "platform_angle") else v) for k, v in rec.legs.items()}
    small["len"] = home + small["stroke"]
    small["force"] = 10.0 + 1e-3 * (rec.legs["force"] - rec.legs["force"].mean())   # about 10 N
    peaks = {k: (v * 1e-3 if k in ("stroke", "vel", "acc", "jerk", "base_angle",
                                   "platform_angle") else v) for k, v in rec.peaks.items()}
    peaks["force"] = np.abs(small["force"]).max(axis=0)
    rec = dataclasses.replace(rec, legs=small, peaks=peaks, limit_info=rec.limit_info | {
        "leg_length": LimitInfo("leg_length", "leg length", "mm", stops, "leg length in range")})
    with matplotlib.rc_context(rc()):
        legs, limits, safety = legs_figure(rec), limits_figure(rec), safety_figure(rec)
        for fig in (legs, limits, safety):
            fig.canvas.draw()
    stroke = legs.axes[0]
    assert "leg_length stops off scale" in stroke.get_title(loc="left")
    lo, hi = stroke.get_ylim()
    assert hi - lo < 10 * np.ptp(small["stroke"]), (lo, hi)      # the motion fills the view
    angle = safety.axes[1]
    assert angle.get_ylim()[1] < 5 * peaks["platform_angle"].max()
    assert any("(limit off scale)" in t.get_text() for t in angle.texts)
    # every limit of the limits figure is off scale: its key names no limit line
    keyed = [t.get_text() for t in limits.legends[0].get_texts()]
    assert "±limit" not in keyed and all(
        any("(off scale)" in t.get_text() for t in ax.texts) for ax in limits.axes), keyed
    force = limits.axes[2]
    assert force.yaxis.get_offset_text().get_text() == ""
    assert all(float(t.get_text().replace("−", "-")) > 1.0
               for t in force.get_yticklabels() if t.get_text())


def test_no_figure_cuts_off_text(solution):
    """Every single-solution figure, with long labels and large numbers, and the animation's
    frame: nothing drawn reaches past an edge."""
    import matplotlib

    from hexaplan.report.histories import (legs_figure, limits_figure, pose_figure,
                                           safety_figure)
    from hexaplan.report.records import solution_record
    from hexaplan.report.style import overflow, rc

    rec = solution_record(solution)
    rec.label = "selected (weights=0.3333333,0.3333333,0.3333334)"
    rec.objectives = (12345.678, 98765.4321, 0.000123456)
    with matplotlib.rc_context(rc()):
        for draw in (legs_figure, limits_figure, safety_figure, lambda r: pose_figure([r])):
            fig = draw(rec)
            cut = {side: px for side, px in overflow(fig).items() if px > 0.5}
            assert cut == {}, (getattr(draw, "__name__", "pose"), cut)


# ---------------------------------------------------------------------------------------------
# animate


def test_frame_times_and_utilisation():
    from hexaplan.report.motion import frame_times, leg_utilisation

    t = frame_times(10.0, 15, 1.0)
    assert len(t) == 151 and t[0] == 0 and t[-1] == 10.0
    t = frame_times(10.05, 10, 2.0)            # the last instant is always a frame
    assert t[-1] == 10.05 and np.allclose(np.diff(t[:-1]), 0.2)
    legs = {"stroke": np.array([[10.0, -200.0]]), "vel": np.array([[3.0, 1.0]]),
            "acc": np.array([[-19.0, 0.0]]), "jerk": np.array([[0.0, 0.0]]),
            "force": np.array([[100.0, 3000.0]]), "len": np.array([[1300.0, 1390.0]])}
    limits = {"stroke": 250, "velocity": 15, "acceleration": 20, "jerk": 150, "force": 3500}
    util, by = leg_utilisation(legs, limits)
    np.testing.assert_allclose(util, [[0.95, 3000 / 3500]])
    assert by.tolist() == [["acceleration", "force"]]
    util, by = leg_utilisation(legs, limits | {"leg_length": [1200.0, 1400.0]})
    np.testing.assert_allclose(util, [[0.95, 0.9]])
    assert by.tolist() == [["acceleration", "leg_length"]]


@pytest.mark.parametrize("scale, shown", [(1.0, ("t =  0.000 s of 10.000 s",
                                                 "t = 10.000 s of 10.000 s")),
                                          (5e-4, ("t = 0.000000 s of 0.005000 s",
                                                  "t = 0.005000 s of 0.005000 s"))])
def test_the_animation_clock_keeps_the_duration_s_digits(solution, scale, shown):
    """A 5 ms motion's clock read "t = 0.003 s of 0.005 s": 4 significant digits now."""
    import dataclasses

    import matplotlib.pyplot as plt

    from hexaplan.report.animate_command import _scene
    from hexaplan.report.motion import machine_frames
    from hexaplan.solutions import open_solution

    opened = open_solution(solution)
    frames = machine_frames(opened.problem, opened.spline, np.array([0.0, 10.0]))
    frames = dataclasses.replace(frames, t=frames.t * scale)
    fig, update = _scene(frames, "title", "machine", 1.0)
    try:
        texts = []
        for k in (0, 1):
            update(k)
            texts.append(next(t.get_text() for t in fig.texts if t.get_text().startswith("t =")))
    finally:
        plt.close(fig)
    assert tuple(t.split("   (")[0] for t in texts) == shown


def test_animation_frames_are_the_python_model(solution):
    from hexaplan.kinematics import leg_lengths
    from hexaplan.report.motion import machine_frames
    from hexaplan.solutions import open_solution
    from hexaplan.trajectory import evaluate_t, samples_at
    from hexaplan.units import MM

    opened = open_solution(solution)
    t = np.array([0.0, 2.5, 7.25, 10.0])
    fr = machine_frames(opened.problem, opened.spline, t)
    s = samples_at(opened.spline, t)
    pose = evaluate_t(opened.spline, s.t, s.span, order=0)[:, 0, :].T
    want = leg_lengths(opened.mechanism, pose) / MM
    np.testing.assert_allclose(fr.lengths, want, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(fr.top - fr.base, axis=-1), want, atol=1e-9)
    assert fr.util.shape == (4, 6) and (fr.util > 0).all()
    # at rest at home (the start) a leg has no stroke and no motion: its force is what counts
    assert fr.by[0].tolist() == ["force"] * 6


@pytest.mark.slow
def test_animate_gif(solution, tmp_path, capsys):
    """A 10 s motion at 15 fps: 151 frames; the legs change colour."""
    from PIL import Image

    out = tmp_path / "motion.gif"
    assert main(["animate", str(solution), "--out", str(out), "--fps", "15"]) == 0
    assert "151 frames" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 151 and im.size == (800, 600)
        delays = []
        for k in range(150):                   # 10 s of motion in 10 s of video: real time
            im.seek(k)
            delays.append(im.info["duration"])
        assert sum(delays) == 10000 and set(delays) == {60, 70}, delays
        frames = []
        for k in (0, 75, 150):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=int))
        im.seek(75)
        ARTIFACTS.mkdir(exist_ok=True)
        im.convert("RGB").save(ARTIFACTS / "animate-frame.png")
    scene = (slice(70, 520), slice(0, 700))                 # the 3-D view, not the clock
    assert np.abs(frames[1][scene] - frames[0][scene]).max() > 0      # the machine moved
    assert not _leftovers(tmp_path)


def test_gif_frames_keep_the_motion_s_time(tmp_path, solution, capsys):
    """A GIF stores whole hundredths of a second: one delay of 60 ms for 15 fps played the
    motion 1.1 times too fast. The delays now alternate so that each frame shows within 5 ms
    of its instant; past 50 fps (10 ms frames, which viewers slow down) a GIF is refused."""
    from hexaplan.report.animate_command import gif_delays

    for fps in (1, 7, 15, 24, 30, 33, 45, 50):
        d = gif_delays(300, fps)
        assert min(d) >= 20 and all(v % 10 == 0 for v in d), fps
        shown = np.cumsum(d)
        assert np.abs(shown - 1000.0 * np.arange(1, 301) / fps).max() <= 5.0 + 1e-9, fps
    assert gif_delays(4, 15) == [70, 60, 70, 70]
    out = tmp_path / "m.gif"
    assert main(["animate", str(solution), "--out", str(out), "--fps", "60"]) == 2
    line = _one_line_error(capsys)
    assert "a GIF plays at most 50 frames a second" in line and "--fps 60" in line, line
    assert not out.exists()


def test_a_video_of_few_frames_says_which_speed_plays_it_longer(solution, tmp_path, capsys):
    """The 10 s motion at 8x speed is 1.2 s of video: a note gives the speed that plays it in
    about two seconds (a trial's 0.115 s motion gave 3 frames and no hint); at 4x, 2.5 s, none.
    (Few frames a second, to draw few.)"""
    out = tmp_path / "fast.gif"
    assert main(["animate", str(solution), "--out", str(out), "--speed", "8", "--fps", "4",
                 "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "6 frames" in captured.out
    assert ("note: the motion lasts 10 s: 6 frames, 1.2 s of video at --speed 8; --speed 5 "
            "plays it in 2 s") in captured.err
    assert main(["animate", str(solution), "--out", str(tmp_path / "slow.gif"), "--speed", "4",
                 "--fps", "1", "--quiet"]) == 0
    assert "note: the motion lasts" not in capsys.readouterr().err


@pytest.mark.slow      # encodes a video with ffmpeg twice (a GIF is written in the fast suite)
def test_animate_mp4(solution, tmp_path, capsys):
    if not shutil.which("ffmpeg"):
        pytest.skip("no ffmpeg on PATH (install it, e.g. apt-get install ffmpeg, to test MP4 output)")
    out = tmp_path / "motion.mp4"
    assert main(["animate", str(solution), "--out", str(out), "--speed", "4", "--fps", "6"]) == 0
    printed = capsys.readouterr()
    assert "16 frames" in printed.out
    assert "render (frames) 16/16" in printed.err               # the progress, at every tenth
    assert main(["animate", str(solution), "--out", str(out), "--speed", "4", "--fps", "6",
                 "--quiet"]) == 0
    assert "render (frames)" not in capsys.readouterr().err
    data = out.read_bytes()
    assert data[4:8] == b"ftyp" and len(data) > 1000
    if shutil.which("ffprobe"):
        probe = json.loads(subprocess.run(
            ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
             "stream=codec_name,width,height,nb_read_frames", "-of", "json", str(out)],
            capture_output=True, text=True, check=True).stdout)["streams"][0]
        assert probe["codec_name"] == "h264" and (probe["width"], probe["height"]) == (800, 600)
        assert int(probe["nb_read_frames"]) == 16
    assert not _leftovers(tmp_path)


def test_an_interrupted_mp4_stops_its_ffmpeg_and_writes_nothing(solution, tmp_path):
    """Ctrl-C reaches a terminal's whole process group: ffmpeg took it too, ended with status
    255, and matplotlib raised that over the interruption (a traceback, status 1). ffmpeg now
    runs in a session of its own, out of the signal's way, and is stopped by the
    interruption; the video is not written."""
    import os

    if not shutil.which("ffmpeg"):
        pytest.skip("no ffmpeg on PATH (install it, e.g. apt-get install ffmpeg, to test MP4 output)")
    from hexaplan.report.animate_command import render
    from hexaplan.solutions import open_solution

    opened = open_solution(solution, note=lambda text: None)
    out = tmp_path / "motion.mp4"
    sessions = []

    def children() -> list[int]:
        pids = Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").read_text().split()
        return [int(p) for p in pids]

    before = set(children())                                  # the test process's own

    def progress(done, total):
        if done == 3:
            sessions.extend(os.getsid(p) for p in set(children()) - before)
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        render(opened.config, opened.problem, opened.spline, out, fps=6, speed=4.0,
               progress=progress)
    assert sessions and os.getsid(0) not in sessions          # ffmpeg: a session of its own
    assert not set(children()) - before                       # and stopped
    assert not out.exists() and not _leftovers(tmp_path)


def test_an_mp4_ffmpeg_could_not_finish_is_refused(solution, tmp_path, capsys, monkeypatch):
    """ffmpeg ends with status 0 when a full disk stops it writing the video's index ('Error
    writing trailer'): the corrupt video was moved into place and reported as written."""
    if not shutil.which("ffmpeg"):
        pytest.skip("no ffmpeg on PATH (install it, e.g. apt-get install ffmpeg, to test MP4 output)")
    import hexaplan.report.animate_command as command

    real = command._writer

    def writer(suffix, fps):
        w = real(suffix, fps)
        finish = w.finish

        def cut_short():                              # what a full disk leaves
            finish()
            data = Path(w.outfile).read_bytes()
            assert command._complete_mp4(data)         # as ffmpeg wrote it
            Path(w.outfile).write_bytes(data[:len(data) // 2])
        w.finish = cut_short
        return w
    monkeypatch.setattr(command, "_writer", writer)
    out = tmp_path / "motion.mp4"
    assert main(["animate", str(solution), "--out", str(out), "--speed", "4", "--fps", "6",
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ffmpeg could not finish the video" in err, err
    assert not out.exists() and not _leftovers(tmp_path)


def test_animate_refuses_cleanly(solution, tmp_path, capsys, monkeypatch):
    import matplotlib

    out = tmp_path / "motion.mp4"
    monkeypatch.setitem(matplotlib.rcParams, "animation.ffmpeg_path", str(tmp_path / "no-ffmpeg"))
    assert main(["animate", str(solution), "--out", str(out)]) == 2
    err = _one_line_error(capsys)
    assert "ffmpeg" in err and ".gif" in err
    assert not out.exists()
    assert main(["animate", str(solution), "--out", str(tmp_path / "motion.avi")]) == 2
    assert ".gif or .mp4" in _one_line_error(capsys)
    assert main(["animate", str(solution), "--out", str(tmp_path / "m.gif"), "--fps", "0"]) == 2
    assert "--fps" in _one_line_error(capsys)
    assert main(["animate", str(solution), "--out", str(tmp_path / "m.gif"), "--speed", "0.0001"]) == 2
    assert "frames" in _one_line_error(capsys)
    assert main(["animate", str(solution)]) == 2          # --out is required
    _one_line_error(capsys)
    # a parent that is a file is named as one (it read "cannot write: File exists")
    (tmp_path / "afile").write_text("mine")
    assert main(["animate", str(solution), "--out", str(tmp_path / "afile" / "m.gif")]) == 2
    assert "afile is a file, not a folder" in _one_line_error(capsys)
    (tmp_path / "afile").unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_an_interrupted_animation_leaves_nothing(solution, tmp_path, monkeypatch, capsys):
    from hexaplan.report import animate_command

    make = animate_command._palette_gif_writer

    def interrupted():
        class Writer(make()):
            def grab_frame(self, **kw):
                super().grab_frame(**kw)
                if len(self.frames) == 3:
                    raise KeyboardInterrupt
        return Writer

    monkeypatch.setattr(animate_command, "_palette_gif_writer", interrupted)
    assert main(["animate", str(solution), "--out", str(tmp_path / "m.gif"), "--speed", "5"]) == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def _standing_frames(up_axis_index: int, sign: int):
    """Synthetic frames of a machine standing along ``sign`` times {S} axis ``up_axis_index``:
    the base joints on a ring at 0, the platform's 200 mm further up."""
    from hexaplan.report.motion import Frames

    angles = np.radians([0, 60, 120, 180, 240, 300])
    others = [k for k in range(3) if k != up_axis_index]
    base = np.zeros((6, 3))
    base[:, others[0]], base[:, others[1]] = 300 * np.cos(angles), 300 * np.sin(angles)
    top = base * 0.6
    top[:, up_axis_index] = sign * 200.0
    origin = np.zeros(3)
    origin[up_axis_index] = sign * 200.0
    return Frames(t=np.array([0.0]), base=base, top=top[None], origin=origin[None],
                  lengths=np.full((1, 6), 250.0), util=np.full((1, 6), 0.5),
                  by=np.full((1, 6), "velocity"), trace=origin[None])


@pytest.mark.parametrize("gravity, axes, up_label", [
    ((0.0, -9.81, 0.0), ("x (mm)", "z (mm)"), "y (mm), up"),       # the paper's machine
    ((0.0, 0.0, -9.81), ("x (mm)", "y (mm)"), "z (mm), up"),
    ((-9.81, 0.0, 0.0), ("y (mm)", "z (mm)"), "x (mm), up"),
    ((0.0, 0.0, 9.81), ("x (mm)", "y (mm)"), "z (mm), -z up"),      # hanging from the ceiling
])
def test_the_animation_stands_the_machine_up_against_gravity(gravity, axes, up_label):
    """The 3-D view draws vertical the {S} axis nearest to minus gravity, right-handed: the
    platform is drawn above the base whichever way the machine's {S} is turned."""
    from mpl_toolkits.mplot3d import proj3d

    from hexaplan.report.animate_command import _scene
    from hexaplan.report.motion import up_axis

    u, s = up_axis(gravity, np.zeros((6, 3)), (0, 0, 0))
    frames = _standing_frames(u, s)
    fig, update = _scene(frames, "t", "m", 1.0, (u, s))
    update(0)
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == axes and ax.get_zlabel() == up_label
    fig.canvas.draw()
    # on screen, the platform's centre is above the base's
    idx = [("xyz".index(ax.get_xlabel()[0])), "xyz".index(ax.get_ylabel()[0]), u]
    screen = [proj3d.proj_transform(*p[idx], ax.get_proj())[1]
              for p in (frames.base.mean(axis=0), frames.top[0].mean(axis=0))]
    assert screen[1] > screen[0]
    # right-handed: plot x cross plot y is plot z (the reversed axes count as negated)
    e = np.eye(3)
    signs = [np.sign(np.diff(lim)[0]) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    assert np.allclose(np.cross(signs[0] * e[idx[0]], signs[1] * e[idx[1]]), signs[2] * e[u])


def test_up_is_against_gravity_or_from_the_base_to_the_platform_in_orbit():
    from hexaplan.report.motion import up_axis

    base = np.zeros((6, 3))
    assert up_axis((0.0, -9.81, 0.0), base, (0, 1000, 0)) == (1, 1)
    assert up_axis((0.0, 0.0, -9.81), base, (0, 1000, 0)) == (2, 1)
    assert up_axis((6.0, -1.0, 0.5), base, (0, 1000, 0)) == (0, -1)        # tilted: nearest
    assert up_axis((0.0, 0.0, 0.0), base, (0, 0, -800)) == (2, -1)          # in orbit
    assert up_axis((0.0, 0.0, 0.0), base, (0, 0, 0)) == (1, 1)             # nothing to go by


def test_an_axis_of_rounding_noise_is_drawn_flat_and_a_real_one_as_it_is():
    """A pure rotation's positions (zero to 1e-13 mm) and a constant clearance (19.53 mm to
    1e-11) get a span of their own; a micrometre move keeps its autoscaled limits."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from hexaplan.report.style import steady_axes

    t = np.linspace(0.0, 1.0, 200)
    rng = np.random.default_rng(0)
    fig = Figure()
    noise, constant, micro = fig.subplots(3)
    noise.plot(t, 1e-13 * rng.standard_normal(200))
    constant.plot(t, 19.530247661 + 1e-11 * rng.standard_normal(200))
    micro.plot(t, 1e-3 * np.sin(t))
    before = micro.get_ylim()
    steady_axes(fig)
    assert noise.get_ylim() == (-1.0, 1.0) or np.ptp(noise.get_ylim()) >= 1.0
    lo, hi = constant.get_ylim()
    assert lo < 19.0 < 20.0 < hi
    assert micro.get_ylim() == before
    fig.canvas.draw()
    assert constant.yaxis.get_offset_text().get_text() == ""



def test_long_tick_labels_and_labels_at_a_panel_s_top_stay_readable():
    """A 10 g machine's energies (1.340967e-4 to 1.341041e-4 J) took five tick labels of ten
    digits side by side, run into one smear, and the labels of extremes at the top of a panel
    stood over its title (a trial): such an x axis gets at most four ticks, each label a
    place inside its panel, and an ordinary axis keeps matplotlib's ticks."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from hexaplan.report.figures import _separate_labels
    from hexaplan.report.style import new_figure, steady_axes

    fig = new_figure((5, 4))
    narrow, plain = fig.subplots(2)
    e = np.linspace(1.340967e-4, 1.341041e-4, 50)
    narrow.scatter(e, 1.0 / np.arange(1, 51))
    plain.scatter(np.linspace(600.0, 700.0, 50), np.arange(50))
    for ax in (narrow, plain):
        for dy, name in ((7, "min time"), (7, "min energy")):
            ax.annotate(name, (ax.collections[0].get_offsets()[0][0], 1.0 if ax is narrow else 49),
                        xytext=(9, dy), textcoords="offset points", fontsize=9, gid="extreme-label")
    steady_axes(fig)
    fig.canvas.draw()
    lo, hi = narrow.get_xlim()
    assert len([v for v in narrow.get_xticks() if lo <= v <= hi]) <= 4
    assert len([v for v in plain.get_xticks() if v >= 600 and v <= 700]) >= 5
    _separate_labels(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in (narrow, plain):
        boxes = [a.get_window_extent(renderer) for a in ax.texts]
        assert all(b.y1 <= ax.bbox.y1 + 1 for b in boxes), [b.y1 for b in boxes]
        assert not boxes[0].overlaps(boxes[1])

def test_the_slower_speed_suggested_is_below_the_one_given():
    """A review: ``--speed 20`` on a 39 s motion was told "--speed 20 plays it in 1.9 s"."""
    from hexaplan.report.animate_command import SHORT_VIDEO, slower_speed

    for duration, speed in ((39.0, 20.0), (3.0, 2.0), (5.6, 2.9), (10.0, 8.0), (0.115, 1.0)):
        assert duration / speed < SHORT_VIDEO
        slower = slower_speed(duration)
        assert slower < speed and duration / slower >= SHORT_VIDEO, (duration, speed, slower)


def test_characters_the_fonts_lack_are_drawn_without_a_warning_each(tmp_path):
    """A trial's stage named in Chinese with an emoji printed 33 lines of matplotlib's
    "Glyph ... missing from font(s)" warnings, with their source paths, for one report."""
    import warnings

    from hexaplan.report.figures import _render
    from hexaplan.report.style import new_figure

    def draw():
        fig = new_figure((4, 3))
        fig.suptitle("接近 \U0001F680 stage")
        fig.add_subplot(1, 1, 1).set_title("插入")
        return fig

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        written = _render("glyphs", draw, tmp_path, stamp="stage 1 of 1: 接近")
    assert [p.name for p in written] == ["glyphs.png", "glyphs.svg"]
    assert not [w for w in caught if "Glyph" in str(w.message)], [str(w.message) for w in caught]
