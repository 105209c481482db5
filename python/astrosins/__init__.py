"""astrosins — stellar-inertial attitude navigation for agile Earth-observation satellites.

Conventions (DESIGN.md §2, CONVENTIONS.md): quaternions scalar first, Hamilton product,
``v_I = Λ ∘ v_B ∘ Λ̃``, ``Λ̇ = ½ Λ ∘ ω_b``; SI units inside (rad, rad/s, s).

The usual entry points are importable from here; each is loaded on first use, so ``import astrosins``
stays fast (no matplotlib, Dask or pyarrow until a function needs them)::

    from astrosins import read_gyro, read_star, run_sins, run_mekf, write_estimate
    tel = astrosins.simulate.simulate()          # the submodules too: simulate, calibrate, estimate, ...
"""

from __future__ import annotations

import importlib
from typing import Any

from astrosins import attitude
from astrosins._native import __version__

# name → module that defines it (loaded lazily by __getattr__, PEP 562).
_LAZY = {
    **dict.fromkeys(("read_gyro", "read_star", "read_truth", "read_estimate", "write_estimate"), "io"),
    **dict.fromkeys(("read_telemetry", "write_telemetry"), "simulate"),
    **dict.fromkeys(("run_sins", "SinsConfig"), "sins"),
    **dict.fromkeys(("run_mekf", "run_smoother", "MekfConfig"), "baselines"),
    **dict.fromkeys(("read_calibration_json", "write_calibration_json"), "calibrate"),
    **dict.fromkeys(("EstimatorConfig", "load_config"), "config"),
    **dict.fromkeys(
        (
            "GyroData",
            "StarData",
            "TruthData",
            "EstimateData",
            "Telemetry",
            "TelemetryMeta",
            "Calibration",
            "SensorNoise",
        ),
        "telemetry",
    ),
    **dict.fromkeys(("write_aem", "read_aem"), "aem"),
    "summary": "metrics",
}
# Submodules reachable as attributes (``astrosins.simulate.simulate()``) without an explicit import.
# ``simulate``, ``calibrate`` and ``estimate`` are module names, so their functions are not re-exported.
_SUBMODULES = (
    "aem aemread aemtime baselines calibrate compare config demo estimate io metrics montecarlo plots report "
    "simulate sins telemetry units"
).split()

__all__ = ["__version__", "attitude", *_LAZY, *_SUBMODULES]


def __getattr__(name: str) -> Any:  # type checkers see the lazy names as Any
    if name in _LAZY:
        value = getattr(importlib.import_module(f"astrosins.{_LAZY[name]}"), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"astrosins.{name}")
    else:
        raise AttributeError(f"module 'astrosins' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
