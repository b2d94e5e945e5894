"""Receding-horizon machinery shared by the NMPC controllers, independent of any problem:
the stage-ordered NLP layout and the shift of its primal-dual iterate (:mod:`.layout`), the
least-squares stage OCP as one NLP and its Gauss-Newton QP with the Riccati sensitivity
(:mod:`.gauss_newton`), compiled stage functions (:mod:`.jit`).
"""
