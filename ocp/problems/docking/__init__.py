"""Docking to a tumbling, uncontrolled target (6-DOF): specification (:mod:`.spec`), symbolic
model (:mod:`.model`), one-shot OCP (:mod:`.problem`) and the receding-horizon NMPC
(:mod:`.nmpc`: its declared problem and stage functions :mod:`.nmpc_stage`, value types
:mod:`.nmpc_types` and authority check :mod:`.nmpc_reachability`, on the generic
receding-horizon controller of :mod:`ocp.rhc`).
"""
