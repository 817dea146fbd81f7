"""Optimisation: the paper's linear programs and the pre-stress SDP, on one verified-solve layer.

`lp` holds LPs (10), (13), (14)/(15), (18)/(19), (21) of Donev et al. (2007); `sdp` the
pre-stress stability SDP (Section V.B) for several self-stresses.  Every solver answer is
re-checked against the original sparse matrices before it can support a verdict.
May import: errors, tolerances (never the pipeline).
"""
