"""Exception classes shared by every layer of the toolkit.

Every error the toolkit raises on bad input or a failed computation is one of these, so a
caller can catch ``ArpoError`` for all of them, or the builtin base (``ValueError`` /
``RuntimeError``) it also subclasses. Messages say what was given, what is valid and the
likely fix.
"""

from __future__ import annotations


class ArpoError(Exception):
    """Base class of every error raised by the toolkit."""


class ModelParameterError(ArpoError, ValueError):
    """A model parameter (mass, inertia, axis, geometry ...) is invalid."""


class StateError(ArpoError, ValueError):
    """A state value is invalid (non-unit quaternion, non-orthogonal R, gimbal lock ...)."""


class DimensionError(ArpoError, ValueError):
    """An array or symbolic input has the wrong shape."""


class ScenarioError(ArpoError, ValueError):
    """A scenario file has a wrong key, type, unit or out-of-range value."""


class SolverError(ArpoError, RuntimeError):
    """A numerical solver (NLP, integrator) failed; the message carries its status."""
