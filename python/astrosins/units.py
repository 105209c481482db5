"""Unit conversions, named by direction: ``x_rad = x_arcsec * RAD_PER_ARCSEC``.

SI inside (rad, rad/s, s; CONVENTIONS.md "Units"); a unit that is not SI is in the name of the
value that carries it. Every module converts with these factors; no module defines its own. The
values are those of the Rust core (``astrosins_core::math``: ``RAD_PER_ARCSEC = 1/206264.806…``,
``RAD_PER_DEG = π/180``), so a value converted on either side is the same double.
"""

from __future__ import annotations

import math

#: Radians per arcsecond (π / 180 / 3600).
RAD_PER_ARCSEC: float = math.pi / 180.0 / 3600.0
#: Arcseconds per radian (180 · 3600 / π = 206264.806…).
ARCSEC_PER_RAD: float = 180.0 * 3600.0 / math.pi
#: Radians per degree (π / 180; ``math.radians(x) == x * RAD_PER_DEG``).
RAD_PER_DEG: float = math.pi / 180.0
#: Degrees per radian (180 / π).
DEG_PER_RAD: float = 180.0 / math.pi

# A value converted to SI and back (x · a · b with a · b = 1) can differ from x by an ulp or two;
# configuration defaults are short decimals, and 15 significant digits recover them exactly.
_DEFAULT_DIGITS = 15


def from_si(value_si: float, factor: float) -> float:
    """A default given in SI (by the Rust core) in a user unit: ``value_si * factor`` rounded to 15
    significant digits, so 0.5 °/s stays 0.5 and not 0.49999999999999994 after the round trip."""
    x = value_si * factor
    return float(f"{x:.{_DEFAULT_DIGITS}g}") if math.isfinite(x) else x
