"""Outputs of ``astrosins characterize``: the noise configuration TOML (the ``[sensors]`` table that
``astrosins estimate --config`` reads, and a ``[characterize]`` table with the fitted values and
their intervals, which the loader accepts and ignores), the figure (Allan deviation, and the
increments' spectrum with its white floor) and the summary rows.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from astrosins.characterize import AXES, CI_1SIGMA, RAD_PER_ARCSEC, TERM_NAMES, Characterization
from astrosins.io import atomic_path
from astrosins.white_floor import WhiteFloor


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
    info["notes"] = ch.notes
    info["interval_confidence"] = _g(CI_1SIGMA)
    if ch.gyro is not None:
        g = ch.gyro
        info["gyro_duration_s"] = _g(g.duration_s)
        info["gyro_tq_s"] = _g(g.tq_s, 12)
        info.update(_floor_items(g.floor))
        f = g.combined.fit
        info["allan_method"] = "motion-removed increments" if g.motion_removed else "static (raw increments)"
        units = ("arcsec", "arcsec_rt_s", "arcsec_s", "arcsec_s_rt_s")
        names = ("quantization", "arw", "bias_instability", "rrw")
        for i in range(4):
            info[f"allan_{names[i]}_{units[i]}"] = _g(f.value(i) / RAD_PER_ARCSEC)
            info[f"allan_{names[i]}_sigma_{units[i]}"] = _g(f.sigma[i] / RAD_PER_ARCSEC)
            info[f"allan_{names[i]}_resolved"] = f.resolved[i]
        info["allan_arw_per_axis_arcsec_rt_s"] = [_g(c.fit.arw_rad_rt_s / RAD_PER_ARCSEC) for c in g.axes]
        info["allan_floor_agree"] = g.disagreement() is None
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


def _floor_items(f: WhiteFloor | None) -> dict[str, Any]:
    """The ``[characterize]`` keys of the white floor: the ARW the estimators use and its 1σ."""
    if f is None:
        return {"arw_source": "Allan deviation (record too short for the spectral floor)"}
    a = RAD_PER_ARCSEC
    return {
        "arw_source": "spectral floor",
        "arw_arcsec_rt_s": _g(f.arw_rad_rt_s / a),
        "arw_sigma_arcsec_rt_s": _g(f.arw_sigma_rad_rt_s / a),
        "arw_per_axis_arcsec_rt_s": [_g(x / a) for x in f.axis_arw_rad_rt_s],
        "arw_per_axis_sigma_arcsec_rt_s": [_g(x / a) for x in f.axis_arw_sigma_rad_rt_s],
        "floor_resolved": f.resolved,
        "floor_scale_factor2": _g(f.scale2),
        "floor_segment_len": f.segment_len,
        "floor_segments": f.segments,
        "floor_bins_kept_fraction": _g(float(f.kept.mean()), 4),
        "floor_cut_hz": [[_g(lo, 5), _g(hi, 5)] for lo, hi in f.cut_ranges_hz()],
        "quantization_step_arcsec": [_g(x / a) for x in f.lattice_rad],
    }


def write_toml(path: str | Path, ch: Characterization, sources: str = "") -> Path:
    """Writes :func:`to_toml` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(to_toml(ch, sources))
    return Path(path)


def plot_allan(ch: Characterization, path: str | Path) -> Path:
    """Allan deviation per axis [″/s] with the interval bars and the fitted lines, and beside it the
    increments' spectrum as σ per increment per bin with the white floor and the cut bins (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from astrosins.plots import save

    if ch.gyro is None:
        raise ValueError("no gyro characterization to plot")
    g = ch.gyro
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13.0, 5.0))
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
        title=f"Allan deviation, {kind}; bars: {CI_1SIGMA:.1%} χ² interval",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if g.floor is not None:
        _plot_floor(bx, g.floor, g.tq_s)
    else:
        bx.set_axis_off()
    fig.tight_layout()
    return save(fig, path)


def _plot_floor(bx: Any, f: WhiteFloor, tq_s: float) -> None:
    """The floor panel: each bin's σ per increment, the cut bins faint, the fitted floor."""
    sig = f.sigma_per_increment_rad(tq_s) / RAD_PER_ARCSEC
    model = np.sqrt(np.maximum(f.model, 0.0) / (4 * np.sin(np.pi * f.freq_hz * tq_s) ** 2 * tq_s)[:, None])
    for i, color in enumerate(("C0", "C1", "C2")):
        kept = f.kept[:, i] > 0
        bx.plot(f.freq_hz[kept], sig[kept, i], ".", color=color, ms=3, label=f"{AXES[i]} kept")
        bx.plot(f.freq_hz[~kept], sig[~kept, i], ".", color=color, ms=2, alpha=0.2)
        bx.plot(f.freq_hz, model[:, i] / RAD_PER_ARCSEC, "-", color="k", lw=0.8)
    n, n_sig = f.arw_rad_rt_s / RAD_PER_ARCSEC, f.arw_sigma_rad_rt_s / RAD_PER_ARCSEC
    bx.set(
        yscale="log",
        xlabel="frequency [Hz]",
        ylabel="σ per increment of the median periodogram [″]",
        title=f"Spectral floor: N = {n:.4g} ± {n_sig:.2g}″/√s ({n * np.sqrt(tq_s):.3g}″ per increment); faint: cut",
    )
    bx.grid(True, which="both", alpha=0.3)
    bx.legend(fontsize=8)


def _floor_rows(f: WhiteFloor | None) -> list[tuple[str, str, str]]:
    if f is None:
        return [("gyro N, spectral floor", "—", "record too short: the Allan fit's N is used")]
    a = RAD_PER_ARCSEC
    cuts = ", ".join(f"{lo:.3g}–{hi:.3g}" for lo, hi in f.cut_ranges_hz()[:5]) or "none"
    rows = [
        (
            "gyro N, spectral floor (used)",
            f"{f.arw_rad_rt_s / a:.4g} ″/√s",
            f"± {f.arw_sigma_rad_rt_s / a:.2g} (1σ){'' if f.resolved else '; not resolved: an upper bound'}",
        ),
        ("gyro floor: bins cut", f"{1 - float(f.kept.mean()):.0%}", f"{cuts} Hz"),
    ]
    for i, ax in enumerate(AXES):
        q = f"quantization step {f.lattice_rad[i] / a:.3g}″" if f.lattice_rad[i] > 0 else ""
        rows.append((f"gyro N, floor, axis {ax}", f"{f.axis_arw_rad_rt_s[i] / a:.4g} ″/√s", q))
    return rows


def summary_rows(ch: Characterization) -> list[tuple[str, str, str]]:
    """(quantity, value, interval or note) rows of the learned figures."""
    rows: list[tuple[str, str, str]] = []
    if ch.gyro is not None:
        rows += _floor_rows(ch.gyro.floor)
        f = ch.gyro.combined.fit
        units = ("″", "″/√s", "″/s", "″/s/√s")
        for i, name in enumerate(TERM_NAMES):
            v, s = f.value(i) / RAD_PER_ARCSEC, f.sigma[i] / RAD_PER_ARCSEC
            note = f"± {s:.2g} (1σ)" if f.resolved[i] else "not resolved by the cluster times analysed"
            rows.append((f"gyro {name}, Allan (mean of {', '.join(AXES)})", f"{v:.4g} {units[i]}", note))
        for c in ch.gyro.axes:
            rows.append((f"gyro N, Allan, axis {c.axis}", f"{c.fit.arw_rad_rt_s / RAD_PER_ARCSEC:.4g} ″/√s", ""))
        agree = ch.gyro.disagreement()
        if agree is not None:
            rows.append(("gyro: Allan against floor", "disagree", "motion or vibration at short τ; floor used"))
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
