"""Outputs of ``astrosins characterize``: the noise configuration TOML (the ``[sensors]`` table that
``astrosins estimate --config`` reads, and a ``[characterize]`` table with the fitted values and
their intervals, which the loader accepts and ignores), the Allan-deviation figure and the summary rows.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from astrosins.characterize import AXES, CI_1SIGMA, RAD_PER_ARCSEC, TERM_NAMES, Characterization
from astrosins.io import atomic_path


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        x = float(v)
        return "nan" if math.isnan(x) else ("inf" if x == math.inf else ("-inf" if x == -math.inf else repr(x)))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple | np.ndarray):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _table(name: str, items: dict[str, Any]) -> list[str]:
    return [f"[{name}]", *(f"{k} = {_value(v)}" for k, v in items.items()), ""]


def _g(x: float, digits: int = 6) -> float:
    return float(f"{x:.{digits}g}")


def to_toml(ch: Characterization, sources: str = "") -> str:
    """The configuration text (module doc)."""
    n = ch.noise
    lines = [
        "# astrosins characterize: sensor noise learned from the telemetry" + (f" ({sources})" if sources else ""),
        "# [sensors] is read by `astrosins estimate --config`; [characterize] records the fit (not used).",
        "",
    ]
    sensors: dict[str, Any] = {
        "arw_arcsec_rt_s": _g(n.arw_rad_rt_s / RAD_PER_ARCSEC),
        "rrw_arcsec_s_rt_s": _g(n.rrw_rad_s_rt_s / RAD_PER_ARCSEC),
        "star_noise_arcsec": _g(n.star_noise_rad / RAD_PER_ARCSEC),
        "star_rate_noise_gain_per_deg_s": _g(n.star_rate_noise_gain_per_deg_s),
        "star_time_sigma_s": _g(n.star_time_sigma_s),
        "star_time_offset_s": _g(n.star_time_offset_s),
    }
    lines += _table("sensors", sensors)
    for idx, q, sig in n.star_heads:
        lines += _table(f"sensors.heads.{idx}", {"q_bh": [_g(x, 12) for x in q], "noise_arcsec": [_g(s) for s in sig]})
    info: dict[str, Any] = {"gyro_learned": ch.gyro_learned, "star_learned": ch.star_learned, "warnings": ch.warnings}
    info["interval_confidence"] = _g(CI_1SIGMA)
    if ch.gyro is not None:
        g = ch.gyro
        f = g.combined.fit
        info["gyro_method"] = "motion-removed increments" if g.motion_removed else "static (raw increments)"
        info["gyro_duration_s"] = _g(g.duration_s)
        info["gyro_tq_s"] = _g(g.tq_s, 12)
        units = ("arcsec", "arcsec_rt_s", "arcsec_s", "arcsec_s_rt_s")
        names = ("quantization", "arw", "bias_instability", "rrw")
        for i in range(4):
            info[f"{names[i]}_{units[i]}"] = _g(f.value(i) / RAD_PER_ARCSEC)
            info[f"{names[i]}_sigma_{units[i]}"] = _g(f.sigma[i] / RAD_PER_ARCSEC)
            info[f"{names[i]}_resolved"] = f.resolved[i]
        info["arw_per_axis_arcsec_rt_s"] = [_g(c.fit.arw_rad_rt_s / RAD_PER_ARCSEC) for c in g.axes]
    lines += _table("characterize", info)
    for h in ch.heads:
        lines += _table(
            f"characterize.heads.{'combined' if h.head < 0 else h.head}",
            {
                "n_samples": h.n_samples,
                "n_triples": h.n_triples,
                "n_clipped": h.n_clipped,
                "principal_sigma_arcsec": [_g(s / RAD_PER_ARCSEC) for s in h.principal_sigma_rad],
                "principal_interval_arcsec": [
                    [_g(a / RAD_PER_ARCSEC), _g(b / RAD_PER_ARCSEC)] for a, b in h.principal_interval_rad
                ],
                "largest_noise_axis_body": [_g(x) for x in h.principal_axes[:, 2]],
                "rate_gain_per_deg_s": _g(h.rate_gain_per_deg_s) if math.isfinite(h.rate_gain_per_deg_s) else 0.0,
                "rate_gain_sigma_per_deg_s": _g(h.rate_gain_sigma_per_deg_s)
                if math.isfinite(h.rate_gain_sigma_per_deg_s)
                else 0.0,
                "rate_gain_significant": h.rate_gain_significant,
            },
        )
    return "\n".join(lines).rstrip("\n") + "\n"


def write_toml(path: str | Path, ch: Characterization, sources: str = "") -> Path:
    """Writes :func:`to_toml` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(to_toml(ch, sources))
    return Path(path)


def plot_allan(ch: Characterization, path: str | Path) -> Path:
    """Allan deviation per axis [″/s] with the interval bars and the fitted lines (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from astrosins.plots import save

    if ch.gyro is None:
        raise ValueError("no gyro characterization to plot")
    g = ch.gyro
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for c, color in zip(g.axes, ("C0", "C1", "C2"), strict=True):
        y = c.adev_rad_s / RAD_PER_ARCSEC
        err = np.vstack([y - c.lo_rad_s / RAD_PER_ARCSEC, c.hi_rad_s / RAD_PER_ARCSEC - y])
        ax.errorbar(
            c.tau_s,
            y,
            yerr=err,
            fmt="o",
            color=color,
            ms=4,
            capsize=3,
            label=f"{c.axis} (N = {c.fit.arw_rad_rt_s / RAD_PER_ARCSEC:.4g}″/√s)",
        )
        ax.plot(c.tau_s, c.model_rad_s / RAD_PER_ARCSEC, "-", color=color, lw=1)
    kind = "motion removed (quadratic SG)" if g.motion_removed else "raw increments"
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="cluster time τ [s]",
        ylabel="Allan deviation [″/s]",
        title=f"Gyro overlapping Allan deviation, {kind}; bars: {CI_1SIGMA:.1%} χ² interval",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save(fig, path)


def summary_rows(ch: Characterization) -> list[tuple[str, str, str]]:
    """(quantity, value, interval or note) rows of the learned figures."""
    rows: list[tuple[str, str, str]] = []
    if ch.gyro is not None:
        f = ch.gyro.combined.fit
        units = ("″", "″/√s", "″/s", "″/s/√s")
        for i, name in enumerate(TERM_NAMES):
            v, s = f.value(i) / RAD_PER_ARCSEC, f.sigma[i] / RAD_PER_ARCSEC
            note = f"± {s:.2g} (1σ)" if f.resolved[i] else "not resolved by the cluster times analysed"
            rows.append((f"gyro {name} (mean of {', '.join(AXES)})", f"{v:.4g} {units[i]}", note))
        for c in ch.gyro.axes:
            rows.append((f"gyro N, axis {c.axis}", f"{c.fit.arw_rad_rt_s / RAD_PER_ARCSEC:.4g} ″/√s", ""))
    for h in ch.heads:
        name = "combined AS" if h.head < 0 else f"head {h.head}"
        sig = "/".join(f"{s / RAD_PER_ARCSEC:.3g}" for s in h.principal_sigma_rad)
        ax = h.principal_axes[:, 2]
        rows.append(
            (
                f"star {name}: σ about principal axes",
                f"{sig} ″",
                f"noisiest axis ({ax[0]:+.3f}, {ax[1]:+.3f}, {ax[2]:+.3f}); "
                f"{h.n_triples} triples, {h.n_clipped} clipped",
            )
        )
        k = "not supported by the data"
        if h.rate_gain_significant:
            k = f"{h.rate_gain_per_deg_s:.3g} ± {h.rate_gain_sigma_per_deg_s:.2g} /(°/s)"
        rows.append((f"star {name}: rate gain k", k, "σ(ω) = σ0(1 + k|ω|)"))
    n = ch.noise
    rows.append(
        (
            "→ [sensors] arw_arcsec_rt_s",
            f"{n.arw_rad_rt_s / RAD_PER_ARCSEC:.4g}",
            "learned" if ch.gyro_learned else "default",
        )
    )
    rows.append(
        (
            "→ [sensors] star_noise_arcsec",
            f"{n.star_noise_rad / RAD_PER_ARCSEC:.4g}",
            "learned" if ch.star_learned else "default",
        )
    )
    return rows
