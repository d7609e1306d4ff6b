"""The same floating-point results on every x86-64 processor with AVX2.

A front is the end of a long chaotic computation (500 generations of a search whose selection
compares objective values), so a difference in the last bit of one evaluation changes the
front. Two libraries choose their code by the processor they run on, and their last bits then
differ from one processor to another:

* OpenBLAS (numpy's and scipy's matrix products and solves) picks a kernel per processor
  family: on the default study, its ``Prescott`` kernels give another front than its
  ``Haswell`` ones (measured);
* numpy picks AVX-512 loops for some functions (exponential, logarithm, trigonometry) where
  the processor has AVX-512, and others where it has not.

On a processor with AVX2 and FMA (every x86-64 server and desktop processor since about 2015),
:func:`pin` asks both for the same code: OpenBLAS's ``Haswell`` kernels
(``OPENBLAS_CORETYPE``) and numpy without its AVX-512 loops (``NPY_DISABLE_CPU_FEATURES``).
It must run before numpy is first imported (``import hexaplan`` does it, and so does the
``hexaplan`` command); a variable the user has set is left alone, and so is everything when
``HEXAPLAN_NATIVE_NUMERICS=1`` is set, or numpy was imported first, or the processor is another
one. The compiled kernels (numba) use no fast-math, so their arithmetic is the same on all of
these processors.
"""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["pin", "settings", "pinned"]

NUMPY_WITHOUT = "X86_V4 AVX512_ICL AVX512_SPR"
"""numpy's names for its AVX-512 code paths (numpy 2.4 groups its x86 code by
micro-architecture level; an earlier numpy, which names them otherwise, is left alone)."""

pinned = False
"""Whether :func:`pin` set the variables in this process (None of them was set before)."""


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def settings() -> dict[str, str]:
    """The environment variables that give this processor the common results (empty where it
    cannot: not x86-64 Linux, no AVX2 or FMA, or ``HEXAPLAN_NATIVE_NUMERICS`` is set)."""
    if os.environ.get("HEXAPLAN_NATIVE_NUMERICS", "") not in ("", "0"):
        return {}
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"):
        return {}
    if not {"avx2", "fma"} <= _cpu_flags():
        return {}
    out = {"OPENBLAS_CORETYPE": "Haswell"}
    if _numpy_version() >= (2, 4) and "NPY_ENABLE_CPU_FEATURES" not in os.environ:
        out["NPY_DISABLE_CPU_FEATURES"] = NUMPY_WITHOUT       # (both variables: ImportError)
    return out


def _numpy_version() -> tuple[int, int]:
    """The installed numpy's (major, minor), read from its ``version.py`` (numpy is not
    imported, and ``importlib.metadata`` would cost a tenth of a second)."""
    import re
    from importlib.util import find_spec

    try:
        spec = find_spec("numpy")
        with open(os.path.join(os.path.dirname(spec.origin), "version.py"), encoding="utf-8") as fh:
            text = fh.read()
        major, minor = re.search(r"""^version\s*(?::[^=]*)?=\s*["'](\d+)\.(\d+)""", text, re.M).groups()
        return int(major), int(minor)
    except (AttributeError, TypeError, OSError, ValueError):
        return (0, 0)


def pin() -> bool:
    """Set :func:`settings` in this process's environment (each variable only if unset), if
    numpy is not loaded yet; returns whether anything was set."""
    global pinned
    if "numpy" in sys.modules:
        return False
    changed = False
    for key, value in settings().items():
        if key not in os.environ:
            os.environ[key] = value
            changed = True
    pinned = pinned or changed
    return changed
