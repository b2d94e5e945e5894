"""Receding-horizon machinery shared by the NMPC controllers: compiled stage functions
(:mod:`.jit`).
"""
