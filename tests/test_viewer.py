"""report.html in a real headless Chromium, driven over the DevTools protocol: the machine view
draws, plays, scrubs and changes speed; the leg lengths it shows equal the Python model's for
every Euler convention; its velocities, accelerations, jerks and utilisations equal the
Python evaluation's; and the page needs no horizontal scrolling in a 1400 px window. Skipped
when no chromium is installed. In the slow suite: a browser and a run folder of its own take
about 20 s of the two cores (the report's page itself is checked in the fast suite,
``tests/test_report.py``)."""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from hexaplan.cli import main

pytestmark = pytest.mark.slow

ARTIFACTS = Path(__file__).parent / "artifacts"


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no chromium on PATH (install it, e.g. apt-get install chromium, to run the "
                "browser tests of report.html)")


class Browser:
    """One headless Chromium, one page, driven over ``--remote-debugging-pipe`` (the DevTools
    protocol on file descriptors 3 and 4: NUL-terminated JSON messages)."""

    def __init__(self, profile: Path, width: int = 1400, height: int = 1000):
        cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
               "--disable-dev-shm-usage", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run",
               "--allow-file-access-from-files", f"--user-data-dir={profile}",
               "--remote-debugging-pipe", f"--window-size={width},{height}", "about:blank"]
        to_chrome, self._out = os.pipe()
        self._in, from_chrome = os.pipe()

        def plumb():
            os.dup2(to_chrome, 3)
            os.dup2(from_chrome, 4)

        self.proc = subprocess.Popen(cmd, pass_fds=(3, 4), preexec_fn=plumb,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome)
        os.close(from_chrome)
        self.buf, self.next_id, self.events, self.session = b"", 0, [], None
        page = next(t for t in self.send("Target.getTargets")["targetInfos"] if t["type"] == "page")
        self.session = self.send("Target.attachToTarget", {"targetId": page["targetId"],
                                                           "flatten": True})["sessionId"]
        self.send("Page.enable")
        self.send("Runtime.enable")

    def send(self, method: str, params: dict | None = None, timeout: float = 60.0) -> dict:
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if self.session and not method.startswith("Target."):
            msg["sessionId"] = self.session
        os.write(self._out, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" not in self.buf:
                ready, _, _ = select.select([self._in], [], [], max(0.0, deadline - time.monotonic()))
                if not ready:
                    raise TimeoutError(f"chromium did not answer {method} in {timeout} s")
                chunk = os.read(self._in, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed the DevTools pipe")
                self.buf += chunk
            raw, self.buf = self.buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]
            self.events.append(reply)

    def js(self, expression: str):
        """The value of a JavaScript expression in the page (JSON-able)."""
        res = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                             "awaitPromise": True})
        if "exceptionDetails" in res:
            raise AssertionError(f"page script failed: {res['exceptionDetails']}")
        return res["result"].get("value")

    def open(self, url: str, timeout: float = 30.0) -> None:
        self.send("Page.navigate", {"url": url})
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            time.sleep(0.05)
            try:
                if self.js("window.hexaplanReady === true && document.readyState === 'complete'"):
                    return
            except AssertionError:
                pass
        raise TimeoutError(f"{url} never became ready")

    def errors(self) -> list:
        return [e for e in self.events if e.get("method") == "Runtime.exceptionThrown"
                or (e.get("method") == "Runtime.consoleAPICalled"
                    and e["params"].get("type") in ("error", "warning"))]

    def screenshot(self, path: Path, clip: dict | None = None) -> None:
        import base64

        params = {"format": "png"}
        if clip:
            params |= {"clip": clip | {"scale": 1}, "captureBeyondViewport": True}
        path.write_bytes(base64.b64decode(self.send("Page.captureScreenshot", params)["data"]))

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._out)
        os.close(self._in)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A small real run folder (no refinement, no generations, motions of at most 20 s: a few
    seconds), with a solution chosen by ``hexaplan select`` and a simulation beside it, and its
    report."""
    import hexaplan.cli
    from hexaplan.config import default_config_text
    from hexaplan.report import build_report
    from tomltext import with_time_bound

    folder = tmp_path_factory.mktemp("viewer")
    (folder / "short.toml").write_text(with_time_bound(default_config_text(), 20.0))
    out = folder / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hexaplan.cli, "_build_report", lambda out, records=None, **kw: None)
        assert main(["plan", "--config", str(folder / "short.toml"), "--out", str(out),
                     "--generations", "0", "--population", "8", "--no-refine", "--quiet"]) == 0
    assert main(["select", str(out), "--by", "knee"]) == 0
    sim = out / "simulations" / "feedforward-pd"
    sim.mkdir(parents=True)
    from PIL import Image

    Image.new("RGB", (2400, 300), "white").save(sim / "tracking.png")     # wider than any window
    (sim / "simulation.json").write_text(json.dumps(
        {"controller": "feedforward-pd", "max_position_error_mm": 0.0421, "feedback_ratio": 0.12}))
    build_report(out)
    return out


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    b = Browser(tmp_path_factory.mktemp("chromium-profile"))
    yield b
    b.close()


def _front(run: Path) -> list:
    return json.loads((run / "front.json").read_text())


def _python_legs(config, record: dict, t) -> np.ndarray:
    """Leg lengths (mm) of a front member at times t, with hexaplan.kinematics."""
    from hexaplan.io import SolutionFile
    from hexaplan.kinematics import leg_lengths
    from hexaplan.mechanism import build_mechanism
    from hexaplan.trajectory import evaluate_t, make_layout, samples_at
    from hexaplan.units import MM

    spline = SolutionFile(data=record, where="front", config=None).spline(make_layout(config))
    s = samples_at(spline, np.asarray(t, dtype=float))
    pose = evaluate_t(spline, s.t, s.span, order=0)[:, 0, :].T       # (n, 6) SI
    return leg_lengths(build_mechanism(config), pose) / MM


# ---------------------------------------------------------------------------------------------


def _frames(browser, n: int):
    """Wait ``n`` animation frames of the playing machine view: its snapshot then, and the
    animation seconds per second of the frames' own clock from the second to the third frame
    played inside the motion (the first only starts the view's clock; None if the motion ended
    first, ``n`` is at least 3). The view steps its clock in each frame before this callback
    (it asked for the frame first), from the same frame time, so the rate is its speed to
    rounding, however far apart a busy machine spaces the frames."""
    return browser.js(f"""new Promise((done) => {{
        const m = hexaplanViewer.machine, seen = [];
        const frame = (now) => {{
            if (m.playing && m.t < m.tf) seen.push([now, m.t]);
            if (seen.length >= {n} || !m.playing) {{
                const rate = seen.length >= 3 ? (seen[2][1] - seen[1][1]) * 1000
                                                / (seen[2][0] - seen[1][0]) : null;
                done([m.snapshot(), rate]);
            }} else requestAnimationFrame(frame);
        }};
        requestAnimationFrame(frame);
    }})""")


def test_machine_view_draws_and_plays(run_dir, browser):
    browser.open((run_dir / "report.html").as_uri())
    assert browser.js("document.getElementById('errors').textContent") == ""
    state = browser.js("hexaplanViewer.machine.snapshot()")
    assert state["member"] is not None and state["member"] == browser.js("hexaplanViewer.selected()")
    assert state["t"] == 0 and not state["playing"] and state["draws"] >= 1
    # the canvas holds a drawing: many non-white pixels, in many colours
    painted = browser.js("""(() => {
        const c = document.getElementById('machine'), d = c.getContext('2d')
            .getImageData(0, 0, c.width, c.height).data;
        let ink = 0; const colours = new Set();
        for (let k = 0; k < d.length; k += 4) if (d[k] + d[k + 1] + d[k + 2] < 720) {
            ink += 1; colours.add((d[k] >> 4) * 256 + (d[k + 1] >> 4) * 16 + (d[k + 2] >> 4)); }
        return [ink, colours.size, c.width * c.height];
    })()""")
    assert painted[0] > 0.03 * painted[2] and painted[1] > 50
    # play: time runs at the chosen speed and the legs move (counted in the browser's frames,
    # not in wall time, which a busy machine stretches)
    browser.js("document.getElementById('mv-play').click()")
    moving, rate = _frames(browser, 6)
    assert moving["playing"] and 0.0 < moving["t"] < moving["tf"]
    # a redraw in every frame but, at most, the first (which may only start the view's clock:
    # whether the click's frame or this count's comes first is the browser's; 6 >= 1 + 6 failed
    # once in a fresh clone)
    assert moving["draws"] >= state["draws"] + 5
    assert rate == pytest.approx(1.0, rel=1e-9)
    assert np.abs(np.subtract(moving["top"], state["top"])).max() > 1e-6
    assert np.abs(np.subtract(moving["lengths"], state["lengths"])).max() > 1e-6
    # pause: time stops
    browser.js("document.getElementById('mv-play').click()")
    paused = browser.js("hexaplanViewer.machine.snapshot()")
    time.sleep(0.3)
    assert not paused["playing"] and browser.js("hexaplanViewer.machine.snapshot().t") == paused["t"]
    # speed: 10x runs about ten times as fast
    browser.js("(() => { const s = document.getElementById('mv-speed'); s.value = '10';"
               " s.dispatchEvent(new Event('change')); document.getElementById('mv-play').click(); })()")
    _, rate = _frames(browser, 3)
    fast = browser.js("hexaplanViewer.machine.pause()")
    assert fast["speed"] == 10 and rate == pytest.approx(10.0, rel=1e-9)
    # the slider scrubs
    tf = fast["tf"]
    browser.js("(() => { const s = document.getElementById('mv-time'); s.value = '750';"
               " s.dispatchEvent(new Event('input')); })()")
    assert browser.js("hexaplanViewer.machine.snapshot().t") == pytest.approx(0.75 * tf, rel=1e-9)
    assert re.search(r"\d", browser.js("document.getElementById('mv-legs').textContent"))
    # a value that rounds to zero reads "0.000", never "-0.000"
    assert browser.js("[HexaModel.fixed(-0.00004, 3), HexaModel.fixed(-0.4, 0), "
                      "HexaModel.fixed(-0.0006, 3), HexaModel.fixed(0.0, 2)]") == \
        ["0.000", "0", "-0.001", "0.00"]
    cells = browser.js("[...document.querySelectorAll('#mv-legs td')].map((td) => td.textContent)")
    assert not [c for c in cells if re.fullmatch(r"-0(\.0*)?", c)]
    assert browser.errors() == []


def test_machine_view_matches_the_python_evaluation(run_dir, browser):
    """Lengths, derivatives and utilisations of the view at three instants of an extreme (whose
    forces the page carries) equal those of the Python model (the trajectory CSV rows)."""
    from hexaplan.io import TRAJECTORY_COLUMNS as COLS
    from hexaplan.report.motion import leg_utilisation
    from hexaplan.report.records import evaluate_table, leg_quantities
    from hexaplan.solutions import open_solution
    from hexaplan.units import MM

    browser.open((run_dir / "report.html").as_uri())
    summary = json.loads((run_dir / "summary.json").read_text())
    i = summary["extremes"]["min_time"]["index"]
    opened = open_solution(run_dir / "trajectories" / "min_time.json")
    tf = float(opened.spline.duration[0])
    times = [0.137 * tf, 0.5 * tf, 0.91 * tf]
    shown = browser.js(f"(() => {{ hexaplanViewer.select({i}); const m = hexaplanViewer.machine;"
                       f" return {json.dumps(times)}.map((t) => m.setTime(t)); }})()")
    rows = evaluate_table(opened.problem, opened.spline, np.array(times))
    _, _, legs = leg_quantities(rows, list(COLS), np.asarray(opened.mechanism.stroke_zero) / MM)
    limits = {c.key: c.setting for c in opened.problem.constraints}
    util, _ = leg_utilisation(legs, limits)
    for k, s in enumerate(shown):
        assert s["member"] == i and s["t"] == pytest.approx(times[k])
        np.testing.assert_allclose(s["lengths"], legs["len"][k], atol=1e-7)
        np.testing.assert_allclose(s["velocity"], legs["vel"][k], atol=1e-8)
        np.testing.assert_allclose(s["acceleration"], legs["acc"][k], atol=1e-7)
        np.testing.assert_allclose(s["jerk"], legs["jerk"][k], atol=1e-6)
        # forces are sampled for the page (400 points, linear in between): close, not exact
        np.testing.assert_allclose(s["force"], legs["force"][k], rtol=2e-3)
        np.testing.assert_allclose(s["util"], util[k], atol=2e-3)
    assert browser.errors() == []


def _convention_folder(run_dir: Path, dest: Path, euler: str, edit=lambda text: text) -> Path:
    """The run folder planned for "xyz", re-read as a machine of another Euler convention
    (and a goal with larger angles, so that conventions differ by centimetres; ``edit``
    changes the config text further): config.toml changed, the trajectory CSVs recomputed on
    that machine at 25 Hz."""
    from hexaplan.config import parse_config
    from hexaplan.io import SolutionFile, write_trajectory
    from hexaplan.problem import make_problem
    from hexaplan.trajectory import uniform_samples

    dest.mkdir(parents=True)
    for name in ("front.json", "summary.json"):
        shutil.copyfile(run_dir / name, dest / name)
    text = (run_dir / "config.toml").read_text()
    text, n = re.subn(r'(?m)^euler = "\w+"', f'euler = "{euler}"', text)
    assert n == 1
    text, n = re.subn(r"(?m)^goal = \[(.*)\]$", lambda m: "goal = [" + ", ".join(
        m.group(1).split(",")[:3] + [" 12.0", " -9.0", " 15.0"]) + "]", text)
    assert n == 1
    text = edit(text)
    (dest / "config.toml").write_text(text)
    config = parse_config(text)
    problem = make_problem(config)
    front = _front(run_dir)
    for name, entry in json.loads((run_dir / "summary.json").read_text())["extremes"].items():
        spline = SolutionFile(data=front[entry["index"]], where=name, config=None).spline(problem.layout)
        write_trajectory(dest / "trajectories" / f"{name}.csv", problem, spline,
                         uniform_samples(spline, 25.0))
    return dest


def _viewer_legs_per_convention(run_dir, browser, tmp_path, conventions) -> dict:
    """The viewer's leg lengths at three instants, checked against Python's, per convention."""
    from hexaplan.config import parse_config
    from hexaplan.report.data import load_run
    from hexaplan.report.html import write_html

    front = _front(run_dir)
    member = max(range(len(front)), key=lambda k: front[k]["duration"])
    seen = {}
    for euler in conventions:
        folder = _convention_folder(run_dir, tmp_path / euler, euler)
        page = write_html(load_run(folder), [])
        config = parse_config((folder / "config.toml").read_text())
        tf = front[member]["duration"]
        times = [0.21 * tf, 0.55 * tf, 0.83 * tf]
        browser.open(page.as_uri())
        got = browser.js(f"(() => {{ hexaplanViewer.select({member}); return "
                         f"{json.dumps(times)}.map((t) => hexaplanViewer.machine.setTime(t).lengths); }})()")
        want = _python_legs(config, front[member], times)
        np.testing.assert_allclose(got, want, atol=1e-7, err_msg=f"euler {euler}")
        # the page's own check against the (recomputed) trajectories passes too
        assert float(browser.js("document.body.dataset.selfcheck")) < 1e-3, euler
        seen[euler] = want
    assert browser.errors() == []
    # the conventions really differ here (the test could not pass by ignoring the setting)
    others = [np.abs(v - seen["xyz"]).max() for k, v in seen.items() if k != "xyz"]
    assert min(others) > 0.1
    return seen


@pytest.mark.parametrize("gravity, up", [("[0.0, -9.81, 0.0]", (0, 1, 0)),
                                         ("[0.0, 0.0, -9.81]", (0, 0, 1)),
                                         ("[9.81, 0.0, 0.0]", (-1, 0, 0))])
def test_machine_view_stands_the_machine_up_against_gravity(run_dir, browser, tmp_path, gravity, up):
    """Up on the screen is against gravity, whichever axis of {S} that is."""
    from hexaplan.report.data import load_run
    from hexaplan.report.html import write_html

    def turn(text):
        text, n = re.subn(r"(?m)^gravity = \[.*?\]", f"gravity = {gravity}", text)
        assert n == 1
        return text

    page = write_html(load_run(_convention_folder(run_dir, tmp_path / "run", "xyz", turn)), [])
    browser.open(page.as_uri())
    assert browser.js("document.getElementById('errors').textContent") == ""
    far = [1000.0 * c for c in up]
    low, high = browser.js(f"(() => {{ const m = hexaplanViewer.machine; m.resetView(); return "
                           f"[m.project([0, 0, 0]).y, m.project({json.dumps(far)}).y]; }})()")
    assert high < low - 50                               # screen y grows downwards
    assert browser.errors() == []


def test_machine_view_leg_lengths_for_extrinsic_intrinsic_and_proper_euler(run_dir, browser, tmp_path):
    """One of each family (extrinsic Tait-Bryan, intrinsic, proper Euler), quickly (all 24
    in the slow suite)."""
    seen = _viewer_legs_per_convention(run_dir, browser, tmp_path, ("xyz", "ZYX", "zxz"))
    assert len(seen) == 3


@pytest.mark.slow
def test_machine_view_leg_lengths_for_every_euler_convention(run_dir, browser, tmp_path):
    from hexaplan.config import EULER_SEQUENCES

    seen = _viewer_legs_per_convention(run_dir, browser, tmp_path, EULER_SEQUENCES)
    assert len(seen) == 24


def test_no_horizontal_scrolling_at_1400_px(run_dir, tmp_path):
    b = Browser(tmp_path / "profile", width=1400, height=1000)
    try:
        b.open((run_dir / "report.html").as_uri())
        width, client, inner = b.js("[document.documentElement.scrollWidth, "
                                    "document.documentElement.clientWidth, window.innerWidth]")
        assert inner == 1400
        assert width <= 1400 and width <= client, (width, client)
        # every section is there: machine view, selected solution, simulation
        ids = b.js("[...document.querySelectorAll('figure')].map((f) => f.id)")
        assert "fig-legs_selected-knee" in ids and "fig-simulation_feedforward-pd" in ids
        caption = b.js("document.querySelector('#fig-simulation_feedforward-pd figcaption').textContent")
        assert "feedforward-pd" in caption and "0.04210 mm" in caption and "0.1200" in caption
        top = b.js("(() => { const r = document.querySelector('.machine').getBoundingClientRect();"
                   " return [r.left + scrollX, r.top + scrollY, r.width, r.height]; })()")
        ARTIFACTS.mkdir(exist_ok=True)
        b.screenshot(ARTIFACTS / "report-machine.png",
                     {"x": top[0], "y": top[1], "width": top[2], "height": top[3]})
        assert b.errors() == []
    finally:
        b.close()


def test_the_page_shows_utilisations_as_the_library_does(run_dir, browser):
    """The selection panel shows each member's certified bounds (the front's
    certified_utilisation), in percentages that read on the right side of 100 % exactly as
    hexaplan.text.percent writes them: 99.97 % is not "100.0 %"."""
    from hexaplan.text import percent

    browser.open((run_dir / "report.html").as_uri())
    values = [0.0, 0.0042, 0.00005, 0.5, 0.9996, 0.99996, 1.0, 1.00004, 1.0004, 1.5, 12.345]
    shown = browser.js(f"{values}.map((v) => HexaModel.pct(v))")
    assert shown == [percent(v) for v in values]
    assert percent(0.99996) == "99.996 %" and percent(1.00004) == "100.004 %"
    panel = browser.js("document.getElementById('sel-util').textContent")
    assert "certified utilisation" in panel
    member = _front(run_dir)[browser.js("hexaplanViewer.selected()")]
    for key, u in member["certified_utilisation"].items():
        assert percent(u) in panel, (key, u, panel)
