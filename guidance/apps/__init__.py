"""Applications: the ``arpo`` command line and the jobs it runs (solve, missions, campaigns,
animation, Basilisk bridge, free-motion simulation). Nothing below ``guidance.apps`` imports
it.
"""
