"""A start for looped states with contact: the triply covered circle opened onto a (3, 1) torus curve.

The zero-thickness looped state of an overcurved ring (O_c = 3: three layers on one circle of radius
l/(6π)) has its layers at distance 0, which a contact scene cannot start from. The (3, 1) torus curve

    x(φ) = (R + r cos φ)(cos 3φ, sin 3φ, 0) + (0, 0, r sin φ),   φ = 2π s / l,   R = l/(6π),

winds three times around that circle and once around a tube of radius r, so the three points over each
point of the circle sit at 120° on the tube: the layers are r√3 apart everywhere, and the curve is
unknotted (a (p, 1) torus curve). Relaxed with contact, it settles into the looped state of a strip of
thickness t.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def triple_loop_positions(s: NDArray[np.float64], length: float, separation: float) -> NDArray[np.float64]:
    """Vertex positions (N, 3) at arclengths s (N,) of a closed rod of the given length: the (3, 1)
    torus curve whose layers are ``separation`` apart (length units)."""
    phi = 2.0 * np.pi * np.asarray(s, dtype=np.float64) / length
    R, r = length / (6.0 * np.pi), separation / np.sqrt(3.0)
    return np.stack([(R + r * np.cos(phi)) * np.cos(3.0 * phi), (R + r * np.cos(phi)) * np.sin(3.0 * phi),
                     r * np.sin(phi)], axis=1)
