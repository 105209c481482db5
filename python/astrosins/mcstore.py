"""The on-disk store of a Monte Carlo campaign: each run saved as it arrives, so nothing finished is
lost when the scheduler, a worker or the command itself dies, and ``--resume`` finishes the rest.

Layout of the output directory::

    campaign.json        what every run shares (scenario text, runs, seed0, methods, calibration,
                         overrides) and the astrosins version that ran it
    runs/seed-<N>.json   the result row of the run with seed N (written atomically)

A run is a pure function of the campaign and its seed (``montecarlo.run_one``), so a resumed
campaign gives the rows an uninterrupted one gives (the measured costs aside). A store written by
another astrosins version is not resumed: its rows might not be reproduced.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from astrosins.atomic import atomic_path, sweep_stale

CALIBRATION_MODES = ("estimated", "true", "none")
DEFAULT_METHODS = ("sins", "mekf")
FORMAT = "astrosins-montecarlo/1"
CAMPAIGN_FILE = "campaign.json"
RUNS_DIR = "runs"
_RUN_FILE = re.compile(r"^seed-(-?\d+)\.json$")


@dataclass(frozen=True)
class CampaignSpec:
    """What every run of a campaign shares; run ``i`` uses seed ``seed0 + i``."""

    scenario_text: str
    runs: int
    seed0: int = 1
    methods: tuple[str, ...] = DEFAULT_METHODS
    calibration: str = "estimated"
    overrides: dict[str, Any] = field(default_factory=dict)  # scenario keys, as astrosins.simulate.simulate

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError(f"runs = {self.runs}: at least one run")
        if self.calibration not in CALIBRATION_MODES:
            raise ValueError(f"calibration = {self.calibration!r}: one of {', '.join(CALIBRATION_MODES)}")
        from astrosins.estimate import METHODS

        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {', '.join(bad)} (choose from {', '.join(METHODS)})")


class StoreError(ValueError):
    """A campaign directory that cannot be resumed or reused as it is; the message names it."""


def _version() -> str:
    from astrosins import __version__

    return str(__version__)


class RunStore:
    """The runs of one campaign in ``directory`` (see the module doc)."""

    def __init__(self, directory: str | Path, spec: Any) -> None:
        self.directory = Path(directory)
        self.spec = spec
        self.runs_dir = self.directory / RUNS_DIR
        self._fresh = False  # True until the first save of a store made by create()

    # ----------------------------------------------------------------------------- opening

    @classmethod
    def create(cls, directory: str | Path, spec: Any) -> RunStore:
        """A fresh store for ``spec``; nothing is written before the first run is saved (a refused
        campaign leaves nothing). A directory holding an unfinished campaign is refused (finish it
        with ``--resume``); the run files of a finished one are replaced at the first save."""
        directory = Path(directory)
        if (directory / CAMPAIGN_FILE).exists():
            try:
                old = cls.open(directory)
                left = old.spec.runs - len(old.rows())
            except StoreError:  # another version or not readable: nothing that could be resumed
                left = 0
            if left > 0:
                raise StoreError(
                    f"{directory}: holds an unfinished campaign ({left} of {old.spec.runs} runs left); finish it "
                    f"with --resume {directory}, or write this one elsewhere"
                )
        store = cls(directory, spec)
        store._fresh = True
        return store

    def _initialise(self) -> None:
        """First save of a fresh store: the run files of an earlier campaign go, campaign.json is written."""
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        for p in self.runs_dir.iterdir():
            if _RUN_FILE.match(p.name):
                p.unlink()
        doc = {"format": FORMAT, "astrosins_version": _version(), "spec": asdict(self.spec)}
        with atomic_path(self.directory / CAMPAIGN_FILE) as tmp:
            tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        self._fresh = False

    @classmethod
    def open(cls, directory: str | Path) -> RunStore:
        """The store of an earlier campaign in ``directory`` (``--resume``)."""
        from astrosins.io import TelemetryError, read_text

        directory = Path(directory)
        path = directory / CAMPAIGN_FILE
        if not path.is_file():
            raise StoreError(f"{directory}: no {CAMPAIGN_FILE}, not a Monte Carlo campaign directory to resume")
        try:
            doc = json.loads(read_text(path))
            if doc.get("format") != FORMAT:
                raise StoreError(f"{path}: format {doc.get('format')!r}, expected {FORMAT!r}")
            spec = CampaignSpec(**{**doc["spec"], "methods": tuple(doc["spec"]["methods"])})
        except (TelemetryError, json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
            raise StoreError(f"{path}: not a readable campaign file ({exc})") from None
        if doc.get("astrosins_version") != _version():
            raise StoreError(
                f"{path}: the campaign was run by astrosins {doc.get('astrosins_version')}, this is {_version()}; "
                "its runs might not be reproduced: start it afresh"
            )
        return cls(directory, spec)

    # ------------------------------------------------------------------------------- rows

    def path_of(self, seed: int) -> Path:
        return self.runs_dir / f"seed-{seed}.json"

    def save(self, row: dict[str, float]) -> None:
        """Writes one run's row, atomically (a killed write leaves no half file)."""
        if self._fresh:
            self._initialise()
        with atomic_path(self.path_of(int(row["seed"]))) as tmp:
            tmp.write_text(json.dumps(row) + "\n", encoding="utf-8")

    def rows(self) -> dict[int, dict[str, float]]:
        """The saved rows by seed, for the campaign's seeds only; an unreadable file is not a row
        (the run is done again). Stale temporaries of killed writers are removed on the way."""
        if self._fresh or not self.runs_dir.is_dir():
            return {}
        sweep_stale(self.runs_dir, force=True)
        seeds = range(self.spec.seed0, self.spec.seed0 + self.spec.runs)
        out: dict[int, dict[str, float]] = {}
        for p in self.runs_dir.iterdir():
            m = _RUN_FILE.match(p.name)
            if not m or int(m.group(1)) not in seeds:
                continue
            try:
                row = json.loads(p.read_text(encoding="utf-8"))
                ok = isinstance(row, dict) and int(row.get("seed", math.nan)) == int(m.group(1))
            except (OSError, ValueError, TypeError):
                ok = False
            if ok:
                out[int(m.group(1))] = {str(k): float(v) for k, v in row.items()}
        return out
