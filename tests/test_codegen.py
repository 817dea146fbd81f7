"""A second code generation (issue 10, item 1; docs/stability.md): the same verdicts on other
machine code.

The canonical scenes and a few generated ones are certified in a subprocess whose numba
kernels are compiled afresh (empty NUMBA_CACHE_DIR) for ``NUMBA_CPU_NAME=generic``: no
AVX2/FMA, so every contraction and vectorisation differs from the host build and the
last bits of ζ, A and H(f) change.  Verdicts, orders, evidence and counts must be equal;
the dimensionless numbers agree within bounds from the error analysis, never bit for bit:

- the PW kernels agree to ~1e-15 relative between builds, so H_V = Vᵀ H V moves by
  ≲ n·1e-15·max|H| and its eigenvalues (Weyl) by as much: bound 1e-3 of the zero tolerance
  HV_EIG_RTOL·max|H| = 1e-12·max|H|, still 10³ above the rounding;
- a unique self-stress (null vector of A, mean 1) moves by ~eps·σ_max/σ_next ≲ 1e-13 on
  these scenes: bound 1e-9;
- the relative residual ‖Af‖/(σ_max‖f‖) is rounding, ~1e-16: both must be below 1e-12.

It compiles every kernel once more (~1–2 min on 2 cores): marked slow, and run by the
README's ``python3 -m pytest -q``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent

#: Generated scenes run in the subprocess too (names of test_stability.FAMILIES).
EXTRA = ("fig5[alpha=3.0]", "fig5_flexible[alpha=1.5]", "nonconcurrent[alpha=2.5,shift=-0.3]",
         "ellipsoid_among_four[(2.0, 1.5, 1.0)]", "rectangular_lattice[4x4,alpha=1.5]",
         "square_lattice_disks[n=3]")


def summary(cert) -> dict:
    """The numbers of a certificate that two code generations must agree on."""
    hv = cert.checks.get("H_V", {})
    ss = cert.checks.get("self_stress", {})
    return {
        "verdict": cert.verdict, "order": cert.order, "evidence": cert.evidence,
        "n_stresses": cert.n_stresses, "n_floppy": cert.n_floppy, "n_contacts": cert.n_contacts,
        "max_eig_HV": hv.get("max_eig"), "zero_tol_HV": hv.get("zero_tol"),
        "rel_residual_Af": ss.get("rel_residual_Af"),
        "unique_stress": (cert.self_stress.tolist() if cert.n_stresses == 1
                          and cert.self_stress is not None else None),
    }


def collect() -> dict:
    """name → `summary` for the canonical scenes and EXTRA (run in both processes)."""
    import warnings

    sys.path.insert(0, str(HERE))
    from test_stability import ALL

    from jamcert import certify

    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from jamcert.scenes import SCENES

        for name in (*SCENES, *EXTRA):
            out[name] = summary(certify(ALL[name][0]()))
    return out


def generic_run(cache: Path) -> dict:
    import jamcert

    src = str(Path(jamcert.__file__).resolve().parents[1])
    env = {**os.environ, "NUMBA_CPU_NAME": "generic",
           "NUMBA_CACHE_DIR": str(cache),
           "PYTHONPATH": os.pathsep.join([src, *filter(None, [os.environ.get("PYTHONPATH")])])}
    code = ("import json, sys, numba; sys.path.insert(0, sys.argv[1]); import test_codegen as t; "
            "print(json.dumps({'cpu': numba.config.CPU_NAME, 'jamcert': __import__('jamcert').__file__, "
            "'results': t.collect()}))")
    proc = subprocess.run([sys.executable, "-c", code, str(HERE)], env=env, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_generic_cpu_build_gives_the_same_certificates(tmp_path):
    import jamcert

    here = collect()
    other = generic_run(tmp_path / "numba-cache")
    assert other["cpu"] == "generic"
    assert Path(other["jamcert"]).resolve() == Path(jamcert.__file__).resolve()
    assert any(tmp_path.rglob("*.nbi")), "the subprocess compiled nothing into its fresh cache"
    there = other["results"]
    assert set(there) == set(here)
    print(f"\ncodegen: {len(here)} scenes certified by the host build and by NUMBA_CPU_NAME=generic")
    for name, a in here.items():
        b = there[name]
        for key in ("verdict", "order", "evidence", "n_stresses", "n_floppy", "n_contacts"):
            assert a[key] == b[key], f"{name}: {key} {a[key]!r} (host) vs {b[key]!r} (generic)"
        if a["max_eig_HV"] is not None:
            bound = 1e-3 * a["zero_tol_HV"]
            assert abs(a["max_eig_HV"] - b["max_eig_HV"]) <= bound, (
                f"{name}: max eig H_V {a['max_eig_HV']!r} vs {b['max_eig_HV']!r} (bound {bound:.2g})")
        if a["rel_residual_Af"] is not None:
            assert max(a["rel_residual_Af"], b["rel_residual_Af"]) < 1e-12, name
        if a["unique_stress"] is not None:
            np.testing.assert_allclose(b["unique_stress"], a["unique_stress"], rtol=0, atol=1e-9,
                                       err_msg=name)
