"""Docking to a tumbling, uncontrolled target (6-DOF): specification (:mod:`.spec`), symbolic
model (:mod:`.model`), one-shot OCP (:mod:`.problem`) and the receding-horizon NMPC
(:mod:`.nmpc`: its stage functions :mod:`.nmpc_stage`, value types :mod:`.nmpc_types`,
authority check :mod:`.nmpc_reachability` and solve strategies :mod:`.nmpc_strategies`,
on the generic pieces of :mod:`ocp.rhc`).
"""
