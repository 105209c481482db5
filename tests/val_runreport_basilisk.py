"""The run report on telemetry from another simulator (Basilisk, tests/independent/): a 2″ star
tracker read with the paper's 0.33″ defaults — the case where the estimators were wrong without a
word (SINS 42″, MEKF 47″ route attitude RMS, most star samples rejected) — must warn of the
rejections and name the star tracker with the noise the telemetry suggests; with the noise learned
from the same telemetry the report is silent.
"""

from __future__ import annotations

import re

import pytest

from astrosins import characterize, estimate
from astrosins.config import EstimatorConfig
from independent import basilisk_telemetry as bt
from independent.basilisk_scenario import BasiliskScenario

pytestmark = pytest.mark.slow

#: The suggested σ within this of the tracker's configured 2″ (the learned σ's own interval at
#: ~1200 samples is ≈ ±3 %; Basilisk's jitter and gyro noise add to the residual).
SUGGESTED_TOL = 0.1


@pytest.fixture(scope="module")
def tel():  # type: ignore[no-untyped-def]
    return bt.telemetry(BasiliskScenario())


@pytest.mark.parametrize("method", ["sins", "mekf"])
def test_paper_defaults_on_a_two_arcsec_tracker_warn_and_name_it(tel, method: str) -> None:  # type: ignore[no-untyped-def]
    rep = estimate.run(method, tel.gyro, tel.star, config=EstimatorConfig()).report
    assert rep is not None
    assert any(re.search(rf"^warning: {method}: \d+ of \d+ star samples judged .* rejected", w) for w in rep.warnings)
    nis = [w for w in rep.warnings if "NIS mean" in w]
    assert len(nis) == 1, rep.warnings
    m = re.search(r"star tracker's noise used, 0\.33″, disagrees with the ([0-9.]+)″ the telemetry suggests", nis[0])
    assert m, nis[0]
    assert abs(float(m.group(1)) / 2.0 - 1.0) < SUGGESTED_TOL, nis[0]


@pytest.mark.parametrize("method", ["sins", "mekf"])
def test_learned_noise_on_the_same_telemetry_is_silent(tel, method: str) -> None:  # type: ignore[no-untyped-def]
    ch = characterize.characterize(tel.gyro, tel.star)
    conf = EstimatorConfig(noise=ch.noise, source="learned", notes=tuple(ch.warnings))
    rep = estimate.run(method, tel.gyro, tel.star, config=conf).report
    assert rep is not None and rep.warnings == (), rep.warnings
