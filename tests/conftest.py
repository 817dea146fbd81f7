"""Shared test configuration: a deterministic hypothesis profile (as scipy's conftest) and
the MD ellipse packings the snap tests share."""

import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "jamcert", derandomize=True, deadline=None, max_examples=25,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "jamcert"))


@pytest.fixture(scope="session")
def md_binary_ellipses():
    """``get(dir_bound, seed)``: the MD packing of 40 binary ellipses (α = 1.5, one third
    1.4× larger) at p = 10⁶, from ``generate_packing`` with ``MDEngine.dir_bound`` set to
    ``dir_bound`` (None: the engine's default), cached for the session.

    The snap tests run on several of these: the stored-direction bound changes the float
    path of a trajectory, so one seed's contact count is not something to build a test on.
    """
    from jamcert.md import generate_packing
    from jamcert.md.engine import MDEngine

    cache = {}

    def get(dir_bound, seed):
        key = (bool(MDEngine.dir_bound if dir_bound is None else dir_bound), int(seed))
        if key not in cache:
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(MDEngine, "dir_bound", key[0])
                cache[key] = generate_packing(40, 2, ratio=1.5, mixture="binary",
                                              target_pressure=1e6, rng=key[1])
        return cache[key]

    return get


#: (``MDEngine.dir_bound``, seed) of the MD packings the snap tests run on: seed 1 snaps
#: with no contact change with the bound off and one pair added with it on, seed 4 adds
#: one with it off.  (Seeds 2 and 3 pass too; seed 2 off needs the LP chain, ~45 s.)
MD_SNAP_CASES = [(False, 1), (True, 1), (False, 4), (True, 4)]


@pytest.fixture(scope="session", params=MD_SNAP_CASES,
                ids=[f"bound_{'on' if on else 'off'}-seed{seed}" for on, seed in MD_SNAP_CASES])
def md_snap_case(request, md_binary_ellipses):
    """One of ``MD_SNAP_CASES``: (packing, contacts, forces, stats) of ``md_binary_ellipses``."""
    return md_binary_ellipses(*request.param)
