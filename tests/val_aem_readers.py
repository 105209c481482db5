"""Validation of the AEM export with independent readers from PyPI (test-only dependencies):
ccsds-ndm-py 0.0.9 (Rust core; reads 504.0-B-2, version 2.0) and ccsds-ndm 3.1.1 (pure Python;
reads 504.0-B-1, version 1.0). Every file written is parsed by the reader of its version and must
agree with the estimate: quaternions to float precision, rates, and record times to ≤ 1 µs (the
labels the reader returns are turned into elapsed seconds from published offsets, ut_aem_support).
The rotation direction is checked geometrically on a known +90° turn about z.

Both packages install the import package ``ccsds_ndm``; the 2.0 reader is its compiled submodule
``ccsds_ndm.ccsds_ndm``, the 1.0 reader ``ccsds_ndm.ndm_io`` (either install order works).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import ccsds_ndm.ccsds_ndm as ccsds_ndm_py  # the dev extra: a missing reader fails, it is not skipped
import numpy as np
import pytest
from ccsds_ndm import ndm_io

from astrosins import aem, aemtime
from astrosins.telemetry import EstimateData
from ut_aem_support import ccsds_attitude_matrix, elapsed, estimate, tai_seconds, turn_about_z

# Written with 17 decimals, parsed to the nearest double by each reader: one rounding of ~1e-17,
# and the unit-norm quaternion itself carries ≤ 2 ulp (≈ 2.2e-16) of rounding.
QUAT_TOL = 2.3e-16
RATE_TOL_DEG_S = 1e-15  # 15 decimals of deg/s
TIME_TOL_S = 1e-6  # the requirement (labels carry 1 ns)


def _read_v2(path: Path) -> tuple[list[str], np.ndarray, np.ndarray | None, dict[str, object]]:
    """(epoch labels, q scalar first, rates deg/s or None, metadata) as ccsds-ndm-py reads them."""
    seg = ccsds_ndm_py.Aem.from_file(str(path)).segments[0]
    m, d = seg.metadata, seg.data
    values = np.asarray(d.attitude_states_numpy, dtype=np.float64)
    q = values[:, [3, 0, 1, 2]]  # the 2.0 data line is Q1 Q2 Q3 QC
    meta = {"type": m.attitude_type, "ts": m.time_system, "a": m.ref_frame_a, "b": m.ref_frame_b,
            "angvel_frame": m.angvel_frame, "method": m.interpolation_method, "degree": m.interpolation_degree,
            "start": m.start_time, "stop": m.stop_time, "object_id": m.object_id, "center": m.center_name}  # fmt: skip
    return list(d.attitude_states_epochs), q, values[:, 4:7] if values.shape[1] == 7 else None, meta


def _read_v1(path: Path) -> tuple[list[str], np.ndarray, np.ndarray | None, dict[str, object]]:
    """The same as ccsds-ndm reads a version 1.0 file (its model names QC and Q1..Q3 explicitly)."""
    seg = ndm_io.NdmIo().from_path(path).body.segment[0]
    m = seg.metadata
    labels, q, w = [], [], []
    for state in seg.data.attitude_state:
        s = state.quaternion_state or state.quaternion_euler_rate
        labels.append(s.epoch)
        q.append([s.quaternion.qc, s.quaternion.q1, s.quaternion.q2, s.quaternion.q3])
        rates = getattr(s, "rotation_rates", None)
        if rates is not None:
            w.append([rates.rotation1.value, rates.rotation2.value, rates.rotation3.value])
    meta = {"type": m.attitude_type.value, "ts": m.time_system.value, "a": m.ref_frame_a, "b": m.ref_frame_b,
            "dir": m.attitude_dir.value, "rate_frame": m.rate_frame.value if m.rate_frame else None,
            "start": m.start_time, "stop": m.stop_time}  # fmt: skip
    return labels, np.array(q), np.array(w) if w else None, meta


def _check(path: Path, est: EstimateData, version: int, kind: str, time_system: str) -> np.ndarray:
    labels, q, w, meta = (_read_v2 if version == 2 else _read_v1)(path)
    assert meta["ts"] == time_system and meta["a"] == "EME2000" and meta["b"] == "SC_BODY_1"
    assert meta["start"] == labels[0] and meta["stop"] == labels[-1]
    np.testing.assert_allclose(q, aem.hemisphere_continuous(est.q), atol=QUAT_TOL, rtol=0)
    # Absolute: the first record is the estimate's epoch (UTC) + t[0]; then every record's elapsed time.
    first = tai_seconds(labels[0], time_system) - tai_seconds(est.epoch.removesuffix("Z"), "UTC")
    assert first == pytest.approx(est.t[0], abs=TIME_TOL_S)
    np.testing.assert_allclose(elapsed(labels, time_system) + est.t[0], est.t, atol=TIME_TOL_S, rtol=0)
    if kind == "QUATERNION/ANGVEL":
        assert w is not None
        np.testing.assert_allclose(w, np.rad2deg(est.omega), atol=RATE_TOL_DEG_S, rtol=0)
        assert meta["type"] == "QUATERNION/ANGVEL" and meta["angvel_frame"] == "SC_BODY_1"
    else:
        assert w is None
    if version == 1:
        assert meta["dir"] == "A2B"
    return q


@pytest.mark.parametrize(("version", "kind"), [(2, "QUATERNION"), (2, "QUATERNION/ANGVEL"), (1, "QUATERNION")])
@pytest.mark.parametrize("time_system", aemtime.TIME_SYSTEMS)
@pytest.mark.parametrize("form", aemtime.EPOCH_FORMS)
def test_every_file_reads_right(
    tmp_path: Path, rng: np.random.Generator, version: int, kind: str, time_system: str, form: str
) -> None:
    # Across the 2016-12-31 leap second, with sign flips in the estimate's quaternions.
    est = estimate(rng, n=120, dt_s=0.1, epoch="2016-12-31T23:59:55Z")
    path = tmp_path / "x.aem"
    aem.write_aem(path, est, version=version, attitude_type=kind, time_system=time_system, epoch_form=form)
    _check(path, est, version, kind, time_system)


def test_metadata_reaches_the_reader(tmp_path: Path, rng: np.random.Generator) -> None:
    path = tmp_path / "m.aem"
    est = estimate(rng, epoch="2026-001T00:00:00Z")
    aem.write_aem(path, est, object_id="2026-001A", center_name="MOON", interpolation_method="lagrange",
                  interpolation_degree=5)  # fmt: skip
    meta = _read_v2(path)[3]
    assert (meta["object_id"], meta["center"], meta["method"], meta["degree"]) == ("2026-001A", "MOON", "LAGRANGE", 5)


def test_leap_second_in_the_readers(tmp_path: Path, rng: np.random.Generator) -> None:
    # --epoch 2016-12-31T23:58:00 UTC, 240 s at 4 Hz: the records' elapsed times are the estimate's
    # times and the file spans 240 s (241 labelled seconds, 23:59:60 included; Bulletin C 52).
    est = estimate(rng, n=961, dt_s=0.25)
    for version, reader in ((2, _read_v2), (1, _read_v1)):
        path = tmp_path / f"leap{version}.aem"
        aem.write_aem(path, est, epoch="2016-12-31T23:58:00", version=version)
        labels = reader(path)[0]
        span = elapsed(labels, "UTC")
        np.testing.assert_allclose(span, est.t, atol=TIME_TOL_S, rtol=0)
        assert span[-1] == pytest.approx(240.0, abs=TIME_TOL_S)
        assert "2016-12-31T23:59:60.000000000" in labels and labels[-1] == "2017-01-01T00:01:59.000000000"


@pytest.mark.parametrize("version", [1, 2])
def test_plus_90_degrees_about_z(tmp_path: Path, version: int) -> None:
    # The body turns +90° about z: at the end its x axis is the inertial y axis, its y axis the
    # inertial −x. Applying the standard's A(q) (A into B) to the numbers the reader returns must
    # carry inertial components into those body components; the rate is +11.25 °/s about body z.
    est = turn_about_z(n=9, angle_deg=90.0, duration_s=8.0)
    path = tmp_path / "turn.aem"
    aem.write_aem(path, est, version=version, attitude_type="QUATERNION/ANGVEL" if version == 2 else "QUATERNION")
    _, q, w, _ = (_read_v2 if version == 2 else _read_v1)(path)
    a_end = ccsds_attitude_matrix(q[-1, 1], q[-1, 2], q[-1, 3], q[-1, 0])
    np.testing.assert_allclose(a_end @ [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(a_end @ [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], atol=1e-15)
    a_mid = ccsds_attitude_matrix(q[4, 1], q[4, 2], q[4, 3], q[4, 0])  # +45° half-way
    np.testing.assert_allclose(a_mid @ [1.0, 1.0, 0.0] / np.sqrt(2.0), [1.0, 0.0, 0.0], atol=1e-15)
    if version == 2:  # ANGVEL: ω of B relative to A in B (ANGVEL_FRAME) axes, deg/s
        assert w is not None
        np.testing.assert_allclose(w, np.tile([0.0, 0.0, 11.25], (9, 1)), atol=1e-13)


def test_demo_aem_reads_right(tmp_path: Path) -> None:
    # The demo's export path (scenario epoch, QUATERNION/ANGVEL) on a short SINS run of the paper's scenario.
    from astrosins import simulate, sins
    from astrosins.config import noise_from_telemetry

    tel = simulate.simulate(None, seed=3)
    est = sins.run_sins(tel.gyro, tel.star, noise=noise_from_telemetry(tel))
    path = tmp_path / "sins.aem"
    assert tel.meta.epoch == "2010-09-01T00:00:00Z"
    est = replace(est, epoch=str(tel.meta.epoch))
    aem.write_aem(path, est, attitude_type="QUATERNION/ANGVEL")
    _check(path, est, 2, "QUATERNION/ANGVEL", "UTC")
    labels = _read_v2(path)[0]
    assert labels[0] == "2010-09-01T00:00:00.000000000" and est.t[0] == 0.0
