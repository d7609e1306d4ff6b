"""``hexaplan simulate``: run a solution on a MuJoCo model of its machine.

``hexaplan simulate SOLUTION.json [--config FILE] [--controller feedforward-pd|pd]
[--mass-error F] [--force-noise N] [--rate HZ] [--bandwidth HZ] [--hold S] [--settle S]
[--out DIR]
[--model-out FILE] [--model-only] [--seed N] [--quiet]``

Writes ``DIR/simulation.csv``, ``DIR/simulation.json`` and ``DIR/tracking.png`` (default
``DIR``: ``<solution stem>.sim/`` next to the solution) and, with ``--model-out``, the MJCF of
the simulated machine. A sequence solution (``select`` of a sequence's run) is simulated stage
by stage, each stage's three files in ``DIR/NN-name/``. Nothing heavy is imported until
:func:`run` (the parser is built at every start of ``hexaplan``); without MuJoCo, ``simulate``
says so in one line (exit 2).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from ..cli import (_default_note, _int_at_least, _no_config_for_a_sequence, _path,
                   number_argument)

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser, config_help: str) -> None:
    """The options of ``hexaplan simulate`` (``config_help``: the CLI's text for a config
    option, unused: here ``--config`` replaces the solution's own config)."""
    parser.add_argument("solution", help="solution JSON")
    parser.add_argument("--config", help="simulate it on the machine of this config (a TOML "
                        "file or a shipped name) instead of the config it records")
    parser.add_argument("--controller", choices=("feedforward-pd", "pd"),
                        default="feedforward-pd",
                        help="computed-torque feed-forward plus joint-space PD, or PD alone")
    parser.add_argument("--mass-error", type=number_argument("fraction"), default=0.0,
                        help="the simulated payload (platform, without one) is this fraction "
                        "heavier than planned (0.1: 10%% heavier)")
    parser.add_argument("--force-noise", type=number_argument("nonnegative"), default=0.0,
                        help="standard deviation of Gaussian noise on every force command (N)")
    parser.add_argument("--rate", type=number_argument("positive"), default=1000.0,
                        help="controller rate (Hz), at most 2000 (the 0.5 ms time step)")
    parser.add_argument("--bandwidth", type=number_argument("positive"), default=None,
                        help="PD bandwidth (Hz; default min(20, rate/50))")
    parser.add_argument("--hold", type=number_argument("nonnegative"), default=0.0,
                        help="seconds simulated after the motion, holding the goal")
    parser.add_argument("--settle", type=number_argument("nonnegative"), default=0.2,
                        help="seconds the machine holds the start pose under the controller "
                        "before the motion starts")
    parser.add_argument("--out", type=_path, help="output folder (default: <solution>.sim/ "
                        "next to the solution)")
    parser.add_argument("--model-out", type=_path, help="also write the MuJoCo model (MJCF)")
    parser.add_argument("--model-only", action="store_true",
                        help="write the model (--model-out) and do not simulate")
    parser.add_argument("--seed", type=_int_at_least(0, 2**63 - 1), default=0,
                        help="seed of the force noise")
    parser.add_argument("--quiet", action="store_true", help="no progress")


def _note(text: str) -> None:
    print(f"hexaplan: note: {text}", file=sys.stderr)


def _options(args) -> dict:
    """The simulation's options from the command line (:func:`hexaplan.sim.run.simulate`)."""
    return dict(controller=args.controller, mass_error=args.mass_error,
                force_noise=args.force_noise, rate=args.rate, seed=args.seed,
                bandwidth=args.bandwidth, hold=args.hold, settle=args.settle)


def run(args) -> int:
    """Run ``hexaplan simulate``; returns the exit status (bad input raises UserError)."""
    from ..errors import UserError
    from .model import require_mujoco

    require_mujoco()
    from ..io import atomic_write, ensure_writable
    from ..progress import RunProgress
    from ..solutions import open_solution
    from .model import build_model
    from .output import write_simulation
    from .run import is_sequence_solution, quiet_simulation, simulate

    if args.model_only and not args.model_out:
        raise UserError("simulate: --model-only needs --model-out FILE")
    if args.model_out:
        from ..rundir import refuse_overwrite

        refuse_overwrite(args.model_out, args.solution, args.config,
                         elsewhere="give another --model-out")
    out = Path(args.out) if args.out else Path(args.solution).with_suffix(".sim")
    if is_sequence_solution(args.solution):
        return _simulate_sequence(args, out)
    opened = open_solution(args.solution, args.config, note=_note)
    if args.model_only:
        machine = build_model(opened.config, mass_error=args.mass_error)
        atomic_write(args.model_out, machine.xml)
        print(f"wrote the MuJoCo model of {opened.config.mechanism.name} -> {args.model_out}")
        _default_note(opened)
        return 0
    for target in [out / "simulation.csv"] + ([Path(args.model_out)] if args.model_out else []):
        ensure_writable(target)                 # before the simulation, not after it
    with RunProgress(enabled=not args.quiet) as bar:
        with quiet_simulation():                 # its warnings are printed below
            result = simulate(opened, **_options(args),
                              progress=lambda done, total: bar({"stage": "simulate",
                                                                "done": done, "total": total}))
    extra = {"model_xml": str(args.model_out)} if args.model_out else {}
    if args.model_out:
        atomic_write(args.model_out, result.machine.xml)
    replaced = _clear_simulations(out, own=False)   # a sequence's stages simulated here
    earlier = ((out / "simulation.json").is_file()   # this solution's, with other options?
               and _described(out / "simulation.json"))
    write_simulation(result, out, extra)
    try:
        if replaced:
            _note(f"replaced the earlier simulations in {out}/ ({', '.join(replaced)})")
        if earlier:
            _note(f"replaced the earlier simulation in {out}/ ({earlier}); give --out to keep "
                  "both")
        _print_result(result, args)
        _warn_if_outside_limits(opened.problem, opened.spline, opened.file.where,
                                opened.judged_on)
        print(f"wrote {out}/simulation.csv, simulation.json, tracking.png"
              + (f"; model {args.model_out}" if args.model_out else ""))
        _default_note(opened)
    except KeyboardInterrupt:
        print(f"hexaplan: interrupted after the simulation was written: {out}/ is complete "
              "(simulation.csv, simulation.json, tracking.png)", file=sys.stderr)
        return 130
    return 0


def _simulate_sequence(args, out: Path) -> int:
    """A sequence solution, stage by stage: each stage's motion (from rest at its start to
    rest at its way-pose, as the sequence runs it; the dwells are rests in between) on the
    model of the sequence's machine under the stage's own limits, written to
    ``out/NN-name/``."""
    from ..config import stage_configs
    from ..io import atomic_write, ensure_writable, new_files_removed_on_failure, read_json
    from ..optimize.sequence import stage_folder
    from ..progress import RunProgress, sequence_stage
    from ..sequences import open_sequence
    from .model import build_model
    from .output import simulation_files, write_simulation_files
    from .run import quiet_simulation, simulate_sequence

    _no_config_for_a_sequence(args)
    seq = open_sequence(args.solution, read_json(args.solution, "no such solution file"))
    stems = [Path(stage_folder(k, name)).name for k, name in enumerate(seq.names)]
    # a stage's limits (its force) are part of its model: one model file per stage
    models = ([Path(args.model_out).with_name(f"{Path(args.model_out).stem}-{stem}"
                                              f"{Path(args.model_out).suffix}") for stem in stems]
              if args.model_out else [])
    if args.model_only:
        for model, cfg in zip(models, stage_configs(seq.config)):
            atomic_write(model, build_model(cfg, mass_error=args.mass_error).xml)
        print(f"wrote the MuJoCo model of {seq.config.mechanism.name} for each stage -> "
              + ", ".join(str(m) for m in models))
        return 0
    folders = [out / stem for stem in stems]
    for target in [f / "simulation.csv" for f in folders] + models:
        ensure_writable(target)
    n = len(seq.names)
    with RunProgress(enabled=not args.quiet) as bar:
        def step(k, done, total):
            bar({"stage": "simulate", "done": done, "total": total}
                | sequence_stage(k, seq.names[k], n))
        with quiet_simulation():                 # its warnings are printed below
            results = simulate_sequence(seq, progress=step, **_options(args))
    # every stage's files made before the earlier simulation's go: an interrupt while a
    # stage's figure was drawn had left the folder empty
    files = [simulation_files(result, {"model_xml": str(models[k])} if models else {})
             for k, result in enumerate(results)]
    replaced = _clear_simulations(out)
    with new_files_removed_on_failure(out):            # every stage's files, or none
        for folder, made in zip(folders, files):
            write_simulation_files(folder, made)
        for model, result in zip(models, results):
            atomic_write(model, result.machine.xml)
    if replaced:
        _note(f"replaced the earlier simulations in {out}/ ({', '.join(replaced)})")
    for k, (name, result, problem, spline) in enumerate(zip(seq.names, results, seq.problems,
                                                            seq.splines)):
        print(f"stage {k + 1} of {n} ({name}):")
        _print_result(result, args, indent="  ")
        _warn_if_outside_limits(problem, spline, f"stage {k + 1} ({name})", "its stage")
    print(f"wrote {out}/: " + ", ".join(f"{f.name}/" for f in folders)
          + " (each simulation.csv, simulation.json, tracking.png)"
          + (f"; models {', '.join(str(m) for m in models)}" if models else ""))
    return 0


def _described(path: Path) -> str:
    """An earlier ``simulation.json`` in a few words: its controller and mass error."""
    import json

    from ..text import printable

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        data = None
    if not isinstance(data, dict) or not isinstance(data.get("controller"), str):
        return "of another run"
    mass = data.get("mass_error")
    return (f"controller {printable(data['controller'])}"
            + (f", mass error {mass:+.0%}" if isinstance(mass, (int, float)) and mass else ""))


def _clear_simulations(out: Path, own: bool = True) -> list[str]:
    """Remove an earlier simulation's files from ``out`` (with ``own``: a single move's, which
    a new one replaces anyway) and its sub-folders (a sequence's stage folders), so that a new
    simulation is never beside an older one's stages (a trial found a new stage 1 beside an
    old stage 2, old stage folders of another sequence, and a single move's simulation beside
    a sequence's); returns what held one. Only the simulation's own files go; other files
    stay."""
    from .output import FILES

    cleared = []
    subfolders = sorted(p for p in out.iterdir() if p.is_dir()) if out.is_dir() else []
    for folder in ([out] if own else []) + subfolders:
        if not (folder / "simulation.json").is_file():
            continue
        for name in FILES:
            (folder / name).unlink(missing_ok=True)
        if folder != out:
            with contextlib.suppress(OSError):
                folder.rmdir()
        cleared.append(f"{folder.name}/" if folder != out else "its own files")
    return cleared


def _print_result(result, args, indent: str = "") -> None:
    """What one simulation found: its errors, peak force and energy, then its notes and
    warnings (on stderr)."""
    from ..text import sig
    from .run import simulation_warnings

    s = result.summary()
    ratio = s["feedback_ratio"]
    print(f"{indent}simulated {s['simulated_s']:.3f} s in {s['wall_s']:.2f} s wall "
          f"({args.controller}"
          + (f", mass error {args.mass_error:+g}" if args.mass_error else "")
          + (f", force noise {args.force_noise:g} N" if args.force_noise else "") + ")")
    print(f"{indent}max error: position {s['max_position_error_mm']:.3g} mm, angle "
          f"{s['max_angle_error_deg']:.3g} deg, leg {s['max_leg_error_mm']:.3g} mm; feedback "
          f"ratio {ratio if ratio is not None else float('nan'):.3g}; peak force "
          f"{s['peak_force_N']:.4g} N of {s['force_limit_N']:g}; energy {s['energy_J']:.5g} J "
          f"(plan {s['plan_energy_J']:.5g} J); loop gap {s['max_loop_gap_mm']:.2g} mm")
    floor = model_floor_words(s)
    if floor:
        print(f"{indent}note: {floor}")
    gains = result.gains
    lowered = lowered_bandwidth_words(result) if args.bandwidth is None else None
    if lowered:
        print(f"{indent}note: {lowered}")
    if gains.raised_for_load:
        print(f"{indent}note: PD stiffness raised to {sig(gains.kp / 1e3, 3)} N/mm (from "
              f"{sig(gains.bandwidth_kp / 1e3, 3)}): the load's static forces soften the "
              f"machine by up to "
              f"{sig(gains.load_stiffness / 1e3, 3)} N/mm along the motion")
    for warning in simulation_warnings(result, bandwidth_given=args.bandwidth is not None):
        print(f"hexaplan: warning: {warning}", file=sys.stderr)


MODEL_FLOOR = 3.0
"""A platform position error within this many times the model's loop gap is noted as the
model's (the closed chains' joints are soft constraints that open by about the gap)."""


def model_floor_words(summary: dict) -> str | None:
    """A note when the simulated platform's position error is no larger than
    :data:`MODEL_FLOOR` times the model's loop gap (its closed chains opening at the joints):
    at that scale the error is the model's, and the leg errors measure the tracking (a
    micrometre move's "max position error" was the model's 30 nm gap); else None."""
    gap, error = summary.get("max_loop_gap_mm"), summary["max_position_error_mm"]
    if not gap or not error > 0 or error > MODEL_FLOOR * gap:
        return None
    return (f"the platform's position error ({error:.3g} mm) is within {MODEL_FLOOR:g} times "
            f"the model's loop gap ({gap:.2g} mm, how far its closed chains open at the "
            "joints): at that size it is the model's, not the tracking's; the leg errors "
            f"({summary['max_leg_error_mm']:.3g} mm) measure the tracking")


def lowered_bandwidth_words(result) -> str | None:
    """Why the PD bandwidth of a simulation is below the default for its rate, or None when it
    is not (the default bandwidth is lowered for a stable loop on a light joint-space mode)."""
    from .controller import default_bandwidth

    gains, usual = result.gains, default_bandwidth(result.rate)
    if gains.bandwidth >= usual * (1 - 1e-9):
        return None
    return (f"PD bandwidth lowered to {gains.bandwidth:.3g} Hz (from {usual:g}): the machine's "
            f"lightest joint-space mode along the motion ({gains.lightest_mass:.3g} kg, against "
            f"m_eff {gains.effective_mass:.3g} kg) needs it for a stable loop at "
            f"{result.rate:g} Hz")


def _warn_if_outside_limits(problem, spline, what: str, limits: str) -> None:
    """Say so when the motion ``what`` fails its certificate on the limits it is simulated on
    (``limits`` names them: an edited file, or one judged on another config): the simulation
    then runs a motion the real machine must not be asked for, and its tracking says nothing
    about its safety."""
    from ..certify import certify_spline

    cert = certify_spline(problem, spline, what=what)
    if cert.passed:
        return
    peaks = cert.evaluation.utilisation[0]
    if float(peaks.max()) > 1.0:                 # a sample itself is past a limit
        name, peak = cert.evaluation.worst()[0]
        words = f"{name} reaches {peak:.4f} of its limit (at a sample)"
    else:                                        # only the certified bound between samples
        name, bound = cert.worst()
        words = f"between samples {name} may reach {bound:.4f} of its limit (certified bound)"
    # as export's refusal says it: plot's "reaches 22.356" and this "reaches 22.509 (certified)"
    # read as two values of one peak, where the second is a bound on it
    print(f"hexaplan: warning: {what} is not within the limits of {limits}: {words}; the "
          "simulation runs it anyway, but the machine must not", file=sys.stderr)
