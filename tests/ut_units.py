"""astrosins.units: the factors against the standard library's own conversions, and the rounding
of defaults converted back from SI."""

from __future__ import annotations

import math

import pytest

from astrosins.units import ARCSEC_PER_RAD, DEG_PER_RAD, RAD_PER_ARCSEC, RAD_PER_DEG, from_si

# One ulp of the factors: math.radians / math.degrees use the same π.
FACTOR_REL_TOL = 1e-15


def test_factors_say_their_direction() -> None:
    assert math.radians(1.0 / 3600.0) == pytest.approx(RAD_PER_ARCSEC, rel=FACTOR_REL_TOL)
    assert math.degrees(1.0) * 3600.0 == pytest.approx(ARCSEC_PER_RAD, rel=FACTOR_REL_TOL)
    assert math.radians(1.0) == RAD_PER_DEG
    assert math.degrees(1.0) == pytest.approx(DEG_PER_RAD, rel=FACTOR_REL_TOL)
    assert RAD_PER_ARCSEC * ARCSEC_PER_RAD == pytest.approx(1.0, rel=FACTOR_REL_TOL)
    assert ARCSEC_PER_RAD == pytest.approx(206264.806247, abs=1e-6)  # 648000/π


@pytest.mark.parametrize("value", [0.5, 5.0, 10.0, 3600.0, 0.33, 0.013, 1e-4, 16.27, 0.0])
@pytest.mark.parametrize("to_si", [RAD_PER_ARCSEC, RAD_PER_DEG])
def test_from_si_recovers_short_decimals(value: float, to_si: float) -> None:
    assert from_si(value * to_si, 1.0 / to_si) == value


def test_from_si_keeps_infinity() -> None:
    assert from_si(math.inf, DEG_PER_RAD) == math.inf
