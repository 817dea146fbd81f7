"""The margins rule (docs/stability.md): no verdict hinges on which side of a threshold
rounding lands.

A quantity compared with a threshold is *above* it only beyond DECISION_BAND times the
threshold, *below* only under threshold / DECISION_BAND, and *undecided* in between: the
caller hands an undecided quantity to a more accurate step, or says ``inconclusive``.
"""

from __future__ import annotations

from ..tolerances import DECISION_BAND

ABOVE, BELOW, UNDECIDED = "above", "below", "undecided"


def side(value, threshold, band=DECISION_BAND) -> str:
    """Which side of ``threshold`` ``value`` is on, with the margin ``band``.

    Parameters
    ----------
    value : float
    threshold : float
        Positive.
    band : float
        Factor > 1: ``value`` is ``"above"`` when value > band·threshold, ``"below"``
        when value < threshold/band, ``"undecided"`` otherwise (and when it is NaN).

    Returns
    -------
    str
    """
    if not (threshold > 0 and band > 1):
        raise ValueError(f"side: threshold must be > 0 and band > 1 (got {threshold!r}, {band!r})")
    if value > band * threshold:
        return ABOVE
    if value < threshold / band:
        return BELOW
    return UNDECIDED


def sign_class(value, zero_tol, band=DECISION_BAND) -> str | None:
    """The sign of ``value`` where |value| ≤ ``zero_tol`` counts as zero, with the margin.

    Returns
    -------
    {"positive", "negative", "zero"} or None
        None when |value| is within a factor ``band`` of ``zero_tol`` (undecided).
    """
    magnitude = side(abs(value), zero_tol, band)
    if magnitude == UNDECIDED:
        return None
    if magnitude == BELOW:
        return "zero"
    return "positive" if value > 0 else "negative"
