"""The certification pipeline: Section V.C of Donev et al. (2007) as a sequence of stages.

`certify.certify` runs the stages and returns a `certificate.Certificate`:
contacts and rattlers → `stages.Backbone` → null spaces (`first_order.find_null_spaces`,
a `stages.NullSpaceResult`) → self-stress (`first_order.find_self_stress`, a
`stages.SelfStress`) → first order, or second order (`second_order`: H_V, the pre-stress
SDP, H_k) → proof (`rigorous`), each stage deciding by a `stages.Outcome`.  `witness`
moves the particles along candidate unjamming motions and checks them with the exact
contact function.  May import every lower layer (errors, tolerances, packing, io,
geometry, rigidity, opt, verify); nothing above it.
"""
