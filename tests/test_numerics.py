"""The pinned numerics (hexaplan._numerics): ``import hexaplan`` asks OpenBLAS and numpy for the
code they run on every x86-64 processor with AVX2, so that a front computed here is the front
computed on another such processor, bit for bit.

* In a fresh interpreter, ``import hexaplan`` then ``import numpy``: OpenBLAS runs its
  ``Haswell`` kernels (numpy's own report) and numpy has no AVX-512 loop enabled.
* A variable the user set is kept; ``HEXAPLAN_NATIVE_NUMERICS=1`` sets nothing; numpy imported
  first is left as it is (and ``pinned`` says so).
* The choice matters: a small plan with OpenBLAS's ``Sandybridge`` kernels gives another front than
  the pinned one (so without the pin, two processors would disagree).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hexaplan import _numerics

PINNABLE = bool(_numerics.settings() or os.environ.get("HEXAPLAN_NATIVE_NUMERICS"))
needs_avx2 = pytest.mark.skipif(not PINNABLE, reason="not an x86-64 Linux processor with AVX2 and FMA")

HEXAPLAN = os.path.join(os.path.dirname(sys.executable), "hexaplan")

REPORT = """
import json, os, sys
{first}
import numpy as np
from numpy._core._multiarray_umath import __cpu_features__
import threadpoolctl
blas = [i.get("architecture") for i in threadpoolctl.threadpool_info() if i["internal_api"] == "openblas"]
import hexaplan._numerics as n
print(json.dumps({{"pinned": n.pinned, "blas": blas, "avx512": bool(__cpu_features__.get("X86_V4")),
                  "env": {{k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}}}}))
"""


def fresh(first: str = "import hexaplan", **env) -> dict:
    """What a fresh interpreter reports after ``first`` and then numpy's import."""
    base = {k: v for k, v in os.environ.items()
            if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "HEXAPLAN_NATIVE_NUMERICS")}
    proc = subprocess.run([sys.executable, "-c", REPORT.format(first=first)], capture_output=True,
                          text=True, env=base | env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@needs_avx2
def test_import_hexaplan_pins_openblas_and_numpy():
    seen = fresh()
    assert seen["pinned"] is True
    assert seen["env"]["OPENBLAS_CORETYPE"] == "Haswell"
    assert seen["blas"] and set(seen["blas"]) == {"Haswell"}, seen
    assert seen["avx512"] is False


@needs_avx2
def test_a_users_choice_and_an_earlier_numpy_are_left_alone():
    mine = fresh(OPENBLAS_CORETYPE="Sandybridge")
    assert mine["env"]["OPENBLAS_CORETYPE"] == "Sandybridge" and set(mine["blas"]) == {"Sandybridge"}
    native = fresh(HEXAPLAN_NATIVE_NUMERICS="1")
    assert native["pinned"] is False and native["env"]["OPENBLAS_CORETYPE"] is None
    late = fresh("import numpy\nimport hexaplan")
    assert late["pinned"] is False and late["env"]["OPENBLAS_CORETYPE"] is None


@pytest.mark.slow
@needs_avx2
def test_the_blas_kernels_change_the_front(tmp_path):
    """Why the pin exists: the same plan with OpenBLAS's Sandybridge kernels (another processor's
    choice) ends on another front than with the pinned Haswell ones."""
    fronts = {}
    for core in ("Haswell", "Sandybridge"):
        out = tmp_path / core
        proc = subprocess.run([HEXAPLAN, "plan", "--population", "40",
                               "--generations", "20", "--no-report", "--quiet", "--out", str(out)],
                              capture_output=True, text=True, timeout=600,
                              env=dict(os.environ, OPENBLAS_CORETYPE=core))
        assert proc.returncode == 0, proc.stderr
        fronts[core] = (out / "front.csv").read_bytes()
    assert fronts["Haswell"] != fronts["Sandybridge"]
