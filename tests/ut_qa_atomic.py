"""QA: multi-file outputs (simulate's telemetry directory, a Monte Carlo campaign) are all or none —
a failure part-way leaves the target directory exactly as it was, and no temporary directory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from astrosins import io
from astrosins.telemetry import GyroData, StarData, Telemetry


def _listing(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def test_atomic_dir_moves_everything_or_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("kept")
    with pytest.raises(RuntimeError), io.atomic_dir(out) as tmp:
        (tmp / "a.csv").write_text("1")
        raise RuntimeError("failure after the first file")
    assert _listing(tmp_path) == ["out", "out/mine.txt"]
    with io.atomic_dir(out) as tmp:
        (tmp / "a.csv").write_text("1")
    assert _listing(out) == ["a.csv", "mine.txt"]
    with io.atomic_dir(tmp_path / "new") as tmp:  # a missing target is created by one rename
        (tmp / "b.csv").write_text("2")
    assert _listing(tmp_path / "new") == ["b.csv"]
    assert not list(tmp_path.glob(".*.tmp"))


def test_campaign_write_failure_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from astrosins import montecarlo as mc
    from astrosins import plots
    from astrosins.simulate import resolve_scenario

    rows = [{"seed": float(s), "sins.bias_rms_rel_pct": 1.0 + 0.1 * s} for s in (1, 2, 3)]
    campaign = mc.Campaign(mc.CampaignSpec(resolve_scenario("paper"), 3, methods=("sins",)), rows, mc.statistics(rows))

    def broken(*_a: object, **_k: object) -> Path:
        raise OSError("disk full")

    monkeypatch.setattr(plots, "save", broken)  # fails after runs.csv and summary.json were written
    with pytest.raises(OSError, match="disk full"):
        mc.write_campaign(campaign, tmp_path / "mc")
    assert _listing(tmp_path) == []
    monkeypatch.undo()
    paths = mc.write_campaign(campaign, tmp_path / "mc")
    assert sorted(p.name for p in paths.values()) == ["histograms.png", "report.html", "runs.csv", "summary.json"]
    assert all(p.parent == tmp_path / "mc" and p.is_file() for p in paths.values())


def test_telemetry_write_failure_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from astrosins import simulate

    t = np.arange(1, 33) / 32.0
    tel = Telemetry(GyroData(t, np.zeros((32, 3))), StarData.from_arrays(t[::8], np.tile([1.0, 0, 0, 0], (4, 1))))
    out = tmp_path / "tel"
    out.mkdir()
    (out / "gyro.csv").write_text("old")

    def broken(*_a: object, **_k: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(io, "write_star", broken)  # after gyro.csv was written
    with pytest.raises(OSError, match="disk full"):
        simulate.write_telemetry(tel, out)
    assert _listing(tmp_path) == ["tel", "tel/gyro.csv"] and (out / "gyro.csv").read_text() == "old"


def test_atomic_dir_into_the_current_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``--out .`` (the current directory, a path with no name) works and keeps what is there."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kept.txt").write_text("x")
    with io.atomic_dir(".") as tmp:
        (tmp / "gyro.csv").write_text("t\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gyro.csv", "kept.txt"]
