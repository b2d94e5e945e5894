"""Named layouts of stacked vectors (states, controls, parameters) shared by every model."""

from __future__ import annotations

__all__ = ["Layout", "LayoutMixin", "layout_slices"]

#: ``(name, size)`` pairs describing a stacked vector, in order.
Layout = tuple[tuple[str, int], ...]


def layout_slices(layout: Layout) -> dict[str, slice]:
    """Map each name of ``layout`` to its slice in the stacked vector."""
    out: dict[str, slice] = {}
    k = 0
    for name, n in layout:
        out[name] = slice(k, k + n)
        k += n
    return out


class LayoutMixin:
    """Sizes and slices derived from a model's ``state_layout``, ``control_layout`` and
    ``parameter_layout`` (each a :data:`Layout`; subclasses define them, usually as
    properties). Gives every model the same names: ``nx``, ``nu``, ``np``,
    ``state_slices``, ``control_slices``, ``parameter_slices`` and ``state_slice(name)``.
    """

    @property
    def state_layout(self) -> Layout:
        """``(name, size)`` of the state blocks."""
        raise NotImplementedError

    @property
    def control_layout(self) -> Layout:
        """``(name, size)`` of the control blocks (empty by default)."""
        return ()

    @property
    def parameter_layout(self) -> Layout:
        """``(name, size)`` of the parameter blocks (empty by default)."""
        return ()

    @property
    def state_slices(self) -> dict[str, slice]:
        """State block name -> slice of ``x``."""
        return layout_slices(self.state_layout)

    @property
    def control_slices(self) -> dict[str, slice]:
        """Control block name -> slice of ``u``."""
        return layout_slices(self.control_layout)

    @property
    def parameter_slices(self) -> dict[str, slice]:
        """Parameter block name -> slice of ``p``."""
        return layout_slices(self.parameter_layout)

    def state_slice(self, name: str) -> slice:
        """Slice of the named state block; ``KeyError`` naming the valid blocks otherwise."""
        sl = self.state_slices
        if name not in sl:
            raise KeyError(f"no state block {name!r}; valid: {list(sl)}")
        return sl[name]

    @property
    def nx(self) -> int:
        """Number of states."""
        return sum(n for _, n in self.state_layout)

    @property
    def nu(self) -> int:
        """Number of controls (the size of ``u``; not a velocity)."""
        return sum(n for _, n in self.control_layout)

    @property
    def np(self) -> int:
        """Number of parameters (the size of ``p``)."""
        return sum(n for _, n in self.parameter_layout)
