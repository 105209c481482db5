"""Review figures: the paper's Figs. 6–9 (rates, bias, rate errors, attitude errors) for any pass,
with every estimator on the same axes and the maneuvers shaded. PNG, written atomically."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from astrosins import metrics
from astrosins.io import atomic_path
from astrosins.telemetry import EstimateData, Segment, Telemetry
from astrosins.units import ARCSEC_PER_RAD, DEG_PER_RAD

AXES = ("x", "y", "z")
COLORS = {"sins": "tab:blue", "mekf": "tab:red", "smoother": "tab:green", "truth": "black"}
STYLE: Any = {"figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "font.size": 9}


def _shade(ax: Axes, segments: Sequence[Segment]) -> None:
    for s in segments:
        if s.kind == "maneuver":
            ax.axvspan(s.t0, s.t1, color="tab:orange", alpha=0.12, lw=0)


def _label(est: EstimateData, tag: str = "") -> str:
    return f"{est.method or 'estimate'}{tag}"


def save(fig: Figure, path: str | Path) -> Path:
    """Saves a figure atomically as PNG and closes it."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
    return path


def fig_rates(tel: Telemetry) -> Figure:
    """Paper Fig. 6: the true body rate components (°/s) along the segment plan."""
    if tel.truth is None:
        raise ValueError("the rate figure needs truth")
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(8, 3.2))
        for j, a in enumerate(AXES):
            ax.plot(tel.truth.t, tel.truth.omega[:, j] * DEG_PER_RAD, lw=1, label=f"ω{a}")
        ax.plot(tel.truth.t, np.linalg.norm(tel.truth.omega, axis=1) * DEG_PER_RAD, "k--", lw=0.8, label="|ω|")
        _shade(ax, tel.segments)
        for s in tel.segments:
            ax.annotate(s.name, ((s.t0 + s.t1) / 2, ax.get_ylim()[1]), ha="center", va="top", fontsize=8)
        ax.set(xlabel="t [s]", ylabel="ω [°/s]", title="Body rate (truth); maneuvers shaded")
        ax.legend(ncol=4, fontsize=8, loc="lower left")
    return fig


def _series_figure(
    ests: Sequence[EstimateData], tel: Telemetry, what: str, ylabel: str, title: str, sym: bool = True
) -> Figure:
    if tel.truth is None:
        raise ValueError(f"the {what} figure needs truth")
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
        for est in ests:
            b_true = metrics.true_bias_at(tel, est.t) if tel.meta.bias_rad_s is not None else None
            e = metrics.errors(est, tel.truth, b_true)
            series = {"attitude": e.attitude_arcsec, "rate": e.rate_arcsec_s, "bias": e.bias_arcsec_s}[what]
            if series is None:
                raise ValueError(f"the {what} figure needs the true bias (meta.bias_rad_s)")
            for j, ax in enumerate(axs):
                ax.plot(e.t, series[:, j], lw=0.7, color=COLORS.get(est.method), label=_label(est))
                if what == "attitude" and est.sigma is not None:
                    ie, _ = metrics.match_times(est.t, e.t)
                    s3 = 3 * est.sigma[ie, j] * ARCSEC_PER_RAD
                    ax.plot(est.t[ie], s3, ":", lw=0.6, color=COLORS.get(est.method))
                    ax.plot(est.t[ie], -s3, ":", lw=0.6, color=COLORS.get(est.method))
        for j, ax in enumerate(axs):
            _shade(ax, tel.segments)
            ax.set_ylabel(f"{AXES[j]} {ylabel}")
            if sym:
                lim = np.nanpercentile(np.abs(np.concatenate([ln.get_ydata() for ln in ax.get_lines()])), 99.5)
                if np.isfinite(lim) and lim > 0:
                    ax.set_ylim(-1.3 * lim, 1.3 * lim)
        axs[0].set_title(title)
        axs[0].legend(ncol=len(ests), fontsize=8, loc="upper right")
        axs[-1].set_xlabel("t [s]")
    return fig


def fig_bias(ests: Sequence[EstimateData], tel: Telemetry) -> Figure:
    """Paper Fig. 7: bias estimates against the true b^g (″/s)."""
    tel.meta.require("bias_rad_s", what="the bias figure")
    b_true = np.asarray(tel.meta.bias_rad_s, dtype=np.float64) * ARCSEC_PER_RAD
    b_series = metrics.true_bias_at(tel, tel.gyro.t) * ARCSEC_PER_RAD
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
        for est in ests:
            for j, ax in enumerate(axs):
                ax.plot(est.t, est.bias[:, j] * ARCSEC_PER_RAD, lw=0.8, color=COLORS.get(est.method), label=_label(est))
        for j, ax in enumerate(axs):
            ax.plot(tel.gyro.t, b_series[:, j], color="k", ls="--", lw=0.8, label="truth" if j == 0 else None)
            span = max(0.3 * float(np.linalg.norm(b_true)), 0.05)
            ax.set_ylim(b_true[j] - span, b_true[j] + span)
            _shade(ax, tel.segments)
            ax.set_ylabel(f"b{AXES[j]} [″/s]")
        axs[0].set_title("IB bias estimate (truth dashed); maneuvers shaded, AS correction off there")
        axs[0].legend(ncol=len(ests) + 1, fontsize=8, loc="upper right")
        axs[-1].set_xlabel("t [s]")
    return fig


def fig_rate_errors(ests: Sequence[EstimateData], tel: Telemetry) -> Figure:
    """Paper Fig. 8: rate estimation errors (″/s)."""
    return _series_figure(ests, tel, "rate", "[″/s]", "Rate error ω̂ − ω")


def fig_attitude_errors(ests: Sequence[EstimateData], tel: Telemetry) -> Figure:
    """Paper Fig. 9: attitude errors (″, body axes), with ±3σ where the method gives a covariance."""
    return _series_figure(ests, tel, "attitude", "[″]", "Attitude error rotvec(Λ̃ ∘ Λ̂); dotted ±3σ")


def write_review_figures(ests: Sequence[EstimateData], tel: Telemetry, out_dir: str | Path) -> dict[str, Path]:
    """Writes the four review figures; returns their paths by name."""
    out = Path(out_dir)
    return {
        "rates": save(fig_rates(tel), out / "fig6_rates.png"),
        "bias": save(fig_bias(ests, tel), out / "fig7_bias.png"),
        "rate_errors": save(fig_rate_errors(ests, tel), out / "fig8_rate_errors.png"),
        "attitude_errors": save(fig_attitude_errors(ests, tel), out / "fig9_attitude_errors.png"),
    }


def fig_histograms(rows: Sequence[dict[str, float]], keys: Sequence[str], title: str) -> Figure:
    """Monte Carlo: one histogram per metric over the runs."""
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 2.8), squeeze=False)
        for ax, k in zip(axs[0], keys, strict=True):
            v = np.array([r[k] for r in rows if k in r and np.isfinite(r[k])])
            ax.hist(v, bins=max(5, min(30, len(v) // 3)), color="tab:blue", alpha=0.8)
            ax.set_title(k, fontsize=8)
        fig.suptitle(title)
    return fig
