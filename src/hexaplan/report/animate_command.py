"""``hexaplan animate SOLUTION.json --out motion.mp4|motion.gif [--config FILE] [--fps N]
[--speed F]``: the machine playing a solution, rendered with matplotlib.

The base, the platform and the six legs are drawn in 3-D (Y up, to scale, in mm), each leg
coloured by its largest utilisation at that instant (:func:`hexaplan.report.motion.leg_utilisation`,
the colours of the report's machine view), with the path of the platform origin, the time and
the worst leg. A frame is drawn every ``speed / fps`` seconds of motion, evaluated with the
Python model at that instant. A GIF is written with Pillow (frames kept as palette images, so a
long motion does not hold megabytes per frame), an MP4 with ffmpeg (matplotlib's
``FFMpegWriter``, H.264); without ffmpeg an MP4 is refused with a one-line error. The file is
written atomically. Nothing heavy is imported until the command runs.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..cli import _int_at_least, _path, number_argument

__all__ = ["add_arguments", "run", "render", "FORMATS", "SIZE_IN", "DPI"]

FORMATS = (".gif", ".mp4")
SIZE_IN = (8.0, 6.0)
DPI = 100
"""Frames of 800 x 600 pixels (even sizes, as H.264 needs)."""
MAX_FRAMES = 20_000
"""Most frames a video may have (about 22 minutes at 15 fps)."""
GIF_MAX_FPS = 50
"""Most frames per second of a GIF (frame times of 2 cs; 1 cs is slowed to 10 by viewers)."""
MAX_FPS = 1000
"""Most frames per second (a trial's 1e308 was told it was not a positive number)."""


def add_arguments(parser: argparse.ArgumentParser, config_help: str) -> None:
    """The options of ``hexaplan animate`` (``config_help``, the CLI's text for a config
    option, does not fit here: a solution plays on the machine it records by default)."""
    parser.add_argument("solution", help="solution JSON")
    parser.add_argument("--out", type=_path, required=True,
                        help="the video: NAME.gif (Pillow) or NAME.mp4 (needs ffmpeg)")
    parser.add_argument("--config", help="play it on this config's machine (a TOML file or the "
                        "name of a shipped config) instead of the one it records")
    parser.add_argument("--fps", type=_int_at_least(1, MAX_FPS), default=15,
                        help=f"frames per second (a whole number, at most {MAX_FPS})")
    parser.add_argument("--speed", type=number_argument(), default=1.0,
                        help="playback speed: seconds of motion per second of video")
    parser.add_argument("--quiet", action="store_true", help="no progress")


def _note(text: str) -> None:
    print(f"hexaplan: note: {text}", file=sys.stderr)


def _writer(suffix: str, fps: int):
    """The movie writer of a file type; an MP4 without ffmpeg is a :class:`UserError`."""
    from ..errors import UserError

    if suffix == ".gif":
        if fps > GIF_MAX_FPS:
            raise UserError(f"a GIF plays at most {GIF_MAX_FPS} frames a second (its frame times "
                            f"are whole hundredths of a second, and viewers slow 10 ms frames "
                            f"down), got --fps {fps}: give --fps {GIF_MAX_FPS} or less, or an .mp4")
        return _palette_gif_writer()(fps=fps)
    from matplotlib.animation import FFMpegWriter

    if not FFMpegWriter.isAvailable():
        raise UserError("an .mp4 needs ffmpeg, which is not installed: install it (apt-get "
                        "install ffmpeg) or write a .gif")

    class OwnSessionFFMpegWriter(FFMpegWriter):
        """ffmpeg in a session of its own: a terminal's Ctrl-C reaches the whole foreground
        process group, and an ffmpeg that took it too ended with status 255 while the frames
        were still coming, which matplotlib raised over the interruption (a traceback and
        status 1). This process stops it instead (:func:`_write_via_ffmpeg`)."""

        def _run(self):
            import subprocess

            self._proc = subprocess.Popen(self._args(), stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                          start_new_session=True)

    return OwnSessionFFMpegWriter(fps=fps, codec="h264", bitrate=-1,
                                  extra_args=["-pix_fmt", "yuv420p", "-movflags", "+faststart"])


def _palette_gif_writer():
    """A matplotlib movie writer that keeps each frame as a palette image and writes an
    animated GIF with Pillow when it finishes (``AbstractMovieWriter`` is matplotlib's
    extension point for writers; its ``PillowWriter`` keeps full RGBA frames)."""
    from matplotlib.animation import AbstractMovieWriter

    class PaletteGifWriter(AbstractMovieWriter):
        def setup(self, fig, outfile, dpi=None):
            super().setup(fig, outfile, dpi=dpi)
            self.frames = []

        def grab_frame(self, **savefig_kwargs):
            import numpy as np
            from PIL import Image

            self.fig.canvas.draw()
            rgb = np.asarray(self.fig.canvas.buffer_rgba())[..., :3]
            self.frames.append(Image.fromarray(rgb).quantize(
                colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))

        def finish(self):
            import io

            from ..io import atomic_write

            buf = io.BytesIO()
            self.frames[0].save(buf, format="GIF", save_all=True, append_images=self.frames[1:],
                                duration=gif_delays(len(self.frames), self.fps), loop=0,
                                disposal=1)
            atomic_write(self.outfile, buf.getvalue())

    return PaletteGifWriter


def gif_delays(n: int, fps: float) -> list[int]:
    """The delays (ms) of ``n`` GIF frames at ``fps``: a GIF stores whole hundredths of a
    second, so 15 fps is 60 and 70 ms in turn (frame ``k`` shows from ``round(100 k / fps)``
    cs), which keeps every frame within 5 ms of its instant; one delay for all (60 ms) played
    the motion 1.1 times too fast."""
    at = [round(100 * k / fps) for k in range(n + 1)]
    return [10 * (b - a) for a, b in zip(at, at[1:])]


def render(config, problem, spline, out: Path, fps: int = 15, speed: float = 1.0,
           title: str = "", progress=None) -> int:
    """Render the machine playing ``spline`` into ``out`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    config : hexaplan.config.Config
    problem : hexaplan.problem.Problem
    spline : hexaplan.trajectory.Spline
        A batch of one.
    out : Path
    fps : int
    speed : float
        Seconds of motion per second of video.
    title : str
        The video's title line.
    progress : callable or None
        Called with ``(frame, frames)`` after each frame.

    Returns
    -------
    int
        Frames written.
    """
    import matplotlib

    from ..errors import UserError
    from .motion import frame_times, machine_frames, up_axis
    from .style import rc

    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise UserError(f"{out}: --out must end in .gif or .mp4")
    duration = float(spline.duration[0])
    count = duration / speed * fps
    if not math.isfinite(count) or count > MAX_FRAMES:
        raise UserError(f"{out}: {duration:g} s at --speed {speed:g} and --fps {fps} would need "
                        f"{count:.3g} frames; at most {MAX_FRAMES} are allowed (raise --speed)")
    writer = _writer(suffix, fps)
    from ..io import ensure_writable

    ensure_writable(out)            # the other commands' message: "x is a file, not a folder"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot write: {exc.strerror or exc}") from None
    frames = machine_frames(problem, spline, frame_times(duration, fps, speed))
    with matplotlib.rc_context(rc() | {"axes.grid": False}):
        fig, update = _scene(frames, title, config.mechanism.name, speed,
                             up_axis(config.mechanism.gravity, frames.base, frames.origin[0]))
        if suffix == ".gif":                 # its writer writes the file whole as it finishes
            _record(writer, fig, update, len(frames.t), out, progress)
        else:
            _write_via_ffmpeg(writer, fig, update, len(frames.t), out, progress)
    return len(frames.t)


def _record(writer, fig, update, n: int, path: Path, progress) -> None:
    """The ``n`` frames of ``fig`` (``update(k)`` draws frame ``k``) into ``path`` through
    ``writer``. Not ``writer.saving()``: it finishes (writes a GIF, waits on ffmpeg and raises
    its status) however the frames ended; an interrupted video is abandoned instead, its
    ffmpeg stopped."""
    import matplotlib

    with matplotlib.rc_context({"savefig.bbox": None}):      # every frame the same size
        writer.setup(fig, str(path), DPI)
        try:
            for k in range(n):
                update(k)
                writer.grab_frame()
                if progress:
                    progress(k + 1, n)
        except BaseException:
            proc = getattr(writer, "_proc", None)            # ffmpeg's (none for a GIF)
            if proc is not None:
                proc.kill()
                proc.communicate()
            raise
        writer.finish()


def _write_via_ffmpeg(writer, fig, update, n: int, out: Path, progress) -> None:
    """ffmpeg writes into a private folder; the finished file is then moved into place
    atomically (a reader never sees half a video)."""
    import tempfile

    from ..io import atomic_write

    with tempfile.TemporaryDirectory(prefix=".hexaplan-animate-") as tmp:
        part = Path(tmp) / f"video{out.suffix.lower()}"
        _record(writer, fig, update, n, part, progress)
        data = part.read_bytes()
        if not _complete_mp4(data):
            # ffmpeg ends with status 0 when it cannot write the index at the end (a full
            # disk: 'Error writing trailer'), leaving a video no player opens (a trial)
            from ..errors import UserError

            raise UserError(f"{out}: ffmpeg could not finish the video (the file it wrote in "
                            f"the temporary folder {Path(tmp).parent} is incomplete: a full "
                            "disk?); nothing was written")
        atomic_write(out, data)


def _complete_mp4(data: bytes) -> bool:
    """Whether ``data`` is a whole MP4 file: top-level boxes (ISO/IEC 14496-12: a 32-bit size,
    64-bit when it is 1, to the end when it is 0, then a four-letter type) that end exactly at
    its end, an index (``moov``) and media data (``mdat``) among them."""
    i, kinds = 0, set()
    while i + 8 <= len(data):
        size, kind = int.from_bytes(data[i:i + 4], "big"), data[i + 4:i + 8]
        if size == 1:
            size = int.from_bytes(data[i + 8:i + 16], "big")
        elif size == 0:
            size = len(data) - i
        if size < 8 or i + size > len(data):
            return False
        kinds.add(kind)
        i += size
    return i == len(data) and {b"moov", b"mdat"} <= kinds


def _scene(frames, title: str, machine: str, speed: float, up: tuple[int, int] = (1, 1)):
    """The figure and a function that moves it to frame ``k``.

    ``up`` is the {S} axis drawn vertical and its sign (:func:`~.motion.up_axis`: against
    gravity). The plot's x, y and z are right, minus out and up of :func:`~.motion.view_basis`,
    each shown as the {S} coordinate it lies along, its axis reversed where that coordinate
    grows the other way: for the paper's machine (gravity along -y) they are x, z reversed,
    and y.
    """
    import numpy as np
    from matplotlib.cm import ScalarMappable
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from .motion import view_basis
    from .style import UTIL_STOPS, new_figure, utilisation_cmap

    cmap, norm = utilisation_cmap()
    right, vertical, out = view_basis(up)
    plot = (right, -out, vertical)                          # the plot's x, y, z in {S}
    a, b, u = (int(np.argmax(np.abs(v))) for v in plot)
    flip, s = (float(plot[k][i]) for k, i in ((1, b), (2, u)))
    idx = [a, b, u]
    P = lambda v: np.asarray(v)[..., idx]                 # noqa: E731 - {S} -> plot axes
    fig = new_figure(SIZE_IN)
    ax = fig.add_axes((0.03, 0.12, 0.77, 0.76), projection="3d")   # the clock goes below
    pts = np.concatenate([frames.base, frames.top.reshape(-1, 3), frames.trace])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = (lo + hi) / 2, 0.52 * max(hi[a] - lo[a], hi[b] - lo[b], 1e-9)
    pad = 0.04 * (hi[u] - lo[u]) + 1e-9
    ax.set_xlim(mid[a] - half, mid[a] + half)
    ax.set_ylim(*((mid[b] - half, mid[b] + half)[::1 if flip > 0 else -1]))
    ax.set_zlim(*((lo[u] - pad, hi[u] + pad)[::1 if s > 0 else -1]))
    ax.set_box_aspect((2 * half, 2 * half, hi[u] - lo[u] + 2 * pad), zoom=1.2)  # one scale
    names = "xyz"
    ax.set_xlabel(f"{names[a]} (mm)", labelpad=6)
    ax.set_ylabel(f"{names[b]} (mm)", labelpad=6)
    ax.set_zlabel(f"{names[u]} (mm), up" if s > 0 else f"{names[u]} (mm), -{names[u]} up",
                  labelpad=6)
    ax.tick_params(labelsize=8)
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.view_init(elev=18, azim=-58)
    ring = _ring(frames.base), _ring(frames.top[0])
    ax.add_collection3d(Poly3DCollection([P(frames.base[ring[0]])], facecolors=(0.47, 0.51, 0.57, 0.22),
                                         edgecolors="#7b8594", linewidths=1.2))
    ax.plot(*P(frames.trace).T, color="#9aa3ad", lw=1.0, ls=(0, (4, 3)))
    platform = Poly3DCollection([P(frames.top[0][ring[1]])], facecolors=(0.27, 0.43, 0.63, 0.30),
                                edgecolors="#3d5f86", linewidths=1.4)
    ax.add_collection3d(platform)
    legs = [ax.plot([], [], [], lw=5, solid_capstyle="round")[0] for _ in range(6)]
    labels = [ax.text(0, 0, 0, str(i + 1), fontsize=9, fontweight="bold", ha="center") for i in range(6)]
    origin = ax.plot([], [], [], "o", color="#3d5f86", ms=4)[0]
    fig.suptitle(title, fontsize=11, fontweight="bold", y=0.975, va="top")
    fig.text(0.5, 0.925, machine, ha="center", va="top", fontsize=9, color="#444444", gid="subtitle")
    clock = fig.text(0.02, 0.045, "", fontsize=10, family="monospace")
    worst = fig.text(0.02, 0.015, "", fontsize=9, color="#333333")
    bar = fig.add_axes((0.895, 0.2, 0.022, 0.6))
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=bar,
                 ticks=[u for u, _ in UTIL_STOPS if u in (0.0, 0.5, 0.8, 1.0, 1.25)])
    bar.set_yticklabels([f"{100 * u:.0f} %" for u, _ in UTIL_STOPS if u in (0.0, 0.5, 0.8, 1.0, 1.25)])
    bar.set_title("leg\nutilisation", fontsize=8.5)
    from .style import fit_header

    fit_header(fig)
    from ..text import decimals, percent

    # the clock keeps 4 significant digits of the duration (a 5 ms move shows its milliseconds)
    places = decimals(frames.t[-1], 3, 4)
    end = f"{frames.t[-1]:.{places}f}"

    def update(k: int) -> None:
        top = frames.top[k]
        for i, line in enumerate(legs):
            seg = P(np.stack([frames.base[i], top[i]]))
            line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
            line.set_color(cmap(norm(frames.util[k, i])))
            tip = P(frames.base[i] + 0.58 * (top[i] - frames.base[i]))
            labels[i].set_position_3d(tip)
        platform.set_verts([P(top[ring[1]])])
        o = P(frames.origin[k])
        origin.set_data_3d([o[0]], [o[1]], [o[2]])
        i = int(np.argmax(frames.util[k]))
        clock.set_text(f"t = {frames.t[k]:{len(end)}.{places}f} s of {end} s   ({speed:g}× speed)")
        worst.set_text(f"worst: leg {i + 1}, {str(frames.by[k, i]).replace('_', ' ')} "
                       f"{percent(frames.util[k, i])} of its limit")

    return fig, update


def _ring(points):
    """Order of points around their centroid, in the plane across their smallest spread."""
    import numpy as np

    p = np.asarray(points, dtype=float)
    c = p.mean(axis=0)
    normal = int(np.argmin(np.ptp(p, axis=0)))
    u, v = [(1, 2), (2, 0), (0, 1)][normal]
    return np.argsort(np.arctan2(p[:, v] - c[v], p[:, u] - c[u]))


SHORT_VIDEO = 2.0
"""A video shorter than this (s) is noted, with the ``--speed`` that plays it about this
long."""


def slower_speed(duration: float) -> float:
    """The ``--speed`` that plays a motion of ``duration`` s over about :data:`SHORT_VIDEO`
    seconds, rounded down to one significant figure (so never the speed of a video shorter
    than that)."""
    target = duration / SHORT_VIDEO
    step = 10.0 ** math.floor(math.log10(target))
    return float(f"{math.floor(target / step + 1e-9) * step:.1g}")


def run(args) -> int:
    """Render the video; returns the exit status (0)."""
    import time

    from ..cli import _default_note
    from ..errors import UserError
    from ..solutions import open_solution
    from ..text import sig
    from .histories import objectives_text
    from .records import solution_label

    out = Path(args.out)
    if out.suffix.lower() not in FORMATS:
        raise UserError(f"{out}: --out must end in .gif or .mp4")
    if out.is_dir():
        raise UserError(f"{out}: --out must be a file, and this is a folder")
    _writer(out.suffix.lower(), args.fps)      # refuse before any work (no ffmpeg, a GIF's fps)
    opened = open_solution(args.solution, args.config, note=_note)
    title = solution_label(Path(args.solution).stem, opened.file.data)[0]
    obj = opened.file.data.get("objectives")
    if isinstance(obj, dict) and not opened.differs:       # its numbers hold on its own machine
        try:
            title += ": " + objectives_text([float(obj[k]) for k in
                                             ("time_s", "energy_J", "max_jerk_mm_s3")],
                                            jerk_limit=float(opened.config.limits.jerk))
        except (KeyError, TypeError, ValueError):
            pass
    frames = float(opened.spline.duration[0]) / args.speed * args.fps
    if out.suffix.lower() == ".gif" and 600 < frames <= MAX_FRAMES:
        _note(f"a GIF of {frames:.0f} frames keeps them all in memory (about 0.5 MB each) and "
              "makes a large file; an .mp4 streams, or raise --speed")
    elif float(opened.spline.duration[0]) / args.speed < SHORT_VIDEO:
        from .motion import frame_times

        duration = float(opened.spline.duration[0])
        slower = slower_speed(duration)
        _note(f"the motion lasts {duration:.3g} s: "
              f"{len(frame_times(duration, args.fps, args.speed))} frames, "
              f"{duration / args.speed:.2g} s of video at --speed {args.speed:g}; "
              f"--speed {slower:g} plays it in {duration / slower:.2g} s")
    start = time.perf_counter()
    from ..progress import RunProgress

    with RunProgress(enabled=not args.quiet) as bar:
        n = render(opened.config, opened.problem, opened.spline, out, args.fps, args.speed, title,
                   progress=lambda done, total: bar({"stage": "render", "done": done,
                                                     "total": total}))
    print(f"{n} frames at {args.fps} fps ({sig(float(opened.spline.duration[0]), 5)} s of motion "
          f"at {args.speed:g}× speed) -> {out} in {time.perf_counter() - start:.1f} s")
    _default_note(opened)
    return 0
