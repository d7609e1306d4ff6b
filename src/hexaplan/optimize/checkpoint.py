"""Checkpoints of a running search: written atomically, verified before they are loaded.

A checkpoint file is one line of JSON (the header) followed by a pickled payload. The header
names the format, the algorithm, a digest of the resolved config and seed, the generation,
and the SHA-256 of the payload. :func:`load` refuses, with a message that says why, a file
that is not a hexaplan checkpoint, one whose payload does not match its digest (damaged), and
one written by a different run (another config, seed, algorithm or population); only then is
the payload unpickled.
"""

from __future__ import annotations

import hashlib
import json
import pickle
from pathlib import Path

from ..errors import UserError
from ..io import atomic_write

__all__ = ["save", "load", "MAGIC", "FILENAME"]

MAGIC = "hexaplan-checkpoint"
VERSION = 1
FILENAME = "checkpoint.bin"


def save(path: str | Path, identity: dict, generation: int, payload: dict) -> Path:
    """Write a checkpoint: ``identity`` must match on load; ``payload`` is the search state."""
    body = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    header = {"magic": MAGIC, "version": VERSION, "generation": int(generation),
              "identity": identity, "payload_sha256": hashlib.sha256(body).hexdigest()}
    return atomic_write(path, json.dumps(header, sort_keys=True).encode() + b"\n" + body)


def load(path: str | Path, identity: dict) -> dict:
    """Read and verify a checkpoint; raises :class:`UserError` naming what is wrong."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: no checkpoint to resume from (run without --resume)") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read checkpoint: {exc.strerror}") from None
    line, sep, body = raw.partition(b"\n")
    try:
        header = json.loads(line.decode("utf-8"))
        ok = sep and isinstance(header, dict) and header.get("magic") == MAGIC
    except (UnicodeDecodeError, json.JSONDecodeError):
        ok = False
    if not ok:
        raise UserError(f"{path}: not a hexaplan checkpoint")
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
        raise UserError(f"{path}: checkpoint belongs to a different run ({', '.join(diff)} "
                        "differ); use another --out folder or run without --resume")
    try:
        payload = pickle.loads(body)
    except Exception as exc:  # a digest-matching payload that does not unpickle
        raise UserError(f"{path}: checkpoint payload cannot be read: {exc}") from None
    if (not isinstance(payload, dict) or not isinstance(payload.get("state"), dict)
            or not isinstance(payload.get("history"), list)):
        raise UserError(f"{path}: checkpoint payload is not a hexaplan search state")
    return payload
