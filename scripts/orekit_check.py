"""OPTIONAL cross-check (not run by CI or `make test`): astrosins AEM files read by Orekit 13.

Needs Java 17 and Maven (Orekit 13.1 and Hipparchus come from Maven Central on first use). Writes
AEMs of the paper's scenario SINS estimate (the demo's export), of a 240 s pass across the
2016-12-31 leap second, of a +90° turn about z, in AEM 2.0 and 1.0 and in UTC, TAI, GPS and TT;
reads each with Orekit (scripts/orekit_check/) and prints how far Orekit's records are from the
estimate: time (elapsed SI seconds from the epoch), attitude (Orekit's rotation from the external
frame to the body, which must be astrosins' Λ itself) and rate (body axes).

Orekit's UTC needs a leap-second table: it is written here, in the USNO ``tai-utc.dat`` layout,
from the IERS table that astropy ships (astropy-iers-data). Run: ``.venv/bin/python scripts/orekit_check.py``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from astrosins import aem, simulate, sins
from astrosins.config import noise_from_telemetry
from astrosins.telemetry import EstimateData

HERE = Path(__file__).resolve().parent / "orekit_check"
MONTHS = "JAN FEB MAR APR MAY JUN JUL AUG SEP OCT NOV DEC".split()


def write_tai_utc(directory: Path) -> None:
    """The integral leap seconds since 1972 as USNO tai-utc.dat lines (enough for dates after 1972)."""
    from astropy.time import Time
    from astropy.utils import iers

    table = iers.LeapSeconds.auto_open()
    lines = []
    for row in table:
        if row["year"] < 1972:
            continue
        jd = Time(f"{row['year']:04d}-{row['month']:02d}-01T00:00:00", scale="utc").jd
        lines.append(
            f" {row['year']:4d} {MONTHS[row['month'] - 1]}  1 =JD {jd:9.1f}  TAI-UTC= {float(row['tai_utc']):7.1f}"
            "       S + (MJD - 41317.) X 0.0      S"
        )
    (directory / "tai-utc.dat").write_text("\n".join(lines) + "\n")


def build() -> str:
    """Compiles AemCheck.java; returns the Java class path."""
    cp_file = HERE / "target" / "classpath.txt"
    subprocess.run(
        ["mvn", "-q", "-f", str(HERE / "pom.xml"), "dependency:build-classpath", f"-Dmdep.outputFile={cp_file}"],
        check=True,
    )
    classes = HERE / "target" / "classes"
    classes.mkdir(parents=True, exist_ok=True)
    cp = cp_file.read_text().strip()
    src = HERE / "src" / "main" / "java" / "astrosins" / "AemCheck.java"
    subprocess.run(["javac", "-d", str(classes), "-cp", cp, str(src)], check=True)
    return f"{classes}:{cp}"


def orekit_read(cp: str, data: Path, path: Path, epoch: str, time_system: str) -> tuple[list[str], np.ndarray]:
    out = subprocess.run(
        ["java", "-cp", cp, "astrosins.AemCheck", str(data), str(path), epoch, time_system],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    notes = [x for x in out.splitlines() if x.startswith("#")]
    rows = np.array([[float(v) for v in x.split()] for x in out.splitlines() if x and not x.startswith("#")])
    return notes, rows


def compare(name: str, est: EstimateData, notes: list[str], rows: np.ndarray, rates: bool) -> None:
    dt_max = float(np.max(np.abs(rows[:, 0] - est.t)))
    q = rows[:, 1:5]
    dq = float(np.max(np.min([np.abs(q - est.q).max(axis=1), np.abs(q + est.q).max(axis=1)], axis=0)))
    dw = float(np.max(np.abs(rows[:, 5:8] - est.omega))) if rates else float("nan")
    late = int(np.sum(np.abs(rows[:, 0] - est.t) > 0.5))
    print(f"{name:34s} records {len(rows):5d}  max|Δt| {dt_max:.1e} s  late by ≥0.5 s: {late:4d}  "
          f"max|Δq| {dq:.1e}  max|Δω| {dw:.1e} rad/s")  # fmt: skip
    for n in notes:
        print(f"{'':34s} {n}")


def main() -> int:
    tel = simulate.simulate(None, seed=1)
    demo = replace(sins.run_sins(tel.gyro, tel.star, noise=noise_from_telemetry(tel)), epoch=str(tel.meta.epoch))
    leap = replace(demo, epoch="2016-12-31T23:58:00Z")
    n = 9
    half = 0.25 * np.pi * np.linspace(0.0, 1.0, n)  # +90° about z in 8 s
    turn = EstimateData(
        np.linspace(0.0, 8.0, n),
        np.column_stack([np.cos(half), 0 * half, 0 * half, np.sin(half)]),
        np.tile([0.0, 0.0, np.pi / 16.0], (n, 1)),
        np.zeros((n, 3)),
        "sins",
        epoch="2026-03-20T10:00:00Z",
    )
    cases = [
        ("demo (paper scenario) 2.0 ANGVEL", demo, {"attitude_type": "QUATERNION/ANGVEL"}),
        ("leap second 2.0 UTC", leap, {}),
        ("leap second 1.0 UTC", leap, {"version": 1}),
        ("leap second 2.0 TAI doy", leap, {"time_system": "TAI", "epoch_form": "doy"}),
        ("leap second 2.0 GPS", leap, {"time_system": "GPS"}),
        ("leap second 2.0 TT", leap, {"time_system": "TT"}),
        ("+90° about z 2.0 ANGVEL", turn, {"attitude_type": "QUATERNION/ANGVEL"}),
    ]
    cp = build()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp)
        write_tai_utc(data)
        for name, est, opts in cases:
            path = data / "x.aem"
            aem.write_aem(path, est, **opts)
            utc_epoch = est.epoch.removesuffix("Z")
            notes, rows = orekit_read(cp, data, path, utc_epoch, "UTC")
            compare(name, est, notes, rows, "attitude_type" in opts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
