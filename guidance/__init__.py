"""Guidance: references, trackers, closed-loop simulation, export and the ``arpo`` CLI."""
