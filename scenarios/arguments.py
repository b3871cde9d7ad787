"""Command-line values checked where they are parsed (``argparse`` types).

Each function turns one argument's text into its value or raises ``argparse.ArgumentTypeError`` with
what is allowed; argparse then prints the usage and one line ``dersim CMD: error: argument --X: …`` and
exits with status 2, before any work starts.
"""

from __future__ import annotations

import argparse
import math

RATE_RANGE = (0.01, 100.0)
"""Allowed ramp rates (κ20a per unit time) of ``dersim check``: a ramp lasts about κ_max / rate, so a
rate below 0.01 means a run thousands of times longer than the default's."""


def finite_float(text: str) -> float:
    """A finite number (``nan`` and ``inf`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number")
    return value


def vertex_list(text: str) -> tuple[int, ...]:
    """Three or more vertex counts, comma separated, each at least 3 and refined by one ratio above 1
    (e.g. 200,400,800): the meshes of a Richardson mesh study."""
    allowed = "three or more vertex counts (integers ≥ 3) refined by one ratio, comma separated, e.g. 200,400,800"
    try:
        counts = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {allowed}") from None
    if len(counts) < 3 or min(counts) < 3:
        raise argparse.ArgumentTypeError(f"{text!r}: {allowed}")
    ratios = [b / a for a, b in zip(counts, counts[1:])]
    if ratios[0] <= 1.0 or any(abs(r - ratios[0]) > 1e-9 * ratios[0] for r in ratios):
        raise argparse.ArgumentTypeError(f"{text!r}: the ratios are {', '.join(f'{r:.4g}' for r in ratios)}; {allowed}")
    return counts


def positive_int(text: str) -> int:
    """An integer ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer ≥ 1")
    return value


def vertex_count(text: str) -> int:
    """A discrete rod's vertex count: an integer in [3, 5000] (the discrete Hessian's eigenvalues are
    computed densely, in time ∝ vertices³)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; a vertex count in [3, 5000]") from None
    if not 3 <= value <= 5000:
        raise argparse.ArgumentTypeError(f"{text!r}: a vertex count in [3, 5000]")
    return value


def rate_list(text: str) -> tuple[float, ...]:
    """Two or more distinct ramp rates, comma separated, each in ``RATE_RANGE``."""
    lo, hi = RATE_RANGE
    allowed = f"two or more distinct numbers in [{lo:g}, {hi:g}], comma separated, e.g. 1,0.5,0.25"
    rates = []
    for part in text.split(","):
        try:
            rate = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: {part.strip()!r} is not a number; {allowed}") from None
        if not (math.isfinite(rate) and lo <= rate <= hi):
            raise argparse.ArgumentTypeError(f"{text!r}: rate {part.strip()} is out of range; {allowed}")
        rates.append(rate)
    if len(set(rates)) != len(rates) or len(rates) < 2:
        raise argparse.ArgumentTypeError(f"{text!r}: {allowed} (the onset is extrapolated to rate 0)")
    return tuple(rates)


def frame_index(text: str) -> int:
    """A frame number: an integer, negative counting from the end (−1 the last)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer frame number (negative counts from the "
                                         "end, -1 the last)") from None
