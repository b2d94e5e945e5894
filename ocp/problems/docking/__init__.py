"""Docking to a tumbling, uncontrolled target (6-DOF): specification (:mod:`.spec`), symbolic
model (:mod:`.model`), one-shot OCP (:mod:`.problem`) and the receding-horizon NMPC
(:mod:`.nmpc`, built from :mod:`.nmpc_stage` and :mod:`.nmpc_qp`).
"""
