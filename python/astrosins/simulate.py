"""Simulation: truth motion, the IB of the paper's eq. (1) and the AS heads (Rust ``astrosins-sim``).

``simulate()`` runs a scenario (TOML, docs/scenario.md) and returns a :class:`~astrosins.telemetry.Telemetry`:

- ``gyro``: increments at ``t_s = s·Tq`` (s = 1..N), each over ``(t_s − Tq, t_s]``, gyro axes, rad;
- ``star``: the combined AS quaternion (virtual base A, information-weighted fusion of the valid heads)
  at ``t = k·To`` (k = 0..K, including t = 0), ``head = −1``; ``valid = False`` when no head is valid
  (the quaternion is then the identity: there is no measurement);
- ``star_heads``: one :class:`StarData` per head (``head`` = its index), the **body** quaternion that
  head implies (its own attitude times the inverse mounting), same clock;
- ``truth``: Λ and ω at ``t = 0`` and at every gyro time (N + 1 rows);
- ``segments``: the motion plan; ``meta``: a :class:`~astrosins.telemetry.TelemetryMeta` with every
  field set (clocks, seed, epoch, the true b^g, m, Δ, the sensor noise, the heads, and
  ``bias_truth_rad_s`` (N, 3): the true b^g held over each increment, which moves when the scenario
  has a rate random walk).

Scenario selection: ``None`` or ``"paper"`` → the embedded §9 scenario, ``"agile"`` → the embedded
agile one (unless a file of that name exists); a :class:`~pathlib.Path` or a ``str`` without a
newline → a file; a ``str`` with a newline → TOML text. ``seed`` replaces ``scenario.seed``;
``overrides`` maps dotted keys (``"gyro.bias_arcsec_s"``, ``"segment[1].peak_rate_deg_s"``,
``"star.head[0].cross_boresight_noise_arcsec"``) to values (numbers, booleans, strings, lists).
The effective scenario is in ``meta.scenario``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from astrosins import _native, io
from astrosins import _toml as tomllib
from astrosins.telemetry import GyroData, Segment, StarData, Telemetry, TelemetryMeta, TruthData
from astrosins.units import DEG_PER_RAD

__all__ = [
    "EMBEDDED_SCENARIOS",
    "ScenarioError",
    "default_scenario_text",
    "repeated_scenario",
    "scenario_text",
    "segment_table",
    "simulate",
    "truth_at",
    "validate",
    "write_telemetry",
]

#: Scenarios embedded in the native module (``crates/astrosins-sim/scenarios/<name>.toml``, read by
#: the Rust simulator and, through the bindings, here: one copy, present in every installed wheel).
EMBEDDED_SCENARIOS: tuple[str, ...] = tuple(_native.embedded_scenario_names())

ScenarioLike = str | os.PathLike[str] | None


class ScenarioError(ValueError):
    """An invalid scenario; ``key`` is the dotted path of the offending key (e.g. ``gyro.bias``)."""

    def __init__(self, message: str, key: str = "") -> None:
        super().__init__(message)
        self.key = key


def scenario_text(name: str) -> str:
    """The TOML text of an embedded scenario (``"paper"``, ``"agile"`` or ``"agile-jitter"``)."""
    if name not in EMBEDDED_SCENARIOS:
        raise ScenarioError(f"no embedded scenario {name!r}; choose one of {EMBEDDED_SCENARIOS}")
    return _native.embedded_scenario(name)


def default_scenario_text() -> str:
    """The TOML text of the embedded default scenario (the paper's section 9)."""
    return scenario_text("paper")


def resolve_scenario(scenario: ScenarioLike) -> str:
    """The TOML text of a scenario given as None (the paper's), an embedded name, a path or TOML text."""
    if scenario is None:
        return default_scenario_text()
    if isinstance(scenario, str) and "\n" in scenario:
        return scenario
    path = Path(scenario)
    if str(scenario) in EMBEDDED_SCENARIOS and not path.exists():
        return scenario_text(str(scenario))
    if not path.is_file():
        raise ScenarioError(
            f"{path}: cannot read the scenario file ({'a directory' if path.is_dir() else 'no such file'})"
        )
    return io.read_text(path, ScenarioError)  # names the file (and the byte offset if not UTF-8)


def _toml_literal(key: str, v: Any) -> str:
    """A Python value as a TOML literal (numbers, booleans, strings, nested lists)."""
    if isinstance(v, bool | np.bool_):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, Sequence):
        return "[" + ", ".join(_toml_literal(key, x) for x in v) + "]"
    raise ScenarioError(f"override {key}: cannot express {type(v).__name__} as a TOML value", key)


def _args(
    scenario: ScenarioLike, seed: int | None, overrides: Mapping[str, Any] | None
) -> tuple[str, int | None, list[tuple[str, str]]]:
    if seed is not None and (not isinstance(seed, int | np.integer) or seed < 0):
        raise ScenarioError(f"seed must be a non-negative integer, got {seed!r}", "scenario.seed")
    ov = [(k, _toml_literal(k, v)) for k, v in (overrides or {}).items()]
    return resolve_scenario(scenario), None if seed is None else int(seed), ov


def _reraise(e: ValueError) -> ScenarioError:
    if len(e.args) == 2 and all(isinstance(a, str) for a in e.args):
        return ScenarioError(e.args[0], e.args[1])
    return ScenarioError(str(e))


def validate(
    scenario: ScenarioLike = None, *, seed: int | None = None, overrides: Mapping[str, Any] | None = None
) -> str:
    """Validates a scenario and returns the effective TOML text; raises :class:`ScenarioError`."""
    text, s, ov = _args(scenario, seed, overrides)
    try:
        return _native.sim_validate(text, s, ov)
    except ValueError as e:
        raise _reraise(e) from None


# A pass is held in memory (≈ 330 bytes per gyro sample with truth and three heads, written to files):
# beyond this many samples (≈ 52 h at 64 Hz, ≈ 4 GB) the simulation is refused up front instead of
# exhausting memory.
MAX_GYRO_SAMPLES = 12_000_000


def repeated_scenario(scenario: ScenarioLike, duration_s: float) -> str:
    """The scenario's segment plan repeated until the pass lasts ``duration_s`` (a whole number of
    plans): each copy shifted by the plan's length, its segment names suffixed ``-1``, ``-2``, … The
    rest of the scenario is kept as it is (outage and outlier times stay in the first copy). A long
    pass of the same motion, for the memory and speed benchmarks (BENCHMARKS.md)."""
    text = resolve_scenario(scenario)
    segs = tomllib.loads(text).get("segment", [])
    if not segs:
        raise ScenarioError("the scenario has no [[segment]] to repeat", "segment")
    span = max(float(g["t1_s"]) for g in segs) - min(float(g["t0_s"]) for g in segs)
    copies = round(duration_s / span)
    if copies < 1 or abs(copies * span - duration_s) > 1e-9 * duration_s:
        raise ScenarioError(f"duration {duration_s:g} s is not a whole number of {span:g} s plans", "segment")
    lines = text.splitlines(keepends=True)
    starts = [i for i, ln in enumerate(lines) if ln.strip() == "[[segment]]"]
    # A segment's table runs to the next table header (its comment lines go with it).
    ends = [
        next((j for j in range(i + 1, len(lines)) if lines[j].lstrip().startswith("[")), len(lines)) for i in starts
    ]
    block = lines[starts[0] : ends[-1]]
    out = lines[: starts[0]]
    for k in range(copies):
        for ln in block:
            key = ln.split("=", 1)[0].strip()
            if k and key in ("t0_s", "t1_s"):
                ln = f"{key} = {float(ln.split('=', 1)[1].split('#')[0]) + k * span!r}\n"
            elif k and key == "name" and ln.lstrip().startswith("name"):
                ln = f"name = {json.dumps(f'{tomllib.loads(ln)[key]}-{k}')}\n"
            out.append(ln)
    return "".join(out + lines[ends[-1] :])


def _check_size(scenario_toml: str) -> None:
    try:  # a malformed text is left to the native validation, which names the key
        doc = tomllib.loads(scenario_toml)
        segs = doc.get("segment", [])
        tq = float(doc.get("timing", {}).get("tq_s", 0.0))
        span = max(float(g["t1_s"]) for g in segs) - min(float(g["t0_s"]) for g in segs)
    except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError, AttributeError):
        return
    if not (tq > 0 and math.isfinite(span)):
        return
    n = span / tq
    if n > MAX_GYRO_SAMPLES:
        raise ValueError(
            f"scenario key `segment`: the pass spans {span:.6g} s at tq_s = {tq:g} s, {n:.3g} gyro samples, "
            f"more than the {MAX_GYRO_SAMPLES:,} one simulation holds in memory; simulate shorter passes"
        )


def simulate(
    scenario: ScenarioLike = None, *, seed: int | None = None, overrides: Mapping[str, Any] | None = None
) -> Telemetry:
    """Simulates a scenario (module docstring); raises :class:`ScenarioError` naming the bad key."""
    text, s, ov = _args(scenario, seed, overrides)
    try:
        _check_size(text)  # before validation too: the native validation walks the whole span
        _check_size(_native.sim_validate(text, s, ov))
        d: dict[str, Any] = _native.sim_run(text, s, ov)
    except ValueError as e:
        raise _reraise(e) from None
    star_t = d["star_t"]
    star = StarData.from_arrays(star_t, d["star_q"], d["star_valid"], np.full(len(star_t), -1))
    heads = [
        StarData.from_arrays(star_t, d["head_q"][h], d["head_valid"][h], np.full(len(star_t), h))
        for h in range(d["head_q"].shape[0])
    ]
    native_meta: dict[str, Any] = dict(d["meta"])
    scenario_text = str(native_meta.pop("scenario"))
    meta = replace(
        TelemetryMeta.from_json({**native_meta, "heads": d["heads"]}, "simulator metadata"),
        scenario=scenario_text,
        bias_truth_rad_s=d["gyro_bias"],
    )
    return Telemetry(
        gyro=GyroData(d["gyro_t"], d["gyro_dtheta"]),
        star=star,
        truth=TruthData(d["truth_t"], d["truth_q"], d["truth_omega"]),
        star_heads=heads,
        segments=[Segment(n, k, float(a), float(b)) for n, k, a, b in d["segments"]],
        meta=meta,
    )


def truth_at(
    scenario: ScenarioLike,
    t: ArrayLike,
    *,
    seed: int | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> TruthData:
    """True Λ and ω of a scenario at arbitrary times ``t`` ∈ [0, T] (s), same integrator as the run."""
    text, s, ov = _args(scenario, seed, overrides)
    tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
    try:
        q, w = _native.sim_truth_at(text, tt, s, ov)
    except ValueError as e:
        raise _reraise(e) from None
    return TruthData(tt, q, w)


def segment_table(tel: Telemetry) -> list[dict[str, Any]]:
    """Per segment: name, kind, t0, t1 [s] and the largest |ω| [°/s] of the truth samples in [t0, t1]."""
    if tel.truth is None:
        raise ValueError("segment_table needs the truth (simulated telemetry)")
    t = tel.truth.t
    rate = np.linalg.norm(tel.truth.omega, axis=1) * DEG_PER_RAD
    rows = []
    for seg in tel.segments:
        sel = (t >= seg.t0) & (t <= seg.t1)
        rows.append(
            {
                "segment": seg.name,
                "kind": seg.kind,
                "t0_s": seg.t0,
                "t1_s": seg.t1,
                "max_rate_deg_s": float(rate[sel].max()) if sel.any() else float("nan"),
            }
        )
    return rows


# --- writing (through astrosins.io, so every file of the project is written one way) ------------

BIAS_COLUMNS = ("t", "bx", "by", "bz")


def _meta_json(tel: Telemetry) -> dict[str, Any]:
    # Recorded (flight) telemetry leaves the simulation fields unset: they are then left out.
    m = tel.meta.to_json()
    m["segments"] = [{"name": s.name, "kind": s.kind, "t0_s": s.t0, "t1_s": s.t1} for s in tel.segments]
    return m


def write_telemetry(tel: Telemetry, out: str | os.PathLike[str], fmt: str = "csv") -> list[Path]:
    """Writes the telemetry files (DESIGN.md §3) into ``out``: ``gyro``, ``star`` (combined),
    ``star_head{i}``, ``truth``, ``bias_truth`` (.csv or .parquet), ``scenario.toml``, ``meta.json``.
    Everything is written into a temporary directory first; only when all files are complete are they
    moved into ``out`` (each by an atomic rename), so a failure leaves nothing partial behind."""
    if fmt not in ("csv", "parquet"):
        raise ValueError(f"format must be 'csv' or 'parquet', got {fmt!r}")
    out = Path(out)
    with io.atomic_dir(out) as tmp:
        names = [f"gyro.{fmt}", f"star.{fmt}"]
        io.write_gyro(tmp / names[0], tel.gyro)
        io.write_star(tmp / names[1], tel.star)
        for i, h in enumerate(tel.star_heads):
            names.append(f"star_head{i}.{fmt}")
            io.write_star(tmp / names[-1], h)
        if tel.truth is not None:
            names.append(f"truth.{fmt}")
            io.write_truth(tmp / names[-1], tel.truth)
        if tel.meta.bias_truth_rad_s is not None:
            names.append(f"bias_truth.{fmt}")
            bias = np.column_stack([tel.gyro.t, tel.meta.bias_truth_rad_s])
            io.write_table(tmp / names[-1], BIAS_COLUMNS, bias)
        (tmp / "scenario.toml").write_text(tel.meta.scenario or "", encoding="utf-8")
        (tmp / "meta.json").write_text(json.dumps(_meta_json(tel), indent=2) + "\n", encoding="utf-8")
        names += ["scenario.toml", "meta.json"]
    return [out / n for n in names]


def read_telemetry(directory: str | os.PathLike[str]) -> Telemetry:
    """Reads a directory written by :func:`write_telemetry` (or laid out the same way by hand):
    ``gyro`` and ``star`` (CSV or Parquet) are required; ``truth``, ``star_head{i}`` and ``meta.json``
    (true parameters and the segment plan) are read when present. Errors name the file."""
    d = Path(directory)

    def find(stem: str) -> Path | None:
        for ext in ("csv", "parquet"):
            if (d / f"{stem}.{ext}").exists():
                return d / f"{stem}.{ext}"
        return None

    gyro_path, star_path = find("gyro"), find("star")
    if gyro_path is None or star_path is None:
        raise io.TelemetryError(f"{d}: needs gyro.csv|parquet and star.csv|parquet")
    truth_path = find("truth")
    heads: list[StarData] = []
    while (p := find(f"star_head{len(heads)}")) is not None:
        heads.append(io.read_star(p))
    meta = TelemetryMeta()
    segments: list[Segment] = []
    if (d / "meta.json").exists():
        meta, segments = _read_meta_json(d / "meta.json")
    if (d / "scenario.toml").exists():
        meta = replace(meta, scenario=(d / "scenario.toml").read_text())
    return Telemetry(
        io.read_gyro(gyro_path),
        io.read_star(star_path),
        io.read_truth(truth_path) if truth_path else None,
        heads,
        segments,
        meta,
    )


def _read_meta_json(path: Path) -> tuple[TelemetryMeta, list[Segment]]:
    """The metadata and segment plan of a ``meta.json``; errors name the file and the key."""
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise io.TelemetryError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise io.TelemetryError(f"{path}: expected a JSON object at the top level")
    try:
        segments = [Segment(x["name"], x["kind"], float(x["t0_s"]), float(x["t1_s"])) for x in doc.pop("segments", [])]
    except (KeyError, TypeError, ValueError) as exc:
        raise io.TelemetryError(f"{path}: key 'segments': each needs name, kind, t0_s, t1_s ({exc!r})") from None
    try:
        return TelemetryMeta.from_json(doc, str(path)), segments
    except ValueError as exc:
        raise io.TelemetryError(str(exc)) from None
