"""Rump's margin search started from a float estimate of λ_min (issue 14, the proof's cost).

The estimate only picks the first shift: the certified bound is still Rump's from the
factorisation at that shift, so it must stay below the true λ_min (dense eigvalsh here)
whatever the estimate says, take one factorisation when the estimate is right, and fall
back to the bisection when it is too high.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from jamcert import certify, scenes
from jamcert.geometry.contacts import contact_network
from jamcert.packing import dof_model
from jamcert.rigidity.assembly import assemble
from jamcert.tolerances import RUMP_ESTIMATE_FACTOR
from jamcert.verify import prove_positive_definite


def spd(n, lam_min, seed=0):
    """A dense SPD matrix with known λ_min (random orthogonal basis, spread spectrum)."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    w = lam_min * np.concatenate([[1.0], 1.0 + rng.uniform(0.2, 50.0, n - 1)])
    H = (Q * w) @ Q.T
    return 0.5 * (H + H.T)


@pytest.mark.parametrize("sparse", [False, True])
def test_right_estimate_proves_in_one_factorisation(sparse):
    H = spd(60, 0.3)
    lam = float(np.linalg.eigvalsh(H)[0])
    M = sp.csc_matrix(H) if sparse else H
    p = prove_positive_definite(M, margin=True, estimate=lam)
    assert p.proved and p.factorizations == 1
    assert 0.95 * lam < p.lower_bound <= lam
    assert p.shift == pytest.approx(RUMP_ESTIMATE_FACTOR * lam)


@pytest.mark.parametrize("sparse", [False, True])
def test_estimate_too_high_falls_back_to_the_bisection(sparse):
    H = spd(60, 0.3, seed=1)
    lam = float(np.linalg.eigvalsh(H)[0])
    M = sp.csc_matrix(H) if sparse else H
    p = prove_positive_definite(M, margin=True, estimate=3.0 * lam)
    ref = prove_positive_definite(M, margin=True)
    assert p.proved and p.factorizations > 2  # the failed try, the a-priori shift, the bisection
    assert 0.99 * lam < p.lower_bound <= lam
    assert p.lower_bound == pytest.approx(ref.lower_bound, rel=2e-3)
    # several estimates: the largest first, then the next
    q = prove_positive_definite(M, margin=True, estimate=(3.0 * lam, lam))
    assert q.proved and q.factorizations == 2 and 0.95 * lam < q.lower_bound <= lam


def test_an_estimate_never_proves_an_indefinite_matrix():
    H = spd(40, 0.2, seed=2) - 0.25 * np.eye(40)  # λ_min = -0.05
    assert np.linalg.eigvalsh(H)[0] < 0
    for est in (0.2, 1e-8, 10.0):
        p = prove_positive_definite(H, margin=True, estimate=est)
        assert not p.proved and p.lower_bound is None


def _hk_lmin(packing, f, k):
    """Dense λ_min(k A Aᵀ − H(f)) of ``packing`` as stored (the copy the proof is on)."""
    net = contact_network(packing)
    system = assemble(packing, net, dof_model(packing))
    Hk = k * system.gram().toarray() - system.stress_matrix(f).toarray()
    return float(np.linalg.eigvalsh(Hk)[0]), system


@pytest.mark.parametrize("build", [lambda: scenes.fig5(), lambda: scenes.rectangular_lattice(6, 6),
                                   lambda: scenes.fig5().rescaled(0.8),
                                   lambda: scenes.rectangular_lattice(4, 4).rescaled(1.3)])
def test_certify_proves_from_the_estimate_against_eigvalsh(build):
    """Order 2 (H_V, bundle routes); rescaled copies prove on the exact copy (a power-of-two
    rescaling of the stored one), whose λ_min the working copy's estimate only brackets."""
    p = build()
    c = certify(p, rigorous=True)
    assert (c.verdict, c.order, c.evidence) == ("jammed", 2, "rigorous"), c.reason
    r = c.rigorous
    unit = p.length_unit()
    power = float(2.0 ** np.round(np.log2(unit)))
    lam, _ = _hk_lmin(p.rescaled(1.0 / power), np.asarray(c.self_stress), r["k"])
    # the working copy's estimate brackets the exact copy's λ_min by three tries at most
    assert r["factorizations"] <= (2 if power == unit else 3)
    assert 0.9 * lam < r["lower_bound"] <= lam


@pytest.mark.parametrize("build", [lambda: scenes.disk_among_three(), lambda: scenes.sphere_among_four(),
                                   lambda: scenes.triangular_lattice_disks(4, 4).rescaled(0.7)])
def test_first_order_proof_from_sigma_min(build):
    p = build()
    c = certify(p, rigorous=True)
    assert (c.verdict, c.order, c.evidence) == ("jammed", 1, "rigorous"), c.reason
    r = c.rigorous
    power = float(2.0 ** np.round(np.log2(p.length_unit())))
    q = p.rescaled(1.0 / power)
    system = assemble(q, contact_network(q), dof_model(q))
    A = system.A.toarray()
    lam = float(np.linalg.eigvalsh(A @ A.T)[0])
    assert r["matrix"] == "A A^T" and r["factorizations"] == 1
    assert 0.9 * lam < r["lower_bound"] <= lam
