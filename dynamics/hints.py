"""Type aliases shared by every layer.

``Arr`` is the numpy array of float64 that the numeric (non-symbolic) side of the toolkit
passes around; shapes and units are stated where each array is documented. Array
orientation at public boundaries: time (or the node index) runs along axis 0, so a
trajectory of ``n`` samples of a ``d``-vector is ``(n, d)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: A float64 numpy array (any shape).
Arr = NDArray[np.float64]

__all__ = ["Arr"]
