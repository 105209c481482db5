"""Sensor noise learned from the telemetry itself, no truth needed (``astrosins characterize``).

**Gyro**: the angle random walk the estimators use is that of the white floor of the increments'
spectrum (:mod:`astrosins.white_floor`), robust to reaction-wheel jitter and motion; beside it, the
standard figure: overlapping Allan deviation of the increments per axis on octave cluster times, with
χ² confidence intervals from the equivalent degrees of freedom (NIST SP 1065 Table 5), and the
non-negative weighted fit of the IEEE Std 952-1997 Annex C terms: quantization Q, angle random walk
N, bias instability B, rate random walk K (``astrosins_calib::allan``). On a maneuvering spacecraft
the raw Allan deviation measures the motion (a rate change ω̇ adds ω̇²τ²/2), so by default the
increments are analysed with the motion removed (quadratic Savitzky–Golay over 2L + 1 increments),
whose exact effect on white and quantization noise is in the fitted basis; the short cluster times
resolve N and Q, not B and K (``static=True``: a bench recording, the raw Allan deviation and all
four terms). Where the two N disagree beyond their intervals (jitter or motion at short cluster
times), a note says so; the Allan fit's B and K (static) still give the rate random walk.

**Star tracker**: per head, the full 3×3 body-axes noise covariance from the second difference of
the star-minus-gyro residual (the gyro's share, from the Allan fit, removed; robust 5σ-equivalent
clipping), its principal axes (the largest is a head's boresight), and the growth with body rate
σ(ω) = σ0(1 + k|ω|) when the data supports it (``astrosins_calib::star_noise``).

:func:`learned_noise` returns the :class:`SensorNoise` the estimators use; :func:`characterize`
everything, with the ``warning:`` lines of the guard rails (too little data → the defaults).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from astrosins import _native, timetags
from astrosins.telemetry import F64, Calibration, GyroData, SensorNoise, StarData, Telemetry
from astrosins.white_floor import WhiteFloor, white_floor

log = logging.getLogger(__name__)

RAD_PER_ARCSEC = math.pi / 180.0 / 3600.0
#: Guard rails: below these the learned figures are not trusted and the defaults are used.
MIN_GYRO_DURATION_S = 60.0
MIN_STAR_SAMPLES = 200
#: Half-width L [increments] of the motion-removing smoother, and the largest cluster factor used
#: (L/2: the smoother then still passes ≥ 60 % of the white noise, modelled exactly). Measured on the
#: simulator's maneuvers: L = 16 with m ≤ 8 left a +1 % motion bias in N at 0.005″ per increment,
#: L = 8 with m ≤ 4 none beyond the noise (``scripts/noise_validation.py``).
MOTION_HALF = 8
MAX_FACTOR_MOTION = MOTION_HALF // 2
#: Batches of the record for the coefficients' standard errors (batch means: overlapping cluster
#: times share data, so the least-squares covariance, which takes them as independent, is too
#: narrow — by 1.5× on the simulator's passes, ``scripts/noise_validation.py``).
BATCHES = 8
#: Second differences beyond this many RMS are left out of the motion-removed Allan variance
#: (maneuver jerks the quadratic does not follow; < 1e-5 relative on Gaussian noise).
CLIP_SIGMA = 5.0
#: Fewest second differences at a cluster time of the raw (static) Allan deviation.
MIN_TERMS = 16
#: The confidence of the reported intervals (1σ-equivalent, as in SP 1065 figures).
CI_1SIGMA = 0.682689492137
TERM_NAMES = ("Q", "N", "B", "K")
AXES = "xyz"


@dataclass(frozen=True)
class NoiseTerms:
    """IEEE 952 coefficients (SI) and their 1σ from the weighted fit; a term held at 0 or not
    resolved by the cluster times analysed has ``resolved`` False.

    ``quantization_rad`` Q [rad], ``arw_rad_rt_s`` N [rad/√s], ``bias_instability_rad_s`` B [rad/s],
    ``rrw_rad_s_rt_s`` K [rad/s/√s]."""

    quantization_rad: float
    arw_rad_rt_s: float
    bias_instability_rad_s: float
    rrw_rad_s_rt_s: float
    sigma: tuple[float, float, float, float]
    resolved: tuple[bool, bool, bool, bool]
    coef: F64  # (Q², N², B², K²)
    cov: F64  # (4, 4)
    chi2: float

    def value(self, i: int) -> float:
        return (self.quantization_rad, self.arw_rad_rt_s, self.bias_instability_rad_s, self.rrw_rad_s_rt_s)[i]


@dataclass(frozen=True)
class AllanCurve:
    """One axis (or the mean of the three): ``adev_rad_s`` at ``tau_s`` with the ``lo``/``hi``
    interval (:data:`CI_1SIGMA`), the ``edf`` used, the fit and its ``model_rad_s`` at each τ."""

    axis: str
    tau_s: F64
    adev_rad_s: F64
    lo_rad_s: F64
    hi_rad_s: F64
    edf: F64
    n_clipped: F64
    fit: NoiseTerms
    model_rad_s: F64


@dataclass(frozen=True)
class GyroCharacterization:
    """The Allan curves (per axis and ``combined``) and the white ``floor`` (None: too short)."""

    tq_s: float
    duration_s: float
    motion_removed: bool
    axes: tuple[AllanCurve, AllanCurve, AllanCurve]
    combined: AllanCurve
    floor: WhiteFloor | None = None

    @property
    def arw_rad_rt_s(self) -> float:
        """The N the estimators use: the floor's, the Allan fit's without one."""
        return self.floor.arw_rad_rt_s if self.floor is not None else self.combined.fit.arw_rad_rt_s

    def terms(self) -> NoiseTerms:
        """Q², N² and their covariance for the star noise's gyro share: the floor's (Q from the
        increments' lattice), the Allan fit's without one."""
        f = self.floor
        if f is None:
            return self.combined.fit
        return _white_terms(f.quant2_rad2, f.arw_rad_rt_s, f.arw_sigma_rad_rt_s, f.arw2_var, f.scale2)

    def disagreement(self) -> str | None:
        """The note when the Allan and floor N disagree (jitter or motion), else None."""
        a = self.combined.fit
        return None if self.floor is None else self.floor.disagreement(a.arw_rad_rt_s, a.sigma[1])


@dataclass(frozen=True)
class HeadCharacterization:
    """One star stream (``head`` −1 = the combined AS quaternion): body-axes covariance, σ about
    its principal axes (ascending; the last is a head's boresight) with 1σ-equivalent intervals,
    ``q_bh`` the principal frame as a mounting quaternion (z = the noisiest axis), rate bins
    (|ω| [rad/s], σ [rad], se [rad], count), the rate gain k [1/(°/s)] with its significance, and the
    time-tag jitter σ_t [s] with the standard error of σ_t² [s²] and whether it is reported (the
    star residuals along the body rate grow as |ω|·σ_t; ``star_time.rs``), and a constant offset of
    the tags from the gyro clock [s] (add it to the tags) with its 1σ and whether it is reported
    (``star_offset.rs``)."""

    head: int
    n_samples: int
    n_triples: int
    n_clipped: int
    cov_rad2: F64
    principal_sigma_rad: F64
    principal_interval_rad: F64  # (3, 2)
    principal_edf: F64
    principal_axes: F64
    q_bh: tuple[float, float, float, float]
    rate_bins: F64
    rate_gain_per_deg_s: float
    rate_gain_sigma_per_deg_s: float
    rate_gain_significant: bool
    time_sigma_s: float = 0.0
    time_var_se_s2: float = math.inf
    time_sigma_significant: bool = False
    time_offset_s: float = 0.0
    time_offset_sigma_s: float = math.inf
    time_offset_significant: bool = False

    @property
    def sigma_per_axis_rad(self) -> float:
        """RMS per axis √(tr Σ / 3): the isotropic equivalent."""
        return float(math.sqrt(max(np.trace(self.cov_rad2), 0.0) / 3.0))

    @property
    def sigma_per_axis_edf(self) -> float:
        """EDF of tr Σ/3 from the principal variances' (Satterthwaite: 2(Σλ)²/Σ(2λ²/edf))."""
        lam = self.principal_sigma_rad**2
        den = float(np.sum(2 * lam**2 / np.maximum(self.principal_edf, 1e-300)))
        return 2 * float(np.sum(lam)) ** 2 / den if den > 0 else 0.0


@dataclass(frozen=True)
class Characterization:
    """What :func:`characterize` learned, the :class:`SensorNoise` for the estimators, the
    guard-rail ``warnings`` (each a sentence; the CLI prefixes ``warning:``) and informative
    ``notes`` (the Allan and floor N disagreeing: jitter or motion present)."""

    gyro: GyroCharacterization | None
    heads: tuple[HeadCharacterization, ...]
    noise: SensorNoise
    gyro_learned: bool
    star_learned: bool
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _terms(fit: dict[str, object], resolved_terms: tuple[bool, ...]) -> NoiseTerms:
    coef = np.asarray(fit["coef"], dtype=np.float64)
    cov = np.asarray(fit["cov"], dtype=np.float64)
    vals = np.sqrt(np.maximum(coef, 0.0))
    sig = []
    for i in range(4):
        v = float(cov[i, i])
        # σ(√c) = σ(c)/(2√c); at c = 0 the bound √σ(c) (what the data cannot exclude).
        sig.append(math.sqrt(max(v, 0.0)) / (2 * vals[i]) if vals[i] > 0 else math.sqrt(math.sqrt(max(v, 0.0))))
    res = tuple(bool(resolved_terms[i] and coef[i] > 0) for i in range(4))
    return NoiseTerms(
        float(vals[0]),
        float(vals[1]),
        float(vals[2]),
        float(vals[3]),
        (sig[0], sig[1], sig[2], sig[3]),
        (res[0], res[1], res[2], res[3]),
        coef,
        cov,
        float(fit["chi2"]),  # type: ignore[arg-type]
    )


def _curve(axis: str, tau0: float, a: dict[str, np.ndarray], basis: F64, n_phase: int, use: list[bool], scale: float):
    factors = [int(m) for m in a["m"]]
    fit = _native.allan_fit(a["avar"], basis, n_phase, factors, use, scale)
    edf = np.asarray(fit["edf"], dtype=np.float64)
    adev = np.sqrt(a["avar"])
    lohi = np.array([_native.deviation_interval(float(d), float(e), CI_1SIGMA) for d, e in zip(adev, edf, strict=True)])
    model = np.sqrt(np.maximum(basis @ np.asarray(fit["coef"]), 0.0))
    return AllanCurve(
        axis, a["tau_s"], adev, lohi[:, 0], lohi[:, 1], edf, a["n_clipped"], _terms(fit, tuple(use)), model
    )


def characterize_gyro(gyro: GyroData, *, static: bool = False) -> GyroCharacterization:
    """Allan deviation per axis and of the three axes' mean, with the IEEE 952 fits (module doc)."""
    d = np.asarray(gyro.dtheta, dtype=np.float64)
    n = len(d)
    tq = float(gyro.tq_s)
    if n < 4 * MOTION_HALF or not (tq > 0):
        raise ValueError(f"gyro: {n} increments are too few to characterize (at least {4 * MOTION_HALF})")
    half = None if static else MOTION_HALF
    n_an = n if static else n - 2 * MOTION_HALF
    if static:
        factors = [m for m in (2**k for k in range(40)) if n + 1 >= 2 * m + MIN_TERMS]
        use = [True, True, True, True]
    else:
        factors = [m for m in (1, 2, 4, 8, 16) if m <= MAX_FACTOR_MOTION]
        use = [True, True, False, False]
    clip = None if static else CLIP_SIGMA
    basis = np.asarray(_native.allan_basis(tq, factors, motion_half=half))
    per_axis = [_native.allan_variance(d[:, i], tq, factors, motion_half=half, clip_sigma=clip) for i in range(3)]
    curves = [_curve(AXES[i], tq, per_axis[i], basis, n_an + 1, use, 1.0) for i in range(3)]
    combined = _curve("mean", tq, _mean_of_axes(per_axis), basis, n_an + 1, use, 3.0)
    combined = _with_batch_sigma(combined, d, tq, factors, basis, use, half, clip)
    dur = float(gyro.t[-1] - gyro.t[0] + tq)
    return GyroCharacterization(tq, dur, not static, (curves[0], curves[1], curves[2]), combined, white_floor(gyro))


def _mean_of_axes(per_axis: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    mean = dict(per_axis[0])
    mean["avar"] = np.mean([p["avar"] for p in per_axis], axis=0)
    mean["n_clipped"] = np.sum([p["n_clipped"] for p in per_axis], axis=0)
    return mean


def _with_batch_sigma(
    curve: AllanCurve,
    d: F64,
    tq: float,
    factors: list[int],
    basis: F64,
    use: list[bool],
    half: int | None,
    clip: float | None,
) -> AllanCurve:
    """The combined fit with its standard errors from :data:`BATCHES` batch means (the spread of the
    fit over contiguous pieces of the record, / √B); unchanged when the pieces are too short. A
    piece resolves fewer long cluster times than the whole record, so for B and K the batch error is
    conservative."""
    pieces = np.array_split(d, BATCHES)
    n_min = min(len(p) for p in pieces)
    fac = [m for m in factors if n_min + 1 >= 2 * m + MIN_TERMS]
    if n_min < 8 * MOTION_HALF or len(fac) < 2:
        return curve
    vals = []
    for p in pieces:
        pa = [_native.allan_variance(p[:, i], tq, fac, motion_half=half, clip_sigma=clip) for i in range(3)]
        m = _mean_of_axes(pa)
        n_an = len(p) - (2 * half if half else 0)
        fit = _native.allan_fit(m["avar"], basis[: len(fac)], n_an + 1, fac, use, 3.0)
        vals.append(np.sqrt(np.maximum(np.asarray(fit["coef"]), 0.0)))
    se = np.std(np.asarray(vals), axis=0, ddof=1) / math.sqrt(BATCHES)
    f = curve.fit
    # Never below the least-squares error (a lower bound; batches that all hold a term at 0 agree
    # on nothing the whole record cannot resolve either).
    sigma = tuple(max(float(se[i]), f.sigma[i]) if use[i] else f.sigma[i] for i in range(4))
    return replace(curve, fit=replace(f, sigma=sigma))  # type: ignore[arg-type]


def _q_from_axes(axes: F64) -> tuple[float, float, float, float]:
    from astrosins.attitude import from_dcm

    q = np.asarray(from_dcm(np.asarray(axes, dtype=np.float64)), dtype=np.float64).ravel()
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def characterize_star(
    gyro: GyroData, star: StarData, gyro_terms: NoiseTerms, calibration: Calibration | None = None
) -> tuple[HeadCharacterization, ...]:
    """Per-head star noise (module doc); rows with ``valid = 0`` or a non-finite time are skipped."""
    cal = calibration or Calibration()
    valid = np.asarray(star.valid, dtype=bool) & np.isfinite(star.t)
    out = []
    for h in sorted({int(x) for x in np.asarray(star.head)[valid]}):
        rows = valid & (np.asarray(star.head) == h)
        t = np.asarray(star.t, dtype=np.float64)[rows]
        order = np.argsort(t, kind="stable")
        r = _native.star_noise(
            np.ascontiguousarray(gyro.t, dtype=np.float64),
            np.ascontiguousarray(gyro.dtheta, dtype=np.float64),
            np.ascontiguousarray(t[order]),
            np.ascontiguousarray(np.asarray(star.q, dtype=np.float64)[rows][order]),
            scale_error=cal.scale_error,
            misalignment_rad=[float(x) for x in cal.misalignment_rad],
            arw2_rad2_s=float(gyro_terms.coef[1]),
            arw2_var=float(gyro_terms.cov[1, 1]),
            quant2_rad2=float(gyro_terms.coef[0]),
        )
        pv = np.maximum(np.asarray(r["principal_var_rad2"]), 0.0)
        edf = np.asarray(r["principal_edf"])
        sig = np.sqrt(pv)
        iv = np.array(
            [
                _native.deviation_interval(float(s), float(e), CI_1SIGMA) if e > 0 else (0.0, math.inf)
                for s, e in zip(sig, edf, strict=True)
            ]
        )
        axes = np.asarray(r["principal_axes"])
        sigma_axis = math.sqrt(max(float(np.trace(np.asarray(r["cov_rad2"]))), 0.0) / 3.0)
        off = timetags.offset_of(gyro, t[order], np.asarray(star.q, dtype=np.float64)[rows][order], cal, sigma_axis)
        offset = (0.0, math.inf, False) if off is None else (off["offset_s"], off["offset_sigma_s"], off["significant"])
        out.append(
            HeadCharacterization(
                h,
                int(rows.sum()),
                int(r["n_triples"]),
                int(r["n_clipped"]),
                np.asarray(r["cov_rad2"]),
                sig,
                iv,
                edf,
                axes,
                _q_from_axes(axes),
                np.asarray(r["rate_bins"]),
                float(r["rate_gain_per_deg_s"]),
                float(r["rate_gain_sigma_per_deg_s"]),
                bool(r["rate_gain_significant"]),
                float(r["time_sigma_s"]),
                float(r["time_var_se_s2"]),
                bool(r["time_sigma_significant"]),
                float(offset[0]),
                float(offset[1]),
                bool(offset[2]),
            )
        )
    return tuple(out)


def characterize(
    gyro: GyroData | Telemetry,
    star: StarData | None = None,
    *,
    static: bool = False,
    calibration: Calibration | None = None,
) -> Characterization:
    """Gyro and star noise learned from the telemetry, with the guard rails: under
    :data:`MIN_GYRO_DURATION_S` of gyro data the gyro defaults are kept, under
    :data:`MIN_STAR_SAMPLES` valid star samples of a head the star defaults (a warning each)."""
    if isinstance(gyro, Telemetry):
        star = gyro.star if star is None else star
        gyro = gyro.gyro
    default = SensorNoise.paper_default()
    warnings: list[str] = []
    notes: list[str] = []
    g = characterize_gyro(gyro, static=static) if len(gyro) >= 4 * MOTION_HALF else None
    gyro_ok = g is not None and g.duration_s >= MIN_GYRO_DURATION_S and g.arw_rad_rt_s > 0
    if not gyro_ok:
        dur = 0.0 if g is None else g.duration_s
        warnings.append(
            f"gyro: {dur:.1f} s of increments (fewer than {MIN_GYRO_DURATION_S:g} s): the default gyro noise is used"
        )
    elif g is not None and g.floor is not None and not g.floor.resolved:
        kept = float(np.mean(g.floor.kept))
        warnings.append(
            f"gyro: lines and motion cover the increments' spectrum ({kept:.0%} of it left): the white floor "
            f"{g.floor.arw_rad_rt_s / RAD_PER_ARCSEC:.4g}″/√s used is an upper bound of the angle random walk"
        )
    if g is not None and gyro_ok and (note := g.disagreement()) is not None:
        notes.append(note)
    arw = g.arw_rad_rt_s if (g is not None and gyro_ok) else default.arw_rad_rt_s
    rrw = default.rrw_rad_s_rt_s
    if g is not None and gyro_ok and g.combined.fit.resolved[3]:
        rrw = max(g.combined.fit.rrw_rad_s_rt_s, rrw)
    heads: tuple[HeadCharacterization, ...] = ()
    star_ok = False
    star_noise = default.star_noise_rad
    gain = 0.0
    tag = 0.0
    offset = 0.0
    if star is None:
        warnings.append("star: no star file: the default star-tracker noise is used")
    elif g is not None:
        terms = g.terms() if gyro_ok else _default_terms(default)
        heads = characterize_star(gyro, star, terms, calibration)
        short = [h for h in heads if h.n_samples < MIN_STAR_SAMPLES or h.n_triples < MIN_STAR_SAMPLES // 2]
        for h in short:
            warnings.append(
                f"star head {h.head}: {h.n_samples} valid samples (fewer than {MIN_STAR_SAMPLES}): "
                "its noise is not learned"
            )
        heads = tuple(h for h in heads if h not in short and h.sigma_per_axis_rad > 0)
        if not heads:
            if not short:
                warnings.append("star: no usable star samples: the default star-tracker noise is used")
        else:
            star_ok = True
            star_noise = math.sqrt(float(np.mean([h.sigma_per_axis_rad**2 for h in heads])))
            # The gain each head's σ0 was scaled with (max(k, 0), significant or not).
            gains = [max(h.rate_gain_per_deg_s, 0.0) for h in heads if math.isfinite(h.rate_gain_per_deg_s)]
            gain = float(np.mean(gains)) if gains else 0.0
            tag, offset, tag_warnings = timetags.findings(heads)
            warnings += tag_warnings
    per_head = tuple(
        (h.head, h.q_bh, tuple(float(s) / RAD_PER_ARCSEC for s in h.principal_sigma_rad)) for h in heads if h.head >= 0
    )
    noise = replace(
        SensorNoise(arw, rrw, star_noise),
        star_heads=per_head,  # type: ignore[arg-type]
        star_rate_noise_gain_per_deg_s=gain,
        star_time_sigma_s=tag,
        star_time_offset_s=offset,
    )
    for w in warnings:
        log.warning("%s", w)
    for w in notes:
        log.info("%s", w)
    return Characterization(g, heads, noise, gyro_ok, star_ok, warnings, notes)


def _default_terms(d: SensorNoise) -> NoiseTerms:
    return _white_terms(0.0, d.arw_rad_rt_s, 0.0, 0.0, math.nan)


def _white_terms(q2: float, n: float, n_sigma: float, n2_var: float, chi2: float) -> NoiseTerms:
    """Q and N only (B, K zero), N² with variance ``n2_var``."""
    cov = np.zeros((4, 4))
    cov[1, 1] = n2_var
    q = math.sqrt(q2)
    sigma = (0.0, n_sigma, 0.0, 0.0)
    return NoiseTerms(q, n, 0.0, 0.0, sigma, (q > 0, n_sigma > 0, False, False), np.array([q2, n * n, 0, 0]), cov, chi2)


def learned_noise(
    gyro: GyroData | Telemetry, star: StarData | None = None, *, calibration: Calibration | None = None
) -> SensorNoise:
    """The :class:`SensorNoise` learned from the telemetry (a :class:`Telemetry`, or a gyro and star
    stream pair), the defaults where the guard rails of :func:`characterize` refuse (logged)."""
    return characterize(gyro, star, calibration=calibration).noise


def summary_line(ch: Characterization) -> str:
    """One line: where the noise came from and its figures (for ``estimate``)."""
    n = ch.noise
    gyro = f"gyro ARW {n.arw_rad_rt_s / RAD_PER_ARCSEC:.4g}″/√s" + ("" if ch.gyro_learned else " (default)")
    star = f"star {n.star_noise_rad / RAD_PER_ARCSEC:.3g}″" + ("" if ch.star_learned else " (default)")
    if n.star_heads:
        star += (
            " ("
            + ", ".join(f"head {h}: " + "/".join(f"{s:.3g}" for s in sig) + "″" for h, _, sig in n.star_heads)
            + ")"
        )
    if n.star_rate_noise_gain_per_deg_s > 0:
        star += f", rate gain {n.star_rate_noise_gain_per_deg_s:.3g}/(°/s)"
    return f"noise: learned from the telemetry: {gyro}, {star}"
