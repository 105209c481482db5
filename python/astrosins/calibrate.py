"""Offline calibration of the gyro scale error m and the IB/AS misalignment Δ (paper §8).

Model (paper eq. 1, DESIGN.md §2): ``ω^g_m = (1 − m) S^Δ (ω − b^g)``, ``S^Δ = C(Λ^Δ)ᵀ`` maps AS-frame
components to gyro-frame components, Δ is the rotation vector of the gyro frame G w.r.t. the AS
frame A (rad), ``b^g`` the bias in A axes.

Both sensors give rates at the AS instants through the same filter (AS quaternions, and the gyro
increments propagated to a gyro-frame attitude; MRP relative to the window centre; Savitzky–Golay
smoothing and differentiation; inverse MRP kinematics). Two estimators run side by side:

* ``"paper"``: m̂ from the ratio of moduli ``|ω̂^g| / |ω̂^a − b̂|`` and Λ̂^Δ from QUEST on the unit
  vectors over the fast samples, alternating with a bias estimate from the slow samples that uses
  the current (m̂, Δ̂);
* ``"joint"``: linear least squares ``ω̂^g = M ω̂^a + c`` over all samples, ``M = (1 − m) S^Δ``,
  ``c = −M b^g``, with 1σ uncertainties (white-noise LS covariance scaled by the residual variance,
  and a Newey–West sandwich allowing for the filter-window correlation); m and Δ from the polar
  decomposition of M, whose non-orthogonal part is reported;
* ``"rigid"`` (default): the same least squares with M constrained to ``(1 − m) S^Δ`` (m, Δ and a
  piecewise-linear bias, Gauss–Newton from the paper's estimate), weighted by the sensor noise learned
  from the same telemetry (:mod:`astrosins.characterize`; or given, :class:`RateNoiseModel`) with the
  correlation of the SG-differentiated noise; its 1σ and ``covariance_m_delta`` come from that model,
  and ``crb`` is the Cramér–Rao bound of the pass (docs/calibration.md). With an anisotropic rate
  spread the linear estimator's five non-orthogonal degrees of freedom make it noisier.

When the data cannot determine the calibration :class:`CalibrationUnobservable` is raised, naming
the parameters. The JSON file (DESIGN.md §3) holds ``scale_error``, ``misalignment_rad``,
``misalignment_quaternion`` (scalar first) and the statistics.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from astrosins import _native, attitude, timetags
from astrosins.calibrate_noise import RateNoiseModel
from astrosins.io import TelemetryError, atomic_path, check_input_file, read_text
from astrosins.telemetry import Calibration, GyroData, SensorNoise, StarData
from astrosins.units import ARCSEC_PER_RAD, RAD_PER_DEG
from astrosins.validate import checked_inputs

# "rigid" (the default) is the joint least squares of (m, Δ, b) of eq. (1); "joint" the linear least
# squares of M = (1 − m)S^Δ and c = −M b; "paper" the modulus ratio and QUEST of §8.
METHODS = ("rigid", "joint", "paper")
# How the rigid fit weighs its samples: "correlated" (the default: the learned noise with the
# correlation of the SG-differentiated rates), "per_sample" (each sample's own variance), "local"
# (the local robust scale of the residuals), "uniform".
WEIGHTINGS = ("correlated", "per_sample", "local", "uniform")
MODEL_WEIGHTINGS = ("correlated", "per_sample")
FORMAT = "astrosins-calibration/1"
# A calibration file is refused beyond these: the gyros and star trackers astrosins is for (FOG, RLG
# or HRG units of an Earth-observation satellite) have scale errors of 1e-5..1e-3 and mounting
# misalignments of arcseconds to arcminutes; 1 % or 1° is far outside, a wrong file or a wrong unit
# (a misalignment in arcsec read as rad), and an estimator run with it would be wrong without a word.
MAX_PLAUSIBLE_SCALE_ERROR = 0.01
MAX_PLAUSIBLE_MISALIGNMENT_RAD = math.radians(1.0)
# Consecutive gyro rows more than this many Tq apart are lost increments; the calibration integrates
# every increment (astrosins-calib alignment.rs, MAX_GYRO_STEP_FACTOR), so it refuses a gap.
GYRO_GAP_FACTOR = 1.5
# The stored quaternion and rotation vector must describe one rotation: 1e-9 rad (2e-4 arcsec)
# is far below any calibration accuracy and far above the rounding of 17-digit JSON numbers.
QUAT_CONSISTENCY_TOL_RAD = 1e-9
# Same tolerance as astrosins.io for a unit quaternion read from a file.
QUAT_NORM_TOL = 1e-6


@dataclass(frozen=True)
class CalibrationConfig:
    """Settings of the calibration (defaults: DESIGN.md §7 and docs/calibration.md).

    ``sg_half_window``/``sg_order``: Savitzky–Golay window of 2h + 1 AS samples and polynomial degree;
    ``min_rate_deg_s``: fast samples (paper estimator); ``bias_max_rate_deg_s``: slow samples (bias);
    ``iterations``: bias ↔ (m, Δ) alternations at most; ``min_rate_spread_deg_s``: observability
    threshold on the RMS rate spread per direction; ``gyro_rate``: ``"same_filter"`` (the method) or
    ``"increment_mean"`` (plain mean of the increments over To, for comparison only: biased);
    ``weighting``: one of :data:`WEIGHTINGS` (docs/calibration.md measures each);
    ``bias_knot_spacing_s``: knots of the bias random walk of the noise-weighted fit (0: a constant
    bias; the walk's K comes with the noise, or is learned from the pass)."""

    sg_half_window: int = 6
    sg_order: int = 5
    min_rate_deg_s: float = 1.0
    bias_max_rate_deg_s: float = 0.6
    iterations: int = 10
    min_rate_spread_deg_s: float = 0.05
    gyro_rate: str = "same_filter"
    weighting: str = "correlated"
    bias_knot_spacing_s: float = 10.0


class CalibrationUnobservable(ValueError):
    """The data do not determine the calibration; ``parameters`` names what is unobservable."""

    def __init__(self, method: str, parameters: list[str], message: str) -> None:
        super().__init__(f"calibration ({method}): {message}")
        self.method = method
        self.parameters = parameters


class CalibrationFileError(ValueError):
    """A calibration JSON file that cannot be used; the message names the file and the key."""


class CalibrationInputError(ValueError):
    """Telemetry the calibration cannot use; ``stream`` (``"gyro"`` or ``"star"``) and the 1-based
    ``row`` say where, so a caller that knows the file prefixes it (``f"{path}: {exc}"``)."""

    def __init__(self, stream: str, row: int, message: str) -> None:
        super().__init__(f"{stream} row {row} {message}")
        self.stream, self.row = stream, row


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, (np.integer, bool, int)):
        return x if isinstance(x, bool) else int(x)
    return x


def _single_stream(star: StarData) -> None:
    heads = np.unique(star.head)
    if len(heads) > 1:
        raise ValueError(
            f"star data mix heads {heads.tolist()}: calibrate needs the combined AS quaternion (head −1) "
            "or a single head's stream"
        )


def _check_no_gap(gyro: GyroData) -> None:
    """Refuses lost increments here, with a 1-based row (the core names a 0-based one)."""
    dt = np.diff(gyro.t)
    tq = float(np.median(dt))
    gaps = np.nonzero(dt > GYRO_GAP_FACTOR * tq)[0]
    if len(gaps):
        k = int(gaps[0]) + 1
        raise CalibrationInputError(
            "gyro",
            k + 1,
            f"(t = {gyro.t[k]:.6f} s) follows t = {gyro.t[k - 1]:.6f} s: a gap in the increments (Tq = {tq:.6f} s); "
            "the calibration integrates every increment and cannot bridge missing ones",
        )


def _native_report(
    gyro: GyroData, star: StarData, cfg: CalibrationConfig, weighting: str, noise: RateNoiseModel | None
):
    return _native.calibrate_gyro(
        np.ascontiguousarray(gyro.t, dtype=np.float64),
        np.ascontiguousarray(gyro.dtheta, dtype=np.float64),
        np.ascontiguousarray(star.t, dtype=np.float64),
        np.ascontiguousarray(star.q, dtype=np.float64),
        np.ascontiguousarray(star.valid, dtype=np.float64),
        sg_half_window=cfg.sg_half_window,
        sg_order=cfg.sg_order,
        min_rate_rad_s=cfg.min_rate_deg_s * RAD_PER_DEG,
        bias_max_rate_rad_s=cfg.bias_max_rate_deg_s * RAD_PER_DEG,
        iterations=cfg.iterations,
        min_rate_spread_rad_s=cfg.min_rate_spread_deg_s * RAD_PER_DEG,
        gyro_rate=cfg.gyro_rate,
        weighting=weighting,
        bias_knot_spacing_s=cfg.bias_knot_spacing_s,
        **(noise.native_kwargs() if noise is not None else {}),
    )


def calibrate_report(
    gyro: GyroData,
    star: StarData,
    config: CalibrationConfig | None = None,
    noise: RateNoiseModel | SensorNoise | None = None,
) -> dict[str, Any]:
    """The three estimators, the rate series and the observability analysis as the native dicts
    (``rates``, ``observability``, ``paper``, ``joint``, ``rigid``, ``config``) and ``noise`` (the
    :class:`RateNoiseModel` used, or None). The noise-model weightings learn the noise from the same
    telemetry unless ``noise`` is given (a first, uniformly weighted fit calibrates the gyro for it);
    with another weighting a given ``noise`` adds the Cramér–Rao bound. Bad input raises ValueError."""
    gyro, star, _ = checked_inputs(gyro, star)
    cfg = config or CalibrationConfig()
    if cfg.weighting not in WEIGHTINGS:
        raise ValueError(f"unknown weighting {cfg.weighting!r} (choose from {', '.join(WEIGHTINGS)})")
    _single_stream(star)
    _check_no_gap(gyro)
    model = RateNoiseModel.from_sensor_noise(noise) if isinstance(noise, SensorNoise) else noise
    if model is None and cfg.weighting in MODEL_WEIGHTINGS:
        first = _native_report(gyro, star, cfg, "uniform", None)
        r = first["rigid"]
        if "error" in r:
            first["noise"] = None
            return first
        model = RateNoiseModel.learned(gyro, star, Calibration(float(r["scale_error"]), tuple(r["misalignment_rad"])))
    rep = _native_report(gyro, star, cfg, cfg.weighting, model)
    rep["noise"] = None if model is None else asdict(model)
    return rep


def calibrate(
    gyro: GyroData,
    star: StarData,
    *,
    method: str = "rigid",
    config: CalibrationConfig | None = None,
    noise: RateNoiseModel | SensorNoise | None = None,
) -> Calibration:
    """Estimates m and Δ from gyro increments and AS quaternions.

    ``method``: ``"rigid"`` (joint least squares of m, Δ, b; the default), ``"joint"`` (linear least
    squares of M and c) or ``"paper"`` (modulus ratio and QUEST); ``noise``: the sensor noise for the
    weighting (default: learned from the same telemetry). ``stats`` of the result hold: ``method``,
    ``sample_count``, ``residual_rms_rad_s``, ``scale_error_sigma``, ``misalignment_sigma_rad`` (the
    reported 1σ: rigid, from the noise model, ``sigma_source``; paper and joint, Newey–West),
    ``covariance_m_delta`` (rigid: of m, Δx, Δy, Δz), ``crb`` (the Cramér–Rao bound of the pass, 1σ),
    ``noise`` (the model used), ``bias_rad_s``, ``paper``, ``joint`` and ``rigid`` (each estimator's
    full result, or its ``error``), ``observability``, ``config``, ``outliers_rejected`` and
    ``outlier_times_s`` (rate samples dropped by the screening). Raises
    :class:`CalibrationUnobservable` when the chosen estimator cannot be determined from the data."""
    if method not in METHODS:
        raise ValueError(f"unknown calibration method {method!r} (choose from {', '.join(METHODS)})")
    cfg = config or CalibrationConfig()
    gyro, star, _ = checked_inputs(gyro, star)
    _single_stream(star)
    _check_no_gap(gyro)
    warnings: list[str] = []
    offset = timetags.star_time_offset(gyro, star)
    if offset is not None and offset["significant"]:
        # The AS rates would lag the gyro's by it: ω(t + δ) − ω(t) ≈ ω̇δ reads as misalignment.
        star = star.shifted(float(offset["offset_s"]))
        warnings.append(
            f"star time tags offset from the gyro clock by {offset['offset_s'] * 1e3:+.3g} ms "
            f"(± {offset['offset_sigma_s'] * 1e3:.2g}): added to the tags before the fit"
        )
    rep = calibrate_report(gyro, star, cfg, noise)
    chosen = rep[method]
    if "error" in chosen:
        raise CalibrationUnobservable(method, list(chosen.get("unobservable", [])), str(chosen["error"]))
    stats: dict[str, Any] = {
        "method": method,
        "sample_count": int(chosen["samples"]),
        "residual_rms_rad_s": list(chosen["residual_rms_rad_s"]),
        "scale_error_sigma": float(chosen["scale_error_sigma"]),
        "misalignment_sigma_rad": list(chosen["misalignment_sigma_rad"]),
        "bias_rad_s": list(chosen["bias_rad_s"]),
    }
    if "scale_error_sigma_corr" in chosen:  # paper, joint: the Newey–West figures are the reported ones
        stats["scale_error_sigma"] = float(chosen["scale_error_sigma_corr"])
        stats["misalignment_sigma_rad"] = list(chosen["misalignment_sigma_corr_rad"])
    if method in ("joint", "rigid"):
        stats["bias_sigma_rad_s"] = list(chosen["bias_sigma_rad_s"])
    if method == "joint":
        stats["nonorthogonal_max"] = float(chosen["nonorthogonal_max"])
    if method == "rigid":
        stats["sigma_source"] = chosen["sigma_source"]
        stats["covariance_m_delta"] = _jsonable(chosen["covariance_m_delta"])
        stats["noise_chi2_per_dof"] = chosen["noise_chi2_per_dof"]
        stats["bias_rrw_rad_s_rt_s"] = chosen["bias_rrw_rad_s_rt_s"]
    stats["crb"] = crb_sigmas(rep["rigid"])
    stats["noise"] = _jsonable(rep["noise"])
    for m in METHODS:
        stats[m] = _jsonable(rep[m])
    stats["observability"] = _jsonable(rep["observability"])
    stats["config"] = asdict(cfg)
    stats["outliers_rejected"] = len(rep["rates"]["rejected_t"])
    stats["outlier_times_s"] = [float(t) for t in rep["rates"]["rejected_t"]]
    for key in ("gyro_spikes", "gyro_saturated", "saturated_excluded", "star_jumps", "jump_excluded"):
        stats[key] = int(rep["rates"][key])
    stats["star_time_offset_s"] = float(offset["offset_s"]) if offset is not None and offset["significant"] else 0.0
    if stats["saturated_excluded"]:
        warnings.append(
            f"{stats['gyro_saturated']} saturated gyro increments: {stats['saturated_excluded']} rate samples "
            "around them left out (the fast motion there is not measured); m and Δ are less accurate"
        )
    if stats["star_jumps"]:
        warnings.append(
            f"{stats['star_jumps']} jumps of the star attitude against the gyro (misidentified samples or gross "
            f"outliers): {stats['jump_excluded']} rate samples around them left out"
        )
    if stats["gyro_spikes"]:
        warnings.append(f"{stats['gyro_spikes']} gyro spikes replaced by the line through their neighbours")
    jitter = float((rep.get("noise") or {}).get("star_time_sigma_s", 0.0))
    if jitter > 0.0:
        warnings.append(
            f"star time tags jitter by σ_t ≈ {jitter * 1e3:.3g} ms (learned from the star residuals along the "
            "body rate): not in the fit's noise model, so m and Δ are less accurate than their σ says — check "
            "the tracker's time stamping"
        )
    stats["warnings"] = warnings
    d = chosen["misalignment_rad"]
    return Calibration(float(chosen["scale_error"]), (float(d[0]), float(d[1]), float(d[2])), stats)


def crb_sigmas(rigid: dict[str, Any]) -> dict[str, Any] | None:
    """The Cramér–Rao bound of the pass as 1σ: ``{"constant_bias" | "bias_random_walk": {"scale_error",
    "misalignment_rad"}}`` (None without a noise model)."""
    crb = rigid.get("crb")
    if not crb:
        return None
    out: dict[str, Any] = {}
    for key in ("constant_bias", "bias_random_walk"):
        sd = np.sqrt(np.maximum(np.diag(np.asarray(crb[key], dtype=np.float64)), 0.0))
        out[key] = {"scale_error": float(sd[0]), "misalignment_rad": [float(x) for x in sd[1:4]]}
    return out


def misalignment_quaternion(cal: Calibration) -> np.ndarray:
    """Λ^Δ (scalar first, scalar ≥ 0) of the rotation vector Δ; ``S^Δ = C(Λ^Δ)ᵀ``."""
    q = attitude.from_rotvec(np.asarray(cal.misalignment_rad, dtype=np.float64))
    return np.asarray(q if q[0] >= 0 else -q, dtype=np.float64)


def calibration_to_dict(cal: Calibration) -> dict[str, Any]:
    """The JSON layout of DESIGN.md §3."""
    stats = _jsonable(dict(cal.stats))
    return {
        "format": FORMAT,
        "scale_error": float(cal.scale_error),
        "misalignment_rad": [float(x) for x in cal.misalignment_rad],
        "misalignment_quaternion": [float(x) for x in misalignment_quaternion(cal)],
        "misalignment_arcsec": [float(x) * ARCSEC_PER_RAD for x in cal.misalignment_rad],
        "sample_count": stats.get("sample_count"),
        "residual_rms_rad_s": stats.get("residual_rms_rad_s"),
        "stats": stats,
    }


def check_plausible(cal: Calibration, where: str = "calibration") -> None:
    """Refuses |m| > :data:`MAX_PLAUSIBLE_SCALE_ERROR` or |Δ| > :data:`MAX_PLAUSIBLE_MISALIGNMENT_RAD`
    (:class:`CalibrationFileError` naming the key and the value)."""
    m = float(cal.scale_error)
    if not abs(m) <= MAX_PLAUSIBLE_SCALE_ERROR:
        raise CalibrationFileError(
            f"{where}: key 'scale_error': m = {m:.6g} ({100 * m:.4g} %) is beyond the plausible "
            f"±{100 * MAX_PLAUSIBLE_SCALE_ERROR:g} % (a gyro scale error is 1e-5..1e-3)"
        )
    d = np.asarray(cal.misalignment_rad, dtype=np.float64)
    norm = float(np.linalg.norm(d))
    if not norm <= MAX_PLAUSIBLE_MISALIGNMENT_RAD:
        raise CalibrationFileError(
            f"{where}: key 'misalignment_rad': {d.tolist()} (|Δ| = {math.degrees(norm):.6g}° = "
            f"{norm * ARCSEC_PER_RAD:.6g} arcsec) is beyond the plausible "
            f"{math.degrees(MAX_PLAUSIBLE_MISALIGNMENT_RAD):g}° (a mounting misalignment is arcseconds to "
            "arcminutes; radians expected)"
        )


def write_calibration_json(path: str | Path, cal: Calibration) -> None:
    """Writes the calibration JSON atomically (temporary file in the same directory, then rename).
    A calibration that :func:`read_calibration_json` would refuse (:func:`check_plausible`) is not written."""
    check_plausible(cal, f"{path}: not written")

    text = json.dumps(calibration_to_dict(cal), indent=2, allow_nan=False)
    with atomic_path(path) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")


def _numbers(path: Path, doc: dict[str, Any], key: str, n: int) -> list[float]:
    if key not in doc:
        raise CalibrationFileError(f"{path}: missing key {key!r}")
    v = doc[key]
    ok = isinstance(v, list) and len(v) == n and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
    if not ok:
        raise CalibrationFileError(f"{path}: key {key!r}: expected a list of {n} numbers, got {v!r}")
    out = [float(x) for x in v]
    if not all(math.isfinite(x) for x in out):
        raise CalibrationFileError(f"{path}: key {key!r}: non-finite value in {v!r}")
    return out


def read_calibration_json(path: str | Path) -> Calibration:
    """Reads and validates a calibration JSON; errors name the file and the key."""
    path = check_input_file(path)
    try:
        doc = json.loads(read_text(path))
    except TelemetryError as exc:  # not UTF-8 text: names the byte offset
        raise CalibrationFileError(str(exc)) from None
    except json.JSONDecodeError as exc:
        raise CalibrationFileError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise CalibrationFileError(f"{path}: expected a JSON object at the top level")
    if "scale_error" not in doc:
        raise CalibrationFileError(f"{path}: missing key 'scale_error'")
    m = doc["scale_error"]
    if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(float(m)):
        raise CalibrationFileError(f"{path}: key 'scale_error': expected a finite number, got {m!r}")
    d = _numbers(path, doc, "misalignment_rad", 3)
    cal = Calibration(float(m), (d[0], d[1], d[2]), dict(doc.get("stats", {})))
    check_plausible(cal, str(path))
    if "misalignment_quaternion" in doc:
        q = np.array(_numbers(path, doc, "misalignment_quaternion", 4))
        if abs(float(np.linalg.norm(q)) - 1.0) > QUAT_NORM_TOL:
            raise CalibrationFileError(f"{path}: key 'misalignment_quaternion': norm {np.linalg.norm(q):.9f} is not 1")
        err = attitude.attitude_error(misalignment_quaternion(cal), q / np.linalg.norm(q))
        if float(np.linalg.norm(err)) > QUAT_CONSISTENCY_TOL_RAD:
            raise CalibrationFileError(
                f"{path}: key 'misalignment_quaternion' disagrees with 'misalignment_rad' by "
                f"{np.linalg.norm(err) * ARCSEC_PER_RAD:.3g} arcsec"
            )
    return cal


def noise_lines(cal: Calibration) -> list[str]:
    """Human lines on the rigid fit's noise model, its check and the Cramér–Rao bound of the pass."""
    st = cal.stats
    noise = st.get("noise")
    if not noise or st.get("sigma_source") != "noise_model":
        return ["1σ of the rigid fit: Newey–West from the data (no noise model)"]
    k = st.get("bias_rrw_rad_s_rt_s")
    walk = "constant bias" if not k else f"bias random walk {k * ARCSEC_PER_RAD:.2g}″/s/√s"
    lines = [
        f"rigid fit weighted by the sensor noise ({noise['source']}), {walk}; 1σ from that model; "
        f"whitened residuals χ²/dof = {st['noise_chi2_per_dof']:.3f} (1 when the model holds)"
    ]
    crb = st.get("crb")
    if crb:
        b = crb["bias_random_walk"]
        d = ", ".join(f"{x * ARCSEC_PER_RAD:.3f}" for x in b["misalignment_rad"])
        lines.append(f"Cramér–Rao bound of the pass: m ± {b['scale_error'] * 1e6:.2f} ppm, Δ ± ({d})″")
    return lines


def summary_rows(cal: Calibration) -> list[tuple[str, ...]]:
    """Rows (quantity, then one cell per estimator of :data:`METHODS`) for a human report: m in ppm
    and %, Δ in arcsec with 1σ (window-correlated where the estimator has it), b̂ in arcsec/s."""
    rows: list[tuple[str, ...]] = []
    ests = {k: cal.stats.get(k, {}) for k in METHODS}

    def cell(e: dict[str, Any], what: str) -> str:
        if "error" in e:
            return "unobservable" if what == "m_ppm" else "-"
        if what == "m_ppm":
            s = e.get("scale_error_sigma_corr", e.get("scale_error_sigma", math.nan))
            return f"{1e6 * e['scale_error']:.2f} ± {1e6 * s:.2f}"
        if what == "m_pct":
            return f"{100 * e['scale_error']:.5f}"
        if what.startswith("d"):
            i = "xyz".index(what[1])
            sig = e.get("misalignment_sigma_corr_rad", e.get("misalignment_sigma_rad", [math.nan] * 3))
            return f"{e['misalignment_rad'][i] * ARCSEC_PER_RAD:.3f} ± {sig[i] * ARCSEC_PER_RAD:.3f}"
        if what.startswith("b"):
            i = "xyz".index(what[1])
            return f"{e['bias_rad_s'][i] * ARCSEC_PER_RAD:.4f}"
        if what == "n":
            return str(e["samples"])
        if what == "res":
            return f"{np.linalg.norm(e['residual_rms_rad_s']) * ARCSEC_PER_RAD:.4f}"
        return ""

    for what, label in [
        ("m_ppm", "m [ppm] ± 1σ"),
        ("m_pct", "m [%]"),
        ("dx", "Δx [arcsec] ± 1σ"),
        ("dy", "Δy [arcsec] ± 1σ"),
        ("dz", "Δz [arcsec] ± 1σ"),
        ("bx", "b̂x [arcsec/s]"),
        ("by", "b̂y [arcsec/s]"),
        ("bz", "b̂z [arcsec/s]"),
        ("n", "samples"),
        ("res", "residual RMS [arcsec/s]"),
    ]:
        rows.append((label, *(cell(ests[m], what) for m in METHODS)))
    return rows
