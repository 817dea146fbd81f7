"""The certification pipeline: Section V.C of Donev et al. (2007) as a sequence of stages.

`certify` runs the stages (contacts → rattlers → rigidity → null spaces → self-stress →
first or second order → proof) and returns a `certificate.Certificate`; `witness` moves
the particles along candidate unjamming motions and checks them with the exact contact
function.  May import every lower layer (packing, io, geometry, rigidity, opt, verify).
"""
