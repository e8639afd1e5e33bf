"""The array types of flexarm's signatures, stated once."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: A float64 array (every physical quantity: SI units, radians).
FloatArray = NDArray[np.float64]
#: An int64 array (indices, counts).
IntArray = NDArray[np.int64]
#: A boolean array (masks).
BoolArray = NDArray[np.bool_]
