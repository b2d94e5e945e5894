"""Optimal control: transcription of ``dynamics`` models into parametric NLPs and their solution."""
