"""A small TOML emitter of the tests' own, independent of hexaplan's config writer: configs
built as data in a test are written with it and read back by the loader under test."""

from __future__ import annotations

import json


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def toml_text(data: dict, prefix: str = "") -> str:
    """TOML of nested dicts (tables after the plain keys of each level)."""
    plain = [f"{k} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    out = ([f"[{prefix}]"] if prefix and plain else []) + plain + [""]
    for k, v in data.items():
        if isinstance(v, dict):
            out.append(toml_text(v, f"{prefix}.{k}" if prefix else k))
    return "\n".join(out)


def with_time_bound(text: str, seconds: float) -> str:
    """A config's TOML ``text`` (with the default ``time_bounds = [0.1, 60.0]``) whose motions
    last at most ``seconds``: a fixture's tiny search keeps its slowest motions, and their
    1 kHz tables are most of its time at 60 s."""
    import re

    out, count = re.subn(r"(?m)^time_bounds = \[0\.1, 60\.0\]", f"time_bounds = [0.1, {seconds!r}]",
                         text)
    assert count == 1, "the config has no default time_bounds line"
    return out
