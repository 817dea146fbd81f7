"""Tests of `jamcert.md.equation_of_state`: the free-volume equation of state near jamming.

p = PV/(NkT) ≈ C/(1 − φ/φ_J) with C = d for a jammed packing without rattlers
(Salsburg & Wood 1962; Donev, Torquato & Stillinger, PRE 71, 011105 (2005); Donev et
al., PRE 75, 051304 (2007), Eq. 30), and C ≈ d (1 − N_r/N) with N_r rattlers.

The bands were set from measurements (2026-12, docs/md.md "Equation of state near
jamming"):

* crystals (triangular disks N = 64, FCC spheres N = 32), ε = 10⁻³, 1000 collisions
  per particle, velocity seeds 0–2: C = 1.99987, 2.00007, 2.00003 (± 7·10⁻⁴) and
  2.99912, 2.99938, 2.99937 (± 1.2·10⁻³);
* N = 100 binary disks, p = 10⁶, packing seeds 1–6 × velocity seeds 0–2, ε = 10⁻³
  and 3·10⁻⁴, 2000 collisions per particle, φ_J from ``p_state``: C/(d (1 − N_r/N))
  between 0.954 and 1.049 (36 values, σ = 0.022; the velocity seeds alone scatter
  by 0.004); C/d between 0.868 and 0.939; p(3·10⁻⁴)/p(10⁻³) / (10/3) between 0.971
  and 1.075 (σ = 0.027); with the rattlers frozen, C/d between 0.935 and 0.989 and
  N C(all mobile) / (N_j C(rattlers frozen)) between 1.004 and 1.056.
"""

import numpy as np
import pytest

from jamcert.md import MDEngine, equation_of_state, generate_packing
from jamcert.packing import Packing

#: Free-volume coefficient of a crystal (no rattlers, no near contacts): C = d within
#: ±0.005 (4 standard errors of the FCC run, 7 of the triangular one).
CRYSTAL_C_TOL = 0.005

#: Binary disks (N = 100): C/(d (1 − N_r/N)) band over 6 packings × 3 velocity seeds
#: (0.954–1.049 measured); C = d (no rattler correction) gives 1/(1 − 0.07) = 1.075
#: for the seed-1 packing and fails.
RATTLER_CORRECTED_BAND = (0.93, 1.05)

#: (C/d of the same runs was 0.868–0.939: below d by about the rattler fraction; the
#: test asks C to be nearer d (1 − N_r/N) than d, whatever N_r the packing has.)

#: p(3e-4)/p(1e-3) relative to 10/3 (0.971–1.075 measured, σ = 0.027).
PRESSURE_RATIO_BAND = (0.94, 1.11)

#: Rattlers frozen: C/d (0.935–0.989 measured, mean 0.96, σ 0.017) and the total
#: virial ratio N C_all / (N_j C_frozen) (1.004–1.056): the mobile rattlers add a few %
#: (their cages are only a few ε wide), but much less than N_r/N_j = 7.5 % of
#: backbone-like particles would, and never subtract.
FROZEN_C_BAND = (0.91, 1.01)
VIRIAL_RATIO_BAND = (0.99, 1.07)


def triangular(nx, ny):
    """Jammed triangular crystal of unit-diameter disks (φ_J = π/(2√3))."""
    x = np.array([[i + 0.5 * (j % 2), j * np.sqrt(3) / 2] for j in range(ny)
                  for i in range(nx)]) + 0.25
    n = len(x)
    return Packing(2, x, np.full((n, 2), 0.5), np.zeros(n),
                   box=np.diag([nx, ny * np.sqrt(3) / 2]))


def fcc(m):
    """Jammed FCC crystal of unit-diameter spheres, m³ cubic cells (φ_J = π/√18)."""
    a = np.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = ((g[:, None, :] + basis[None]) * a).reshape(-1, 3) + 0.1
    n = len(x)
    return Packing(3, x, np.full((n, 3), 0.5), np.tile([1.0, 0, 0, 0], (n, 1)),
                   box=np.eye(3) * m * a)


@pytest.fixture(scope="module")
def binary_disks():
    packing, _, _, stats = generate_packing(100, 2, mixture="binary",
                                            target_pressure=1e6, rng=1)
    eos = equation_of_state(packing, [1e-3, 3e-4], p_state=stats["pressure_final"],
                            collisions=2000, rng=0)
    return packing, stats, eos


def test_triangular_crystal_c_equals_d():
    pk = triangular(8, 8)
    assert pk.volume_fraction() == pytest.approx(np.pi / (2 * np.sqrt(3)), rel=1e-14)
    eos = equation_of_state(pk, [1e-3], collisions=1000, rng=0)
    assert eos["phi"][0] == pytest.approx(pk.volume_fraction() * (1 - 1e-3), rel=1e-12)
    assert eos["n_rattlers"] is None and eos["c_expected"] is None  # no contacts given
    assert eos["C"][0] == pytest.approx(2.0, abs=CRYSTAL_C_TOL)
    assert 0 < eos["C_err"][0] < 0.002
    assert abs(eos["drift_z"][0]) < 4


def test_fcc_crystal_c_equals_d():
    pk = fcc(2)
    eos = equation_of_state(pk, [1e-3], collisions=1000, rng=0)
    assert eos["C"][0] == pytest.approx(3.0, abs=CRYSTAL_C_TOL)


def test_engine_and_packing_inputs_agree_and_state_untouched():
    pk = triangular(8, 8)
    eng = MDEngine(2, pk.centers, pk.semiaxes, pk.orientations, box=pk.box)
    a0, x0 = eng.a.copy(), eng.x.copy()
    r1 = equation_of_state(eng, [1e-2], collisions=20, equilibration=2, blocks=2, rng=5)
    r2 = equation_of_state(pk, [1e-2], collisions=20, equilibration=2, blocks=2, rng=5)
    assert np.array_equal(eng.a, a0) and np.array_equal(eng.x, x0)
    # same trajectory up to the rounding of the engine's wrapped centres
    assert r1["p"][0] == pytest.approx(r2["p"][0], rel=1e-9)
    assert r1["phi"][0] == pytest.approx(r2["phi"][0], rel=1e-14)
    assert r1["collisions"][0] >= 20 * 64


def test_binary_disks_rattler_corrected_coefficient(binary_disks):
    packing, stats, eos = binary_disks
    n_r = stats["n_rattlers"]
    assert eos["n_rattlers"] == n_r > 0  # rattlers = mobile particles in no contact
    assert eos["n_mobile"] == 100
    assert eos["c_expected"] == pytest.approx(2.0 * (1 - n_r / 100))
    phi_s = packing.volume_fraction()
    assert eos["phi_j"] > phi_s  # extrapolated from the state's own pressure
    assert eos["phi_j"] / phi_s - 1 == pytest.approx(eos["c_expected"] / stats["pressure_final"],
                                                     rel=1e-3)
    ratio = eos["C"] / eos["c_expected"]
    lo, hi = RATTLER_CORRECTED_BAND
    assert np.all((ratio > lo) & (ratio < hi)), ratio
    assert np.all(np.abs(eos["C"] - eos["c_expected"]) < np.abs(eos["C"] - 2.0)), eos["C"]
    assert np.all(np.abs(eos["drift_z"]) < 5), eos["drift_z"]


def test_binary_disks_pressure_scales_as_inverse_gap(binary_disks):
    _, _, eos = binary_disks
    assert eos["p"][0] > 1e3
    r = eos["p"][1] / eos["p"][0] / (1e-3 / 3e-4)
    lo, hi = PRESSURE_RATIO_BAND
    assert lo < r < hi, r
    # the fitted jamming density is within the ε range of the state's own
    assert abs(eos["phi_j_fit"] / eos["phi_j"] - 1) < 3e-4
    assert eos["c_fit"] > 0


def test_binary_disks_rattlers_frozen(binary_disks):
    packing, stats, eos = binary_disks
    rat = np.zeros(packing.n, bool)
    rat[stats["rattlers"]] = True
    fr = equation_of_state(packing, [3e-4], phi_j=eos["phi_j"], mobile=~rat, rattlers=rat,
                           collisions=2000, rng=0)
    assert fr["n_mobile"] == 100 - rat.sum() and fr["n_rattlers"] == 0
    assert fr["c_expected"] == 2.0
    lo, hi = FROZEN_C_BAND
    assert lo < fr["C"][0] / 2.0 < hi, fr["C"]
    v = eos["C"][1] * 100 / (fr["C"][0] * fr["n_mobile"])
    lo, hi = VIRIAL_RATIO_BAND
    assert lo < v < hi, v


def test_release_frozen_particles():
    pk = triangular(8, 8)
    frozen = np.zeros(pk.n, bool)
    frozen[:3] = True
    pk = pk.replace(frozen=frozen)
    r = equation_of_state(pk, [1e-2], collisions=5, equilibration=0, blocks=2, rng=0)
    assert r["n_mobile"] == pk.n - 3
    r = equation_of_state(pk, [1e-2], collisions=5, equilibration=0, blocks=2, rng=0,
                          mobile=np.ones(pk.n, bool))
    assert r["n_mobile"] == pk.n


@pytest.mark.slow
def test_mono_spheres_rattler_corrected_coefficient():
    # measured at ε = 3e-4, 1000 collisions: C/(d (1 − N_r/N)) = 1.018 and 1.022 (this
    # packing, N_r = 5, velocity seeds 0, 1), 0.972 (N = 200, seed 1); C/d = 0.967–0.971.
    # Generation takes ~25 s (N = 64 takes minutes: the box is then too narrow for cells).
    packing, _, _, stats = generate_packing(100, 3, target_pressure=1e6, rng=1)
    eos = equation_of_state(packing, [3e-4], p_state=stats["pressure_final"],
                            collisions=1000, rng=0)
    assert eos["n_rattlers"] == stats["n_rattlers"]
    lo, hi = RATTLER_CORRECTED_BAND
    assert lo < eos["C"][0] / eos["c_expected"] < hi, (eos["C"], eos["c_expected"])


# ---------------------------------------------------------------------- validation
@pytest.fixture(scope="module")
def tiny():
    return triangular(4, 4)


@pytest.mark.parametrize("eps", [0.0, 1.0, -1e-3, 1.5, np.nan, [1e-3, 2.0]])
def test_eps_out_of_range(tiny, eps):
    with pytest.raises(ValueError, match=r"eps must be in \(0, 1\)"):
        equation_of_state(tiny, eps)


@pytest.mark.parametrize("eps", [[], "0.1", [[1e-3]], ["a"]])
def test_eps_not_a_sequence(tiny, eps):
    with pytest.raises(ValueError, match="eps must be a non-empty 1-D sequence"):
        equation_of_state(tiny, eps)


@pytest.mark.parametrize("kw,match", [
    ({"collisions": 0}, r"collisions must be an integer >= 1 \(got 0\)"),
    ({"collisions": 2.5}, r"collisions must be an integer >= 1 \(got 2.5\)"),
    ({"equilibration": -1}, r"equilibration must be an integer >= 0 \(got -1\)"),
    ({"blocks": 1}, r"blocks must be an integer >= 2 \(got 1\)"),
    ({"kT": 0.0}, r"kT must be positive and finite \(got 0.0\)"),
    ({"phi_j": 1.2}, r"phi_j must be in \(0, 1\) \(got 1.2\)"),
    ({"phi_j": 0.95}, r"eps must be >= 0.0454 with phi_j = 0.95"),
    ({"p_state": 1.5}, r"p_state must be finite and > 2 \(got 1.5\)"),
    ({"p_state": 1e6, "phi_j": 0.9}, r"p_state cannot be combined with phi_j"),
    ({"mobile": np.ones(3, bool)}, r"mobile must be a boolean array of shape \(16,\)"),
    ({"mobile": np.zeros(16, bool)}, r"mobile selects no particle \(got 0\)"),
    ({"rattlers": [0, 99]}, r"rattlers as indices must be integers in \[0, 16\)"),
    ({"rattlers": np.ones(3, bool)}, r"rattlers as a mask must have shape \(16,\)"),
])
def test_argument_validation(tiny, kw, match):
    with pytest.raises(ValueError, match=match):
        equation_of_state(tiny, [1e-3], **kw)


def test_state_validation(tiny):
    with pytest.raises(TypeError, match="state must be a jamcert.packing.Packing or a "
                                        "jamcert.md.MDEngine"):
        equation_of_state(tiny.centers, [1e-3])
    open_scene = Packing(2, tiny.centers, tiny.semiaxes, tiny.orientations)
    with pytest.raises(ValueError, match="state must be periodic"):
        equation_of_state(open_scene, [1e-3])
