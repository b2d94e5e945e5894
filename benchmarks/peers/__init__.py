"""Peers of ``benchmarks/bench_ocp.py``: the same OCP transcribed and solved by other tools.

Each module builds one solver from an :class:`peers.common.OcpCase` (plain data: the ODE
Function, grid, scaling, bounds, constraint Functions, initial guess, IPOPT options) and
returns an object with ``name``, ``note`` and ``solve() -> PeerSolution``; ``available()``
returns ``None`` or the reason the peer cannot run (a missing optional package).
"""
