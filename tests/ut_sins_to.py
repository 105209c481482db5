"""The SINS's AS period inferred from star files: one head, several heads sampled at the same
instants (rows of each head at every instant, the ``head`` column), heads interleaved at offsets,
invalid rows; and the SINS runs on a multi-head file instead of refusing To = 0."""

from __future__ import annotations

import numpy as np
import pytest

from astrosins import simulate
from astrosins.baselines import merge_heads
from astrosins.sins import DEFAULT_TO_S, infer_to_s, run_sins
from astrosins.telemetry import StarData

TQ = 1 / 64


def _stars(t: np.ndarray, head: np.ndarray, valid: np.ndarray | None = None) -> StarData:
    return StarData.from_arrays(t, np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1)), valid, head)


@pytest.mark.parametrize("t0", [0.0, 1e9])
def test_heads_sampled_together_give_the_period_of_their_instants(t0: float) -> None:
    inst = t0 + np.arange(200) * 0.25
    for heads in (1, 2, 3):
        t = np.repeat(inst, heads)
        star = _stars(t, np.tile(np.arange(heads), len(inst)))
        # Float time tags: within two ulp of the epoch (2.4e-7 s at 1e9 s).
        assert abs(infer_to_s(star, TQ) - 0.25) <= 2 * np.spacing(max(t0, 1.0))


def test_interleaved_heads_and_invalid_rows() -> None:
    inst = np.arange(200) * 0.25
    # Head 1 half a period after head 0: samples every 0.125 s.
    t = np.concatenate([inst, inst + 0.125])
    star = _stars(t, np.concatenate([np.zeros(200), np.ones(200)]))
    assert infer_to_s(star, TQ) == pytest.approx(0.125, abs=1e-12)
    # Invalid rows do not count; fewer than two valid instants: the default.
    valid = np.zeros(len(t))
    valid[:1] = 1
    assert infer_to_s(_stars(t, np.zeros(len(t)), valid), TQ) == DEFAULT_TO_S
    one_instant = _stars(np.full(3, 5.0), np.arange(3))
    assert infer_to_s(one_instant, TQ) == DEFAULT_TO_S


def test_sins_runs_on_a_multi_head_file() -> None:
    tel = simulate.simulate("agile", seed=2)
    star = merge_heads(tel.star_heads)  # the heads interleaved at the same instants
    assert len(np.unique(star.head)) == 2 and len(np.unique(star.t)) < len(star.t)
    est = run_sins(tel.gyro, star)
    assert len(est) > 0 and np.all(np.isfinite(est.q))
