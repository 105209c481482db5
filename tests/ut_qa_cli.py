"""QA of the command line as a user with their own files (and a hostile one) meets it: every bad
output path, input path or setting fails before any work with exit code 2, one line naming the
path or key, and nothing (not even a temporary file) left behind (DESIGN.md §3)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import io
from astrosins.cli import app
from astrosins.telemetry import GyroData, StarData

runner = CliRunner()
EXIT_BAD_INPUT = 2


def _files(tmp_path: Path) -> tuple[Path, Path]:
    """A small gyro + star pair on one clock (20 s at 32 Hz, star at 4 Hz; constant rate)."""
    tq, to, w = 1.0 / 32.0, 0.25, np.array([0.001, 0.002, -0.0015])
    t = np.arange(1, 641) * tq
    io.write_gyro(tmp_path / "gyro.csv", GyroData(t, np.tile(w * tq, (len(t), 1))))
    ts = np.arange(0, 81) * to
    ang = np.linalg.norm(w) * ts
    axis = w / np.linalg.norm(w)
    q = np.column_stack([np.cos(ang / 2), np.outer(np.sin(ang / 2), axis)])
    io.write_star(tmp_path / "star.csv", StarData.from_arrays(ts, q))
    return tmp_path / "gyro.csv", tmp_path / "star.csv"


def _no_leftovers(directory: Path) -> None:
    assert not [p.name for p in directory.rglob("*.tmp")], "a temporary file was left behind"


def _bad(args: list[str], *needles: str) -> str:
    r = runner.invoke(app, args)
    assert r.exit_code == EXIT_BAD_INPUT, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert "Traceback" not in r.output
    for n in needles:
        assert n in r.output, r.output
    return r.output


def test_outputs_get_the_usual_permissions_not_owner_only(tmp_path: Path) -> None:
    # mkstemp/mkdtemp create 0600/0700; renamed into place, another user could not read the results.
    # The telemetry here is "recorded" (no simulation meta): write_telemetry raised KeyError on it.
    g, _ = _files(tmp_path)
    assert stat.S_IMODE(g.stat().st_mode) == io.default_mode()
    from astrosins import simulate
    from astrosins.telemetry import Telemetry

    out = tmp_path / "sim"
    simulate.write_telemetry(Telemetry(io.read_gyro(g), io.read_star(tmp_path / "star.csv")), out)
    assert stat.S_IMODE(out.stat().st_mode) == io.default_mode(directory=True)
    assert stat.S_IMODE((out / "gyro.csv").stat().st_mode) == io.default_mode()


@pytest.mark.parametrize("method", ["sins", "mekf"])
def test_estimate_out_is_a_directory(tmp_path: Path, method: str) -> None:
    g, s = _files(tmp_path)
    (tmp_path / "est").mkdir()
    out = _bad(
        ["estimate", "--gyro", str(g), "--star", str(s), "--method", method, "--out", str(tmp_path / "est")],
        "is a directory",
    )
    assert ".tmp" not in out  # the message names the user's path, never the temporary one
    _no_leftovers(tmp_path)


def test_estimate_out_below_a_file(tmp_path: Path) -> None:
    g, s = _files(tmp_path)
    _bad(
        ["estimate", "--gyro", str(g), "--star", str(s), "--out", str(g / "e.csv")],
        str(g),
        "is a file, not a directory",
    )
    _no_leftovers(tmp_path)


def test_input_is_a_directory(tmp_path: Path) -> None:
    _, s = _files(tmp_path)
    (tmp_path / "adir").mkdir()
    _bad(
        ["estimate", "--gyro", str(tmp_path / "adir"), "--star", str(s), "--out", str(tmp_path / "e.csv")],
        "adir: is a directory",
    )
    assert not (tmp_path / "e.csv").exists()


def test_gyro_with_one_row_names_the_file(tmp_path: Path) -> None:
    _, s = _files(tmp_path)
    one = tmp_path / "one.csv"
    one.write_text("t,dtheta_x,dtheta_y,dtheta_z\n0.03125,0,0,0\n")
    for method in ("sins", "mekf"):
        _bad(
            ["estimate", "--gyro", str(one), "--star", str(s), "--method", method, "--out", str(tmp_path / "e.csv")],
            "one.csv",
            "at least 2",
        )
    assert not (tmp_path / "e.csv").exists()


@pytest.mark.parametrize(
    ("toml", "key"),
    [
        ("[mekf]\nbogus = 1\n", "bogus"),  # a [mekf] typo while the SINS runs was ignored
        ("[sins]\nbogus = 1\n", "bogus"),  # a [sins] typo while the MEKF runs was ignored
        ('[sins]\ntp_s = "a"\n', "tp_s"),  # wrong type reached the native code
        ("[sins]\nsg_in_integration = 1\n", "sg_in_integration"),
    ],
)
@pytest.mark.parametrize("method", ["sins", "mekf"])
def test_config_tables_checked_whichever_method(tmp_path: Path, toml: str, key: str, method: str) -> None:
    g, s = _files(tmp_path)
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(toml)
    args = ["estimate", "--gyro", str(g), "--star", str(s), "--method", method, "--config", str(cfg)]
    _bad([*args, "--out", str(tmp_path / "e.csv")], "cfg.toml", key)
    assert not (tmp_path / "e.csv").exists()


def test_calibrate_and_export_check_out_first(tmp_path: Path) -> None:
    g, s = _files(tmp_path)
    (tmp_path / "d").mkdir()
    _bad(["calibrate", "--gyro", str(g), "--star", str(s), "--out", str(tmp_path / "d")], "is a directory")
    # export-aem: the output is checked before the (bad) estimate file is even read
    _bad(["export-aem", "--estimate", str(g), "--out", str(tmp_path / "d")], "is a directory")
    _no_leftovers(tmp_path)


def test_export_aem_empty_epoch_is_an_error(tmp_path: Path) -> None:
    g, s = _files(tmp_path)
    est = tmp_path / "e.csv"
    assert runner.invoke(app, ["estimate", "--gyro", str(g), "--star", str(s), "--out", str(est)]).exit_code == 0
    _bad(["export-aem", "--estimate", str(est), "--out", str(tmp_path / "a.aem"), "--epoch", ""], "epoch")
    assert not (tmp_path / "a.aem").exists()


@pytest.mark.parametrize("command", ["demo", "simulate"])
def test_directory_outputs_that_are_files(tmp_path: Path, command: str) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    _bad([command, "--out", str(afile)], "afile", "is a file")
    _bad([command, "--out", str(afile / "sub")], "is a file, not a directory")
    assert afile.read_text() == "x"


def test_montecarlo_bad_out_workers_and_scheduler(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    _bad(["montecarlo", "paper", "--runs", "1", "--workers", "1", "--out", str(afile)], "is a file")
    _bad(["montecarlo", "paper", "--runs", "1", "--workers", "0", "--out", str(tmp_path / "mc")], "worker")
    _bad(["montecarlo", "paper", "--runs", "1", "--scheduler", "garbage", "--out", str(tmp_path / "mc")], "garbage")
    assert not (tmp_path / "mc").exists()


def test_unreachable_scheduler_fails_fast() -> None:
    from astrosins import montecarlo as mc
    from astrosins.simulate import resolve_scenario

    spec = mc.CampaignSpec(resolve_scenario("paper"), 1)
    # Port 1 on the loopback: nothing listens there; the timeout bounds the wait.
    with pytest.raises(ValueError, match=r"Dask scheduler 'tcp://127\.0\.0\.1:1': nothing listens at 127\.0\.0\.1:1"):
        mc.run_campaign(spec, scheduler="tcp://127.0.0.1:1", connect_timeout_s=0.5)


def test_help_shows_table_names_and_defaults() -> None:
    # rich took "[sensors]" for markup and printed "(, , )"
    for command in ("compare", "estimate"):
        r = runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"})
        assert r.exit_code == 0
        assert "[sensors], [sins], [mekf]" in r.output, r.output
    r = runner.invoke(app, ["export-aem", "--help"], env={"COLUMNS": "200"})
    assert "2026-01-01T00:00:00" in r.output


def test_top_level_api_is_lazy_and_complete() -> None:
    code = (
        "import sys, astrosins\n"
        "heavy = [m for m in ('matplotlib', 'dask', 'pyarrow', 'distributed', 'astropy') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "from astrosins import read_gyro, run_sins, run_mekf, run_smoother, GyroData, load_config\n"
        "import astrosins.io, astrosins.sins, astrosins.baselines\n"
        "assert read_gyro is astrosins.io.read_gyro and run_sins is astrosins.sins.run_sins\n"
        "assert run_mekf is astrosins.baselines.run_mekf\n"
        "assert callable(astrosins.simulate.simulate) and callable(astrosins.calibrate.calibrate)\n"
        "assert set(astrosins.__all__) <= set(dir(astrosins))\n"
        "try:\n    astrosins.nope\nexcept AttributeError:\n    pass\nelse:\n    raise SystemExit('no error')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ}, check=False)
    assert r.returncode == 0, r.stderr


def test_native_from_dcm_rejects_nan() -> None:
    from astrosins import _native

    c = np.tile(np.eye(3), (2, 1, 1))
    c[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match="matrix 1 has a non-finite entry"):
        _native.quat_from_dcm(c)
    np.testing.assert_allclose(_native.quat_from_dcm(c[:1]), [[1.0, 0.0, 0.0, 0.0]])


@pytest.mark.parametrize("which", ["gyro", "star"])
def test_out_naming_an_input_is_refused(tmp_path: Path, which: str) -> None:
    # `--out gyro.csv` replaced the user's telemetry with the estimate, atomically and silently.
    g, s = _files(tmp_path)
    before = (g.read_bytes(), s.read_bytes())
    target = g if which == "gyro" else s
    for command in ("estimate", "calibrate"):
        _bad([command, "--gyro", str(g), "--star", str(s), "--out", str(target)], "is also an input file")
    assert (g.read_bytes(), s.read_bytes()) == before


def test_huge_scenario_is_refused_up_front(tmp_path: Path) -> None:
    # A typo'd end time (1e9 s) made the native validation run for ever and the run exhaust memory.
    from astrosins import simulate

    text = simulate.default_scenario_text().replace("t1_s = 240.0", "t1_s = 1e9")
    assert "1e9" in text
    p = tmp_path / "huge.toml"
    p.write_text(text)
    _bad(["simulate", str(p), "--out", str(tmp_path / "tel")], "huge.toml", "gyro samples", "simulate shorter passes")
    assert not (tmp_path / "tel").exists()


def test_help_lists_every_method() -> None:
    # the --method help had a hand-written list that missed a method added later
    from astrosins.estimate import METHODS

    for command in ("estimate", "montecarlo"):
        r = runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"})
        assert r.exit_code == 0
        for m in METHODS:
            assert m in r.output, (command, m)
