"""hexaplan.report: figures and report.html from a run folder's files alone, and the page in a
real headless browser (skipped when no chromium is installed)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from hexaplan.cli import main
from hexaplan.config import shipped_config_text
from hexaplan.report import build_report

STEMS = ["pareto", "pose"] + [f"{kind}_{name}" for name in ("min_time", "min_energy", "min_jerk")
                              for kind in ("legs", "limits", "safety")]
ARTIFACTS = Path(__file__).parent / "artifacts"
WRITERS_RECORDS: dict = {}
"""The records ``hexaplan plan`` handed to the report step of the module's run (:func:`planned`)."""


@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> Path:
    """A small real run folder, planned once for the module: the default config with motions
    of at most 20 s (the tiny search's slowest take the default's 60 s, and their 1 kHz tables
    were most of the time); refinement is off to keep it short. The plan's own report step is
    skipped: the fixtures below build it explicitly."""
    import hexaplan.cli
    from hexaplan.config import default_config_text
    from tomltext import with_time_bound

    folder = tmp_path_factory.mktemp("report")
    (folder / "short.toml").write_text(with_time_bound(default_config_text(), 20.0))
    out = folder / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hexaplan.cli, "_build_report",
                   lambda out, records=None, **kw: WRITERS_RECORDS.update(records or {}))
        assert main(["plan", "--config", str(folder / "short.toml"), "--out", str(out),
                     "--generations", "3", "--population", "20", "--no-refine", "--quiet"]) == 0
    assert not (out / "report.html").exists()
    return out


@pytest.fixture(scope="module")
def built(planned) -> tuple[Path, list[Path]]:
    """The run folder after ``build_report``, and what it returned."""
    return planned, build_report(planned)


@pytest.fixture(scope="module")
def run_dir(built) -> Path:
    """A run folder with its figures and report.html."""
    return built[0]


def _copy(run_dir: Path, dest: Path) -> Path:
    """The run folder's inputs, without any report output."""
    shutil.copytree(run_dir, dest, ignore=shutil.ignore_patterns("figures", "report.html",
                                                                  "checkpoint.bin"))
    return dest


def _leftovers(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*.tmp")]


# ---------------------------------------------------------------------------------------------


def test_build_report_writes_png_svg_and_html(built):
    run, written = built
    figs = run / "figures"
    expected = {figs / f"{s}.{ext}" for s in STEMS for ext in ("png", "svg")} | {run / "report.html"}
    assert set(written) == expected
    for stem in STEMS:
        assert (figs / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "<svg" in (figs / f"{stem}.svg").read_text(encoding="utf-8")[:2000]
    assert not _leftovers(run)


def test_report_html_is_self_contained(run_dir):
    page = (run_dir / "report.html").read_text(encoding="utf-8")

    class Refs(HTMLParser):
        def __init__(self):
            super().__init__()
            self.refs: list[tuple[str, str, str]] = []

        def handle_starttag(self, tag, attrs):
            for key, value in attrs:
                if key in ("src", "href", "srcset", "data", "poster") and value:
                    self.refs.append((tag, key, value))

    parser = Refs()
    parser.feed(page)
    external = [r for r in parser.refs if re.match(r"^\s*(https?:)?//", r[2], re.I)]
    assert external == []
    assert "http://" not in page and "https://" not in page
    assert not re.search(r"<link\b", page, re.I)
    assert not re.search(r"<script[^>]*\bsrc=", page, re.I)
    imgs = [v for tag, key, v in parser.refs if tag == "img"]
    assert len(imgs) == len(STEMS) and all(v.startswith("data:image/png;base64,") for v in imgs)
    # the embedded data: the whole front, with what the page needs to draw trajectories
    blob = re.search(r'<script type="application/json" id="hexaplan-data">(.*?)</script>', page, re.S)
    data = json.loads(blob.group(1))
    front = json.loads((run_dir / "front.json").read_text())
    assert len(data["front"]) == len(front) > 0
    assert {"control_points", "knots", "duration"} <= set(data["front"][0])
    assert len(data["mechanism"]["base_joints"]) == 6


def test_table_numbers_keep_their_digits_without_an_exponent_in_the_usual_range():
    """A simulator's 34.7 kJ read "3.472e+04 J" in the report's tables."""
    from hexaplan.report.html import _num

    assert _num(34720.4, 4) == "34720" and _num(631.08, 4) == "631.1"
    assert _num(0.02058, 4) == "0.02058" and _num(9.933, 5) == "9.9330"
    assert _num(1.5e-6, 4) == "1.500e-06" and _num(None) == _num(float("inf")) == "–"


def test_stroke_is_measured_from_the_home_pose(run_dir, tmp_path):
    """With home != start the stroke does not start at zero: it is l - l(home)."""
    from hexaplan.config import parse_config
    from hexaplan.kinematics import leg_lengths
    from hexaplan.mechanism import build_mechanism
    from hexaplan.report.data import load_run
    from hexaplan.units import MM, pose_to_si

    run = _copy(run_dir, tmp_path / "run")
    text = (run / "config.toml").read_text()
    home = [10.0, 1010.0, 5.0, 1.0, -0.5, 0.5]
    text, n = re.subn(r"(?m)^home = .*$", f"home = {home}", text)
    assert n == 1
    (run / "config.toml").write_text(text)
    data = load_run(run)
    mech = build_mechanism(parse_config(text))
    zero = leg_lengths(mech, pose_to_si(home)) / MM
    np.testing.assert_allclose(data.stroke_zero_mm, zero, atol=1e-9)
    tr = data.trajectories["min_time"]
    np.testing.assert_allclose(tr.legs["stroke"], tr.legs["len"] - zero, atol=1e-9)
    assert np.abs(tr.legs["stroke"][0]).max() > 1.0      # start is not home any more


def test_cli_report_rejects_a_folder_that_is_not_a_run(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a hexaplan run folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_cli_report_names_a_malformed_file_and_writes_nothing(run_dir, tmp_path, capsys):
    run = _copy(run_dir, tmp_path / "run")
    (run / "summary.json").write_text("{not json")
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert "summary.json" in err and "Traceback" not in err
    assert not (run / "report.html").exists() and not (run / "figures").exists()
    run2 = _copy(run_dir, tmp_path / "run2")
    (run2 / "trajectories" / "min_jerk.csv").unlink()
    assert main(["report", str(run2)]) == 2
    assert "min_jerk.csv" in capsys.readouterr().err
    assert not (run2 / "report.html").exists()


def test_the_report_shows_its_figures_progress(run_dir, reported, tmp_path, capsys,
                                               monkeypatch):
    """After the certification's bar, seconds passed in silence while the figures were drawn
    (a trial took it for a hang): the figures drawn are counted, and --quiet turns it off."""
    import hexaplan.report

    # the figures drawn by `hexaplan report` of a run with a selected solution (:func:`reported`,
    # whose drawing the test of selected solutions reads too: each drew them all again)
    drawn_run, code, _, err = reported
    assert code == 0
    figures = len(list((drawn_run / "figures").glob("*.png")))
    assert figures > 3 and f"report (figures) {figures}/{figures}" in err, err
    # --quiet: the same progress calls, from a stand-in for the drawing (drawing every figure
    # again took half the test), print no bar; without --quiet the stand-in's calls do
    run = _copy(run_dir, tmp_path / "run")
    calls = []

    def drawn(out, records=None, progress=None):
        for done in range(1, figures + 1):
            progress(done, figures)
            calls.append(done)
        return []
    monkeypatch.setattr(hexaplan.report, "build_report", drawn)
    assert main(["report", str(run)]) == 0
    assert f"report (figures) {figures}/{figures}" in capsys.readouterr().err
    calls.clear()
    assert main(["report", str(run), "--quiet"]) == 0
    assert calls == list(range(1, figures + 1))
    assert "report (figures)" not in capsys.readouterr().err


def test_an_interrupted_report_says_what_is_incomplete_and_how_to_redo_it(run_dir, tmp_path,
                                                                           capsys, monkeypatch):
    """It said only "hexaplan: interrupted"; a figure or the page may be left half new."""
    import hexaplan.report

    run = _copy(run_dir, tmp_path / "run")

    def interrupted(out, records=None, progress=None):
        raise KeyboardInterrupt
    monkeypatch.setattr(hexaplan.report, "build_report", interrupted)
    assert main(["report", str(run)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"interrupted while drawing the report of {run}/" in err[0]
    assert f"`hexaplan report {run}` draws them again" in err[0]


def test_a_sequence_stage_s_report_bar_names_the_stage(capsys):
    from hexaplan.cli import _report_with_progress
    from hexaplan.progress import sequence_stage

    def build(progress):
        progress(1, 2)
        progress(2, 2)
        return []
    _report_with_progress(build, False, label=sequence_stage(1, "insertion", 2))
    assert "2/2 insertion: report (figures) 2/2" in capsys.readouterr().err


def test_report_of_an_empty_front(run_dir, tmp_path):
    run = _copy(run_dir, tmp_path / "run")
    shutil.rmtree(run / "trajectories")
    (run / "front.json").write_text("[]\n")
    summary = json.loads((run / "summary.json").read_text())
    summary["extremes"] = {}
    (run / "summary.json").write_text(json.dumps(summary))
    written = build_report(run)
    assert {p.name for p in written} == {"pareto.png", "pareto.svg", "report.html"}
    assert "front is empty" in (run / "report.html").read_text()


def test_report_of_a_run_that_found_nothing_on_a_machine_without_reference(tmp_path):
    """A real nothing-feasible run of a machine with no reference solutions: the empty front's
    figure has nothing at all to scale its axes by (it raised in numpy's min); the page says
    why the front is empty."""
    from hexaplan.config import load_config
    from hexaplan.mechanism import build_mechanism
    from hexaplan.task import analyse_task

    config = load_config("precision")
    assert config.reference is None
    floor = analyse_task(config, build_mechanism(config)).min_time
    text = shipped_config_text("precision").replace(
        "time_bounds = [0.05, 8.0]", f"time_bounds = [0.05, {1.02 * floor:.4f}]")
    path = tmp_path / "tight.toml"
    path.write_text(text, encoding="utf-8")
    run = tmp_path / "run"
    assert main(["plan", "--config", str(path), "--out", str(run), "--population", "8",
                 "--generations", "1", "--no-refine", "--quiet"]) == 3
    assert not (run / "report.html").exists()
    assert main(["report", str(run)]) == 0
    page = (run / "report.html").read_text()
    assert "The front is empty: no feasible trajectory was found (the least-violating" in page
    # nothing to draw: no figure of four empty panels
    assert not (run / "figures" / "pareto.png").exists() and 'id="fig-pareto"' not in page


# ---------------------------------------------------------------------------------------------
# a real browser


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no chromium on PATH (install it, e.g. apt-get install chromium, to run the "
                "browser test of report.html)")


def _browser(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--no-first-run", f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180)


def _page_errors(stderr: str, page: str) -> list[str]:
    """Console messages and uncaught errors that come from the page."""
    return [line for line in stderr.splitlines()
            if "Uncaught" in line or ("CONSOLE" in line and page in line)]


def test_browser_draws_the_front_without_errors(run_dir, tmp_path):
    page = run_dir / "report.html"
    proc = _browser(tmp_path, "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000",
                    "--dump-dom", page.as_uri())
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    plotted = re.search(r'data-plotted="(\d+)"', dom)
    assert plotted, "the 3-D plot was never drawn (no data-plotted on <body>)"
    n_front = len(json.loads((run_dir / "front.json").read_text()))
    assert int(plotted.group(1)) == n_front > 0
    assert _page_errors(proc.stderr, page.name) == []
    assert '<div id="errors"></div>' in dom, "the page reported a script error"
    # the page's own spline + kinematics agree with the exported 1 kHz trajectories
    check = re.search(r'data-selfcheck="([^"]+)"', dom)
    assert check and float(check.group(1)) < 1e-3
    # the selection panel and the tables are filled
    assert re.search(r'<h3 id="sel-title">Front member #\d+', dom)
    assert dom.count('<tr data-index=') >= 3


def test_browser_picks_the_clicked_member(run_dir, tmp_path):
    page = run_dir / "report.html"
    summary = json.loads((run_dir / "summary.json").read_text())
    target = summary["extremes"]["min_jerk"]["index"]
    proc = _browser(tmp_path, "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000",
                    "--dump-dom", page.as_uri() + f"#pick={target}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    selected = re.search(r'data-selected="(\d+)"', proc.stdout)
    assert selected
    F = np.array([[s["objectives"][k] for k in ("time_s", "energy_J", "max_jerk_mm_s3")]
                  for s in json.loads((run_dir / "front.json").read_text())])
    F[:, 2] = np.log10(F[:, 2])
    scale = np.ptp(F, axis=0) + 1e-12
    # the nearest point on screen: the target itself, or one drawn on top of it
    assert np.abs((F[int(selected.group(1))] - F[target]) / scale).max() < 0.02
    assert _page_errors(proc.stderr, page.name) == []


def test_browser_screenshot(run_dir, tmp_path):
    shot = tmp_path / "report.png"
    proc = _browser(tmp_path, "--hide-scrollbars", "--virtual-time-budget=5000",
                    f"--screenshot={shot}", "--window-size=1400,2000", (run_dir / "report.html").as_uri())
    assert proc.returncode == 0 and shot.is_file(), proc.stderr[-2000:]
    ARTIFACTS.mkdir(exist_ok=True)
    shutil.copyfile(shot, ARTIFACTS / "report.png")
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (1400, 2000)
        # the 3-D canvas region is drawn (viridis points, axes), not a blank page
        colours = im.convert("RGB").crop((40, 500, 820, 1150)).getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 200


# ---------------------------------------------------------------------------------------------
# selected solutions, simulations, figures shared with `hexaplan plot`


def _png(path: Path, size=(320, 200)) -> Path:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", size, "#dde4ee").save(path)
    return path


@pytest.fixture(scope="module")
def reported(run_dir, tmp_path_factory):
    """``hexaplan report`` of a copy of the run with a solution saved by ``select`` and
    simulations beside it, drawn once for the module: ``(run, exit code, stdout, stderr)`` of
    the report command (the tests that use it only read the folder)."""
    import contextlib
    import io

    run = _copy(run_dir, tmp_path_factory.mktemp("reported") / "run")
    assert main(["select", str(run), "--by", "knee"]) == 0
    sims = run / "simulations"
    _png(sims / "pd" / "tracking.png")
    (sims / "pd" / "simulation.json").write_text(json.dumps(
        {"controller": "pd", "max_position_error_mm": 1.25, "feedback_ratio": 0.5,
         "rms_position_error_mm": 0.4, "nested": {"ignored": True}}))
    _png(sims / "no-metrics" / "tracking.png")        # no simulation.json: a plain caption
    (sims / "unfinished").mkdir()                    # no tracking.png: left out
    # hexaplan simulate's own folders beside the run's solutions (its default --out)
    _png(run / "trajectories" / "min_time.sim" / "tracking.png")
    (run / "trajectories" / "min_time.sim" / "simulation.json").write_text(json.dumps(
        {"controller": "feedforward-pd", "max_position_error_mm": 0.002}))
    _png(run / "selected-knee.sim" / "tracking.png")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["report", str(run)])
    return run, code, out.getvalue(), err.getvalue()


def test_report_draws_selected_solutions_and_simulations(reported):
    """``hexaplan report`` rebuilds a run folder's figures and page, with the solutions saved
    by ``select`` and the simulations beside them."""
    run, code, out, _ = reported
    assert code == 0
    assert "wrote" in out
    figs = run / "figures"
    written = set(figs.iterdir())
    assert (run / "report.html").is_file()
    assert len(list(figs.glob("*.png"))) == len(STEMS) + 4
    for stem in ("pose", "legs", "limits", "safety"):
        assert figs / f"{stem}_selected-knee.png" in written
        assert figs / f"{stem}_selected-knee.svg" in written
    assert not any("simulations" in p.parts for p in written)    # shown, not written
    page = (run / "report.html").read_text(encoding="utf-8")
    assert page.count('<img src="data:image/png;base64,') == len(STEMS) + 4 + 2 + 2
    assert "Tracking of the simulation in trajectories/min_time.sim/: controller feedforward-pd" \
        in page and "Tracking of the simulation in selected-knee.sim/" in page
    caption = re.search(r'<figure id="fig-simulation_pd">.*?<figcaption>(.*?)</figcaption>', page, re.S)
    text = re.sub(r"<[^>]+>", "", caption.group(1))
    assert "controller pd" in text and "largest position error 1.250 mm" in text
    assert "feedback ratio 0.5000" in text and "rms position error 0.4000 mm" in text
    assert "ignored" not in text and "warning" not in text
    assert "no simulation.json" in page and "unfinished" not in page
    # the selected solution is a member of the front: a button selects it in the page
    knee = json.loads((run / "selected-knee.json").read_text())
    assert f'data-select="{knee["front_index"]}"' in page and "selected (knee)" in page
    blob = re.search(r'<script type="application/json" id="hexaplan-data">(.*?)</script>', page, re.S)
    data = json.loads(blob.group(1))
    assert str(knee["front_index"]) in data["force"]          # its forces, for the machine view
    assert not _leftovers(run)


def test_a_simulation_caption_warns_of_saturation_and_end_stops():
    """A simulation whose force saturated or whose leg reached an end stop says so first in
    its caption, before the other values (of which only the first few fit)."""
    from types import SimpleNamespace

    from hexaplan.report.figures import simulation_caption

    info = {"controller": "feedforward-pd", "max_position_error_mm": 180.0, "saturated": True,
            "reached_end_stop": True,
            "end_stop": {"leg": 6, "stop": "retracted", "t_s": 0.227, "stroke_mm": -143.2}}
    info |= {f"value_{k}_mm": float(k) for k in range(20)}
    text = simulation_caption(SimpleNamespace(name="heavy", info=info))
    assert "warning: the commanded force reached the force limit" in text, text
    assert "warning: leg 6 reached its retracted end stop at t = 0.227 s" in text, text
    quiet = simulation_caption(SimpleNamespace(name="fine", info=info | {
        "saturated": False, "reached_end_stop": False}))
    assert "warning" not in quiet, quiet


def test_report_refuses_a_bad_simulation(run_dir, tmp_path, capsys):
    run = _copy(run_dir, tmp_path / "run")
    _png(run / "simulations" / "a" / "tracking.png")
    (run / "simulations" / "a" / "simulation.json").write_text("[1, 2")
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert "simulation.json" in err and len(err.strip().splitlines()) == 1
    assert not (run / "report.html").exists() and not (run / "figures").exists()
    (run / "simulations" / "a" / "simulation.json").unlink()
    (run / "simulations" / "a" / "tracking.png").write_text("not a picture")
    assert main(["report", str(run)]) == 2
    assert "tracking.png: not a PNG" in capsys.readouterr().err
    assert not (run / "report.html").exists()


def test_plot_and_report_draw_the_same_record(run_dir):
    """``hexaplan plot`` evaluates a solution file at 1 kHz; the report evaluates the same
    member of front.json at the same rate on the run's config: one record, drawn by one set of
    figure functions (the report's objectives are the front's)."""
    from hexaplan.report.data import load_run
    from hexaplan.report.records import solution_record

    report = load_run(run_dir).trajectories["min_time"]
    plot = solution_record(run_dir / "trajectories" / "min_time.json")
    assert (plot.name, plot.label, plot.colour, plot.front_index) == \
        (report.name, report.label, report.colour, report.front_index)
    assert plot.samples == report.samples and plot.limit_info == report.limit_info
    np.testing.assert_array_equal(plot.t, report.t)
    for key in plot.legs:
        np.testing.assert_array_equal(plot.legs[key], report.legs[key], err_msg=key)
        np.testing.assert_array_equal(plot.peaks[key], report.peaks[key], err_msg=key)
    # the front's objectives come from the certification grid, the plot's from 1 kHz: the
    # absolute energy integrates |power|, whose kinks where the power changes sign leave a
    # quadrature difference between the two grids (1.8e-6 of a 20 s motion's)
    np.testing.assert_allclose(plot.objectives, report.objectives, rtol=1e-5)


def test_report_records_are_the_trajectory_csvs(run_dir):
    """The report's records hold what the 1 kHz trajectory CSVs hold, to the CSVs' 9 digits
    (the same record read from the CSV with ``read_trajectory_csv``): every peak over the
    full-rate rows, and the same thinned samples."""
    from hexaplan.report.data import load_run
    from hexaplan.report.records import read_trajectory_csv

    run = load_run(run_dir)
    record = run.trajectories["min_time"]                      # the shortest file
    csv = read_trajectory_csv(run_dir / "trajectories" / "min_time.csv", "min_time",
                              run.stroke_zero_mm)
    assert record.samples == csv.samples
    np.testing.assert_allclose(record.t, csv.t, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(record.pose, csv.pose, rtol=1e-8, atol=2e-5)
    for key in record.legs:
        # 9 significant digits: 1312.99186 mm is within 5e-6 mm
        np.testing.assert_allclose(record.legs[key], csv.legs[key], rtol=1e-8, atol=2e-5,
                                   err_msg=key)
        np.testing.assert_allclose(record.peaks[key], csv.peaks[key], rtol=1e-8, atol=2e-5,
                                   err_msg=key)


def test_report_of_a_folder_without_its_csvs_and_from_the_writers_records(run_dir, tmp_path):
    """The report needs only front.json, summary.json and config.toml: without the trajectory
    CSVs it loads the same records. And the records that ``hexaplan plan`` hands to its report
    (reduced by write_run from the rows it writes the CSVs from) are the ones the report computes
    from the folder."""
    from hexaplan.report.data import load_run

    run = _copy(run_dir, tmp_path / "run")
    for csv in (run / "trajectories").glob("*.csv"):
        csv.unlink()
    loaded, without = load_run(run_dir).trajectories, load_run(run).trajectories
    assert set(WRITERS_RECORDS) == set(loaded) == set(without) == {"min_time", "min_energy",
                                                                    "min_jerk"}
    for name, bare in WRITERS_RECORDS.items():
        assert bare.samples == loaded[name].samples == without[name].samples
        np.testing.assert_array_equal(without[name].t, loaded[name].t)
        np.testing.assert_allclose(bare.t, loaded[name].t, rtol=0, atol=1e-12)
        for key in bare.legs:
            np.testing.assert_array_equal(without[name].legs[key], loaded[name].legs[key])
            np.testing.assert_allclose(bare.peaks[key], loaded[name].peaks[key], rtol=1e-10,
                                       atol=1e-9, err_msg=f"{name} {key}")
            np.testing.assert_allclose(bare.legs[key], loaded[name].legs[key], rtol=1e-10,
                                       atol=1e-9, err_msg=f"{name} {key}")


@pytest.mark.slow
def test_no_report_figure_cuts_off_text(run_dir):
    """Every figure of the report: nothing drawn reaches past the figure's edge (the title of
    limits_* used to run off its right edge)."""
    import matplotlib

    from hexaplan.report.data import load_run
    from hexaplan.report.figures import pareto_figure
    from hexaplan.report.histories import legs_figure, limits_figure, pose_figure, safety_figure
    from hexaplan.report.style import overflow, rc

    run = load_run(run_dir)
    records = list(run.trajectories.values())
    draws = [("pareto", lambda: pareto_figure(run)), ("pose", lambda: pose_figure(records))]
    draws += [(f"{f.__name__}:{r.name}", lambda f=f, r=r: f(r)) for r in records
              for f in (legs_figure, limits_figure, safety_figure)]
    with matplotlib.rc_context(rc()):
        for name, draw in draws:
            cut = {side: px for side, px in overflow(draw()).items() if px > 0.5}
            assert cut == {}, (name, cut)


def test_simulations_come_in_the_extremes_order_then_by_name(tmp_path):
    """The page listed plan --simulate's simulations min_energy, min_jerk, min_time (by
    name), where every other section gives the extremes min_time, min_energy, min_jerk."""
    from hexaplan.report.data import load_simulations

    for name in ("pd", "min_jerk", "min_energy", "min_time", "a-first"):
        _png(tmp_path / "simulations" / name / "tracking.png")
    for stem in ("min_jerk", "min_time"):
        _png(tmp_path / "trajectories" / f"{stem}.sim" / "tracking.png")
        (tmp_path / "trajectories" / f"{stem}.json").write_text("{}")
    assert [s.name for s in load_simulations(tmp_path)] == [
        "min_time", "min_energy", "min_jerk", "a-first", "pd",
        "trajectories-min_time.sim", "trajectories-min_jerk.sim"]
