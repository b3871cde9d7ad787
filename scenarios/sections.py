"""Cross-sections: bending and torsion stiffness and rotary inertia from the shape.

A section has a width w along d2 (the in-plane, geodesic direction: bending κ1 about d1, stiffness a)
and a thickness t along d1 (the surface normal: bending κ2 about d2, stiffness b). Shapes:

  rectangle w × t:     A = w t,    I1 = t w³/12,   I2 = w t³/12,   J = λ w t³ (λ the torsion factor,
                        ⅓ for a thin strip, 0.3228 at w/t = 20)
  ellipse, axes w, t:  A = π w t/4, I1 = π w³ t/64, I2 = π w t³/64, J = π w³ t³/(16 (w² + t²))
  circle, radius r:    the ellipse with w = t = 2r (I1 = I2 = π r⁴/4, J = π r⁴/2)

With G = E/(2(1 + ν)) the nondimensional stiffnesses are a = EI1/GJ = 2(1 + ν) I1/J and
b = 2(1 + ν) I2/J; the mass moment of inertia about the centreline per unit length is ρ(I1 + I2), i.e.
density · (I1 + I2)/A in units of the mass per unit length: (w² + t²)/12 for the rectangle,
(w² + t²)/16 for the ellipse, r²/2 for the circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SHAPES = ("rectangle", "ellipse", "circle")


def section_stiffness(width_to_thickness: float, poisson: float, torsion_lambda: float
                      ) -> tuple[float, float]:
    """(a, b) = ((1+ν)/(6λ)(w/t)², (1+ν)/(6λ)): EI1/GJ and EI2/GJ of a rectangular w × t section."""
    b = (1.0 + poisson) / (6.0 * torsion_lambda)
    return b * width_to_thickness ** 2, b


def ellipse_stiffness(width_to_thickness: float, poisson: float) -> tuple[float, float]:
    """(a, b) = ((1+ν)(w² + t²)/(2t²), (1+ν)(w² + t²)/(2w²)) of an elliptic section with axes w, t
    (a = b = 1 + ν for a circle)."""
    r2 = width_to_thickness ** 2
    return (1.0 + poisson) * (r2 + 1.0) / 2.0, (1.0 + poisson) * (r2 + 1.0) / (2.0 * r2)


def stiffness_ratios(shape: str, width_to_thickness: float, poisson: float, torsion_lambda: float
                     ) -> tuple[float, float]:
    """(a, b) = (EI1/GJ, EI2/GJ) of ``shape`` (one of ``SHAPES``)."""
    if shape == "rectangle":
        return section_stiffness(width_to_thickness, poisson, torsion_lambda)
    return ellipse_stiffness(width_to_thickness, poisson)


def inertia_per_density(shape: str, width: float, thickness: float) -> float:
    """(I1 + I2)/A: the rotary inertia per unit length of a section of unit mass per unit length."""
    return (width ** 2 + thickness ** 2) / (12.0 if shape == "rectangle" else 16.0)


@dataclass(frozen=True)
class SectionGeometry:
    """A section's dimensions (any consistent length unit) and its area and moments."""

    shape: str
    width: float
    thickness: float
    torsion_lambda: float = 1.0 / 3.0

    @property
    def area(self) -> float:
        w, t = self.width, self.thickness
        return w * t if self.shape == "rectangle" else math.pi * w * t / 4.0

    @property
    def torsion_constant(self) -> float:
        """J, with GJ the torsional rigidity."""
        w, t = self.width, self.thickness
        if self.shape == "rectangle":
            return self.torsion_lambda * w * t ** 3
        return math.pi * w ** 3 * t ** 3 / (16.0 * (w ** 2 + t ** 2))
