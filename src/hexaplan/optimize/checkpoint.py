"""Checkpoints of a running search: data only, written atomically, verified before use.

A checkpoint file is one line of JSON (the header) followed by a NumPy ``.npz`` archive (the
payload). The header names the format, the algorithm, a digest of the resolved config and
seed, the generation, and the SHA-256 of the payload. The payload holds arrays (the search
state) and one JSON document (the history, the random generator's state, counters); it is
read with ``numpy.load(..., allow_pickle=False)`` and ``json.loads``, neither of which can
execute anything, so a checkpoint from someone else cannot run code on ``--resume``.

:func:`load` refuses, with a message that says why, a file that is not a hexaplan checkpoint,
one in an older format (format 1 was a pickle, which could run code), one whose payload does
not match its digest (damaged), and one written by a different run (another config, seed,
algorithm or population).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError, option
from ..io import atomic_write

__all__ = ["save", "load", "require", "MAGIC", "FILENAME", "VERSION", "pack", "unpack"]

MAGIC = "hexaplan-checkpoint"
VERSION = 2
FILENAME = "checkpoint.bin"
_META = "meta.json"
_HEADER_LIMIT = 1_000_000
"""Longest header line read (characters): a longer first line is not a checkpoint's."""
_SETTINGS_LIMIT = _HEADER_LIMIT // 2
"""Longest config record kept in a header, so that the header always stays readable."""


def pack(payload: dict) -> bytes:
    """``{"state": {...}, "history": [...]}`` -> npz bytes: arrays of ``state`` as entries,
    everything else as one JSON document."""
    arrays, meta = {}, {}
    for key, value in payload["state"].items():
        if isinstance(value, np.ndarray):
            arrays[f"state.{key}"] = value
        else:
            meta[key] = value
    doc = json.dumps({"state": meta, "history": payload["history"]}, allow_nan=True).encode()
    buf = io.BytesIO()
    np.savez(buf, **arrays, **{_META: np.frombuffer(doc, dtype=np.uint8)})
    return buf.getvalue()


def unpack(body: bytes) -> dict:
    """Inverse of :func:`pack`; never unpickles."""
    with np.load(io.BytesIO(body), allow_pickle=False) as npz:
        doc = json.loads(bytes(npz[_META]).decode("utf-8"))
        state = dict(doc["state"])
        for name in npz.files:
            if name.startswith("state."):
                state[name[len("state."):]] = npz[name]
    return {"state": state, "history": doc["history"]}


def save(path: str | Path, identity: dict, generation: int, payload: dict,
         settings: dict | None = None) -> Path:
    """Write a checkpoint: ``identity`` must match on load; ``payload`` is the search state
    (``{"state": dict of arrays and JSON values, "history": list of records}``); ``settings``
    (the config's values by dotted key, JSON data) lets a refusal name the keys that differ."""
    body = pack(payload)
    header = {"magic": MAGIC, "version": VERSION, "generation": int(generation),
              "identity": identity, "payload_sha256": hashlib.sha256(body).hexdigest(),
              "payload": "npz"}
    if settings is not None and len(json.dumps(settings)) < _SETTINGS_LIMIT:
        header["settings"] = settings                 # else a refusal just says "config differs"
    return atomic_write(path, json.dumps(header, sort_keys=True).encode() + b"\n" + body)


def _missing(path: Path) -> str:
    return f"{path}: no checkpoint to resume from (run without {option('--resume', 'resume=True')})"


def require(path: str | Path) -> None:
    """Refuse to resume from ``path`` when there is nothing there, as :func:`load` would, but
    before any work or output (the command printed its header first)."""
    if not Path(path).exists():
        raise UserError(_missing(Path(path)))


def load(path: str | Path, identity: dict, settings: dict | None = None) -> dict:
    """Read and verify a checkpoint; raises :class:`UserError` naming what is wrong (with
    ``settings`` as given to :func:`save`, the config keys that differ)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise UserError(_missing(path)) from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, not a checkpoint") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read checkpoint: {exc.strerror}") from None
    line, sep, body = raw.partition(b"\n")
    try:
        header = json.loads(line.decode("utf-8")) if len(line) < _HEADER_LIMIT else None
        ok = sep and isinstance(header, dict) and header.get("magic") == MAGIC
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        ok = False
    if not ok:
        raise UserError(f"{path}: not a hexaplan checkpoint")
    if header.get("version") == 1:
        raise UserError(f"{path}: checkpoint format 1 (a pickle, which could run code) is no "
                        f"longer read; run again without {option('--resume', 'resume=True')}")
    if header.get("version") != VERSION:
        raise UserError(f"{path}: checkpoint format {header.get('version')} is not supported "
                        f"(expected {VERSION})")
    if hashlib.sha256(body).hexdigest() != header.get("payload_sha256"):
        raise UserError(f"{path}: checkpoint is damaged (its contents do not match its digest)")
    theirs = header.get("identity")
    if not isinstance(theirs, dict) or not isinstance(header.get("generation"), int):
        raise UserError(f"{path}: checkpoint header is malformed (no run identity)")
    diff = sorted(k for k in set(identity) | set(theirs) if identity.get(k) != theirs.get(k))
    if diff:
        named = "; ".join(_named(k, identity, theirs, settings, header.get("settings"))
                          for k in diff)
        raise UserError(f"{path}: checkpoint belongs to a different run ({named}); use "
                        f"another {option('--out', 'out=')} folder or run without "
                        f"{option('--resume', 'resume=True')}")
    try:
        payload = unpack(body)
    except (ValueError, KeyError, OSError, zipfile.BadZipFile, UnicodeDecodeError,
            json.JSONDecodeError, RecursionError, EOFError) as exc:
        raise UserError(f"{path}: checkpoint payload cannot be read: {type(exc).__name__}") from None
    if (not isinstance(payload, dict) or not isinstance(payload.get("state"), dict)
            or not isinstance(payload.get("history"), list)):
        raise UserError(f"{path}: checkpoint payload is not a hexaplan search state")
    if payload["state"].get("generation", header["generation"]) != header["generation"]:
        # the header is outside the payload's digest: the two must tell the same generation
        raise UserError(f"{path}: checkpoint is damaged (its header says generation "
                        f"{header['generation']}, its contents {payload['state'].get('generation')})")
    return payload


def flat_settings(data: dict, prefix: str = "") -> dict:
    """A nested dict of JSON data as ``{"section.key": value}`` (lists are values)."""
    out = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flat_settings(value, name + "."))
        else:
            out[name] = value
    return out


def _named(key: str, ours: dict, theirs: dict, settings: dict | None, stored) -> str:
    """One differing identity entry in words, with the checkpoint's value and this run's; for
    the config, the keys that differ (when both sides recorded them)."""
    if key != "config":
        return _change(key, theirs.get(key), ours.get(key))
    if not isinstance(settings, dict) or not isinstance(stored, dict) or not stored:
        return "config differs"
    keys = sorted(k for k in set(settings) | set(stored) if settings.get(k) != stored.get(k))
    if not keys:
        return "config differs"
    shown = "; ".join(_change(k, stored.get(k), settings.get(k)) for k in keys[:3])
    return shown + (f"; and {len(keys) - 3} more config keys" if len(keys) > 3 else "")


def _change(key: str, was, now) -> str:
    return f"{key}: {_short(was)} in the checkpoint, {_short(now)} now"


def _short(value) -> str:
    text = "unset" if value is None else json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The random generator's state as JSON data."""
    return rng.bit_generator.state


def set_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state
