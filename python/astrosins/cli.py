"""The ``astrosins`` command line (DESIGN.md §3). Each command is a thin shell over the Python API.

Each command imports the modules it uses when it runs, not when this module loads, so that
``astrosins --help`` and the light commands start without matplotlib, Dask or pyarrow (the only
deferred imports of the package besides those of :mod:`astrosins.io`, :mod:`astrosins.montecarlo`
and the package's lazy top level; nothing imports this module back, so they hide no cycle —
``tests/ut_imports.py`` checks the whole graph).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from astrosins import __version__
from astrosins.estimate import METHODS  # light (numpy only): the help texts list the real choices

app = typer.Typer(
    name="astrosins",
    help="Stellar-inertial attitude navigation: simulate, estimate (SINS, MEKF, smoother), calibrate.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)

EXIT_BAD_INPUT = 2
#: ``estimate --strict``: the run report has a warning (the outputs are written).
EXIT_WARNING = 3


@contextlib.contextmanager
def _user_errors(command: str) -> Iterator[None]:
    """Turns bad input (files, values, configuration) into one clear line and exit code 2."""
    try:
        yield
    except (ValueError, OSError, KeyError) as exc:
        # Plain stderr, no wrapping and no markup: the message names file, row and column verbatim.
        typer.echo(f"astrosins {command}: {exc}", err=True)
        raise typer.Exit(EXIT_BAD_INPUT) from None


def _version(value: bool) -> None:
    if value:
        typer.echo(f"astrosins {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """Stellar-inertial attitude navigation toolkit."""


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Output directory (created; files already in it are replaced).")] = Path(
        "astrosins-demo"
    ),
    seed: Annotated[int | None, typer.Option(help="Seed (default: the scenario's).")] = None,
) -> None:
    """The paper's scenario end to end with the embedded defaults; prints a summary table."""
    from rich.progress import Progress, SpinnerColumn, TimeElapsedColumn

    from astrosins import demo as demo_mod
    from astrosins import io

    with _user_errors("demo"):
        io.check_output_dir(out)
    with (
        _user_errors("demo"),
        Progress(
            SpinnerColumn(), "[progress.description]{task.description}", TimeElapsedColumn(), console=console
        ) as bar,
    ):
        task = bar.add_task("astrosins demo", total=demo_mod.STEPS)

        def step(msg: str) -> None:  # called at the start of each stage
            bar.update(task, description=msg, completed=len(started))
            started.append(msg)

        started: list[str] = []
        result = demo_mod.run_demo(out, seed=seed, step=step)
        bar.update(task, completed=demo_mod.STEPS, description="done")
    out_console = _wide_console()
    for title, rows, key in (
        (f"The paper's §9 scenario, seed {result.tel.meta.seed}: errors", demo_mod.summary_rows(result), "estimator"),
        ("Offline calibration (paper §8)", demo_mod.calibration_rows(result), "quantity"),
    ):
        out_console.print(_transposed_table(title, rows, key))
    out_console.print(f"outputs in {out}/: report.html, figures/, estimates, sins.aem, calibration.json, telemetry/")


def _wide_console() -> Console:
    """stdout console; 120 columns when not a terminal (a log file), so tables do not wrap."""
    import sys

    return Console(width=None if sys.stdout.isatty() else 120)


def _transposed_table(title: str, rows: list[dict[str, object]], key: str) -> object:
    """A rich table with one column per row of ``rows`` (named by ``rows[i][key]``), one line per figure."""
    from rich.markup import escape
    from rich.table import Table

    from astrosins.report import fmt

    table = Table(title=escape(title))
    table.add_column("")
    for r in rows:
        table.add_column(escape(str(r[key])), justify="right")
    figures: list[str] = []
    for r in rows:
        figures += [c for c in r if c != key and c not in figures]
    for f in figures:
        table.add_row(escape(f), *(fmt(r[f]) if f in r else "" for r in rows))
    return table


@app.command()
def simulate(
    scenario: Annotated[Path | None, typer.Argument(help="Scenario TOML (default: the paper's).")] = None,
    out: Annotated[Path, typer.Option(help="Output directory (created if missing).")] = Path("telemetry"),
    fmt: Annotated[str, typer.Option("--format", help="File format of the streams: csv or parquet.")] = "csv",
) -> None:
    """Simulate truth motion and sensors; writes gyro, star and truth files."""
    from rich.table import Table

    from astrosins import io
    from astrosins import simulate as sim

    with _user_errors("simulate"):
        if fmt not in ("csv", "parquet"):
            raise ValueError(f"--format must be csv or parquet, got {fmt!r}")
        io.check_output_dir(out)
        try:
            tel = sim.simulate(scenario)
        except sim.ScenarioError as e:
            where = f"{scenario}: " if scenario is not None and not str(e).startswith(str(scenario)) else ""
            raise ValueError(f"{where}{e}; nothing was written") from None
        paths = sim.write_telemetry(tel, out, fmt)
    table = Table(title=f"{tel.meta.name or 'scenario'}: segment plan (max |ω| of the truth)")
    for col in ("segment", "kind", "t0 [s]", "t1 [s]", "max |ω| [°/s]"):
        table.add_column(col, justify="left" if col in ("segment", "kind") else "right")
    for row in sim.segment_table(tel):
        table.add_row(
            row["segment"],
            row["kind"],
            f"{row['t0_s']:.2f}",
            f"{row['t1_s']:.2f}",
            f"{row['max_rate_deg_s']:.3f}",
        )
    out_console = Console()
    out_console.print(table)
    out_console.print(f"wrote {len(paths)} files to {out}: " + ", ".join(p.name for p in paths))


@app.command()
def estimate(
    gyro: Annotated[Path, typer.Option(help="Gyro telemetry (t, dtheta_x..z; CSV or Parquet by extension).")],
    out: Annotated[Path, typer.Option(help="Estimate file to write (.csv, or .parquet/.pq for Parquet).")],
    star: Annotated[
        Path | None,
        typer.Option(help="Star-tracker telemetry (t, q0..q3, optional valid, head). Without it: pure inertial."),
    ] = None,
    method: Annotated[
        str, typer.Option(help=f"{', '.join(METHODS)}; sins-paper = the paper's scheme; only sins* run without --star.")
    ] = "sins",
    config: Annotated[
        Path | None,
        typer.Option(
            help="Estimator configuration TOML (\\[sensors], \\[sins], \\[mekf] tables) "
            "[default: the noise learned from this telemetry, as astrosins characterize]."
        ),
    ] = None,
    initial_quaternion: Annotated[
        str | None,
        typer.Option(
            help="q0,q1,q2,q3 (scalar first): the attitude at the start of the first increment (t0 − Tq); "
            "needed without --star (sins only)."
        ),
    ] = None,
    calibration: Annotated[
        Path | None, typer.Option(help="Calibration JSON (from astrosins calibrate) applied to the gyro.")
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="Run report JSON to write (counts, noise used, NIS, warnings).")
    ] = None,
    strict: Annotated[bool, typer.Option("--strict", help="Exit 3 when the run report has any warning.")] = False,
) -> None:
    """Estimate attitude, rate and bias from telemetry; prints the run report (docs/telemetry.md)."""
    from astrosins import estimate as est_mod
    from astrosins import io, streaming

    with _user_errors("estimate"):
        if method not in est_mod.METHODS:
            raise ValueError(f"unknown method {method!r} (choose from {', '.join(est_mod.METHODS)})")
        io.check_output_file(out, inputs=(gyro, star, config, calibration))
        if report is not None:
            io.check_output_file(report, inputs=(gyro, star, config, calibration))
            if report.resolve() == out.resolve():
                raise ValueError(f"--report {report}: is also the --out estimate file; give another name")
        if star is None and initial_quaternion is None:
            raise ValueError("without --star, pure inertial propagation needs --initial-quaternion q0,q1,q2,q3")
        q0 = est_mod.parse_quaternion(initial_quaternion) if initial_quaternion else None
        cal = None
        if calibration is not None:
            from astrosins.calibrate import read_calibration_json

            cal = read_calibration_json(calibration)
        # Files of any length in bounded memory: read in chunks, rows written as they come (atomically).
        result = streaming.estimate_files(
            method, gyro, star, out, config_path=config, calibration=cal, initial_quaternion=q0,
            epoch=_telemetry_epoch(gyro),
        )  # fmt: skip
        run_report = result.report
        assert run_report is not None
        if report is not None:
            run_report.write_json(report)
    # Plain stderr lines (no markup, no wrapping): a user greps them, the warnings first.
    for line in run_report.warnings:
        typer.echo(line, err=True)
    for line in result.noise_lines:
        typer.echo(line, err=True)
    for line in run_report.summary_lines():
        typer.echo(line, err=True)
    if result.retimed:
        console.print(f"{star}: {result.retimed} star samples retimed onto the gyro clock")
    console.print(f"wrote {out}: {result.rows} estimates ({method})" + (f" and {report}" if report else ""))
    if strict and run_report.warnings:
        typer.echo(f"astrosins estimate: --strict: {len(run_report.warnings)} warning(s)", err=True)
        raise typer.Exit(EXIT_WARNING)


def _telemetry_epoch(gyro: Path) -> str:
    from astrosins.aem import directory_epoch

    return directory_epoch(gyro)


@app.command()
def characterize(
    gyro: Annotated[Path, typer.Option(help="Gyro telemetry (t, dtheta_x..z).")],
    out: Annotated[Path, typer.Option(help="Noise configuration TOML to write (for estimate --config).")],
    star: Annotated[Path | None, typer.Option(help="Star-tracker telemetry (t, q0..q3, optional valid, head).")] = None,
    figure: Annotated[
        Path | None, typer.Option(help="Allan-deviation figure (PNG) [default: beside --out, *_allan.png].")
    ] = None,
    static: Annotated[
        bool, typer.Option(help="A bench recording without motion: raw Allan deviation, Q, N, B and K fitted.")
    ] = False,
) -> None:
    """Learn the gyro (Allan deviation) and star-tracker noise from the telemetry; writes a --config TOML."""
    from rich.markup import escape
    from rich.table import Table

    from astrosins import characterize as ch_mod
    from astrosins import io, noise_report

    fig_path = figure if figure is not None else out.with_name(out.stem + "_allan.png")
    with _user_errors("characterize"):
        io.check_output_file(out, inputs=(gyro, star))
        io.check_output_file(fig_path, inputs=(gyro, star, out))
        g = io.read_gyro(gyro)
        s = None
        if star is not None:
            s = io.read_star(star)
            io.check_same_clock(g, s, gyro, star)
        result = ch_mod.characterize(g, s, static=static)
        sources = f"gyro {gyro}" + (f", star {star}" if star is not None else "")
        noise_report.write_toml(out, result, sources)
        if result.gyro is not None:
            noise_report.plot_allan(result, fig_path)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    table = Table(title="Noise learned from the telemetry")
    for col in ("quantity", "value", "interval / note"):
        table.add_column(col, justify="right" if col == "value" else "left")
    for row in noise_report.summary_rows(result):
        table.add_row(*(escape(c) for c in row))
    _wide_console().print(table)
    console.print(f"wrote {out}" + (f" and {fig_path}" if result.gyro is not None else ""))


@app.command()
def compare(
    gyro: Annotated[Path, typer.Option(help="Gyro telemetry.")],
    star: Annotated[Path, typer.Option(help="Star-tracker telemetry.")],
    truth: Annotated[Path | None, typer.Option(help="Truth file (for errors): CSV/Parquet, or a CCSDS AEM.")] = None,
    config: Annotated[
        Path | None, typer.Option(help="Estimator configuration TOML (\\[sensors], \\[sins], \\[mekf] tables).")
    ] = None,
    calibration: Annotated[Path | None, typer.Option(help="Calibration JSON applied to every estimator.")] = None,
    reference: Annotated[
        Path | None,
        typer.Option(help="CCSDS AEM of another tool: a second table of each estimator's difference from it."),
    ] = None,
    epoch: Annotated[
        str | None,
        typer.Option(
            help="Time of the telemetry's t = 0, to place an AEM on its clock (default: meta.json's epoch; "
            "no Z/UTC/TAI/GPS/TT suffix: in the AEM's time system)."
        ),
    ] = None,
) -> None:
    """Run every estimator on the same telemetry and print them side by side."""
    from astrosins import aemread, io
    from astrosins import compare as cmp
    from astrosins import config as cfg

    with _user_errors("compare"):
        truth_aem = truth if truth is not None and aemread.is_aem_file(truth) else None
        tel = cmp.load_for_compare(gyro, star, None if truth_aem else truth)
        io.check_same_clock(tel.gyro, tel.star, gyro, star)
        if truth_aem is not None:
            tel = aemread.with_aem_truth(tel, truth_aem, epoch or _telemetry_epoch(gyro))
        conf = cfg.load_config(config) if config is not None else cmp.compare_config(tel)
        cal = None
        if calibration is not None:
            from astrosins.calibrate import read_calibration_json

            cal = read_calibration_json(calibration)
        rows = cmp.compare(tel, config=conf, calibration=cal)
        if reference is not None:
            ref = aemread.with_aem_truth(tel, reference, epoch or _telemetry_epoch(gyro), known_bias=False)
            ref_rows = cmp.compare(ref, config=conf, calibration=cal, bound=False)
    title = (
        "Estimators on the same telemetry, "
        + ("calibrated" if cal is not None else "uncalibrated")
        + ("" if truth is not None else " (no truth: errors not available)")
    )
    Console().print(cmp.compare_table(rows, title=title))
    if reference is not None:
        title = (
            f"Difference from the reference attitude ephemeris {reference.name} (not truth; — where it has no rates)"
        )
        Console().print(cmp.compare_table(ref_rows, title=title))


@app.command()
def calibrate(
    gyro: Annotated[Path, typer.Option(help="Gyro telemetry.")],
    star: Annotated[Path, typer.Option(help="Star-tracker telemetry.")],
    out: Annotated[Path, typer.Option(help="Calibration JSON to write.")],
    config: Annotated[
        Path | None,
        typer.Option(help="Sensor noise from this file's [sensors] table (default: learned from the telemetry)."),
    ] = None,
) -> None:
    """Offline calibration of the gyro scale error and the IB/AS misalignment."""
    from rich.markup import escape
    from rich.table import Table

    from astrosins import calibrate as cal_mod
    from astrosins import io
    from astrosins.units import DEG_PER_RAD

    with _user_errors("calibrate"):
        io.check_output_file(out, inputs=(gyro, star))
        noise = cal_mod.RateNoiseModel.from_config(config) if config is not None else None
        g = io.read_gyro(gyro)
        s = io.read_star(star)
        io.check_same_clock(g, s, gyro, star)
        # The rigid joint least-squares estimate is written; the others are shown beside it.
        try:
            result = cal_mod.calibrate(g, s, method="rigid", noise=noise)
        except cal_mod.CalibrationInputError as exc:
            raise ValueError(f"{gyro if exc.stream == 'gyro' else star}: {exc}") from None
        cal_mod.write_calibration_json(out, result)
    for w in result.stats.get("warnings", []):
        typer.echo(f"warning: {w}", err=True)
    table = Table(title=f"Gyro calibration ({result.stats['sample_count']} rate samples)")
    table.add_column("quantity")
    table.add_column("rigid LS m, Δ, b (written)", justify="right")
    table.add_column("joint LS of M, c", justify="right")
    table.add_column("paper: ratio + QUEST", justify="right")
    for row in cal_mod.summary_rows(result):
        table.add_row(*(escape(c) for c in row))
    Console().print(table)
    obs = result.stats["observability"]
    spread = ", ".join(f"{x * DEG_PER_RAD:.3f}" for x in obs["all_spread_rad_s"])
    console.print(f"rate spread per principal direction: {spread} °/s")
    for line in cal_mod.noise_lines(result):
        console.print(escape(line))
    console.print(f"wrote {out}")


#: Exit code of a campaign that stopped before its end (scheduler lost, workers gone): resumable.
EXIT_INTERRUPTED = 4
EXIT_CTRL_C = 130
#: A campaign estimated longer than this needs --yes; one estimated longer than a minute says how long.
MONTECARLO_CONFIRM_S = 3600.0
MONTECARLO_SAY_ESTIMATE_S = 60.0


@app.command()
def montecarlo(
    scenario: Annotated[
        str | None, typer.Argument(help="Scenario TOML, or 'paper' / 'agile' for an embedded one (not with --resume).")
    ] = None,
    runs: Annotated[
        int | None, typer.Option(help="Number of runs (seeds seed0 … seed0 + runs − 1). [default: 100]")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Output directory. [default: montecarlo]")] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="Dask scheduler address, e.g. tcp://host:8786 (default: a local cluster); "
            "an address that is not a Dask scheduler is refused within seconds."
        ),
    ] = None,
    workers: Annotated[int | None, typer.Option(help="Local cluster worker processes (default: CPU count).")] = None,
    seed0: Annotated[int | None, typer.Option(help="Seed of the first run. [default: 1]")] = None,
    methods: Annotated[
        str | None, typer.Option(help=f"Comma-separated estimators ({', '.join(METHODS)}). [default: sins,mekf]")
    ] = None,
    calibration: Annotated[
        str | None, typer.Option(help="estimated (offline calibration first), true, or none. [default: estimated]")
    ] = None,
    resume: Annotated[
        Path | None,
        typer.Option(help="Finish the campaign in this directory (its own settings; finished runs are kept)."),
    ] = None,
    yes: Annotated[bool, typer.Option("--yes", help="Start a campaign estimated to take more than an hour.")] = False,
) -> None:
    """Monte Carlo campaign on Dask: a local cluster by default, or the named scheduler. Each run is
    saved as it arrives (DIR/runs/); a campaign that stops is finished with --resume DIR."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn
    from rich.table import Table

    from astrosins import dask_endpoint
    from astrosins import montecarlo as mc

    with _user_errors("montecarlo"):
        store, out = mc.campaign_store(scenario, runs, out, seed0, methods, calibration, resume)
    spec = store.spec

    def on_estimate(seconds: float, n_workers: int) -> None:  # said before a campaign of a minute or more
        if seconds >= MONTECARLO_SAY_ESTIMATE_S and (yes or seconds <= MONTECARLO_CONFIRM_S):  # else refused
            console.print(f"{spec.runs} runs: about {mc.format_duration(seconds)} on {n_workers} Dask workers")

    with (
        _user_errors("montecarlo"),
        dask_endpoint.quiet_logs(),
        Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        ) as bar,
    ):
        task = bar.add_task("Monte Carlo runs", total=spec.runs, completed=len(store.rows()))
        try:
            campaign = mc.run_campaign(
                spec,
                scheduler=scheduler,
                n_workers=workers,
                store=store,
                max_wall_s=None if yes else MONTECARLO_CONFIRM_S,
                on_estimate=on_estimate,
                on_progress=lambda d, _n: bar.update(task, completed=d),
            )
        except mc.CampaignTooLong as exc:
            raise ValueError(f"{exc}; add --yes to start it") from None
        except mc.CampaignInterrupted as exc:
            bar.stop()
            typer.echo(
                f"astrosins montecarlo: {exc}; the finished runs are kept in {store.runs_dir}; "
                f"finish with: astrosins montecarlo --resume {out}",
                err=True,
            )
            raise typer.Exit(EXIT_CTRL_C if exc.reason == "interrupted" else EXIT_INTERRUPTED) from None
    with _user_errors("montecarlo"):
        paths = mc.write_campaign(campaign, out)
    table = Table(title=f"{spec.runs} runs on {campaign.workers} Dask workers, {campaign.wall_s:.1f} s")
    for col in ("metric", "mean", "std", "median", "p95", "max"):
        table.add_column(col, justify="right" if col != "metric" else "left")
    for key, st in campaign.stats.items():
        if st.get("n", 0) == 0:
            continue
        table.add_row(key, *(f"{st[c]:.4g}" for c in ("mean", "std", "median", "p95", "max")))
    _wide_console().print(table)
    console.print(f"wrote {', '.join(str(p) for p in paths.values())}")


@app.command("export-aem")
def export_aem(
    estimate_file: Annotated[Path, typer.Option("--estimate", help="Estimate file (t, q0..q3; wx..wz for rates).")],
    out: Annotated[Path, typer.Option(help="AEM file to write.")],
    epoch: Annotated[
        str | None,
        typer.Option(
            help="Time of t = 0: 2026-01-01T00:00:00 or day of year 2026-001T00:00:00, optional suffix Z, UTC, "
            "TAI, GPS or TT (else in --time-system). Default: the epoch the estimate file carries."
        ),
    ] = None,
    time_system: Annotated[str, typer.Option(help="TIME_SYSTEM of the records: UTC, TAI, GPS or TT.")] = "UTC",
    aem_version: Annotated[int, typer.Option(help="CCSDS AEM version: 2 (504.0-B-2) or 1 (504.0-B-1).")] = 2,
    attitude_type: Annotated[
        str, typer.Option(help="QUATERNION, or QUATERNION/ANGVEL with the estimate's rates (deg/s, body axes).")
    ] = "QUATERNION",
    epoch_form: Annotated[str, typer.Option(help="Record epochs as calendar dates or doy (2026-001T…).")] = "calendar",
    object_name: Annotated[str, typer.Option(help="OBJECT_NAME.")] = "ASTROSINS_SC",
    object_id: Annotated[str, typer.Option(help="OBJECT_ID (international designator, e.g. 2026-001A).")] = "UNKNOWN",
    center_name: Annotated[str, typer.Option(help="CENTER_NAME.")] = "EARTH",
    ref_frame_a: Annotated[str, typer.Option(help="REF_FRAME_A: the inertial frame of the estimate.")] = "EME2000",
    ref_frame_b: Annotated[str, typer.Option(help="REF_FRAME_B: the body frame.")] = "SC_BODY_1",
    interpolation_method: Annotated[str, typer.Option(help="LINEAR, LAGRANGE or HERMITE.")] = "LINEAR",
    interpolation_degree: Annotated[int, typer.Option(help="INTERPOLATION_DEGREE (1 for LINEAR).")] = 1,
) -> None:
    """Export an estimate as a CCSDS Attitude Ephemeris Message (AEM 2.0 KVN by default)."""
    from astrosins import aem, aemtime, io

    with _user_errors("export-aem"):
        io.check_output_file(out, inputs=(estimate_file,))
        options = aem.AemOptions(
            aem_version,
            attitude_type,
            time_system,
            epoch_form,
            object_name,
            object_id,
            center_name,
            ref_frame_a,
            ref_frame_b,
            interpolation_method,
            interpolation_degree,
        ).checked()
        if epoch is not None:
            aemtime.parse_epoch(epoch, options.time_system)  # a bad --epoch is named as such, before any work
        est = aem.load_estimate(estimate_file)
        try:
            aem.write_aem(out, est, epoch=epoch, source=estimate_file.name, options=options)
        except ValueError as exc:  # what the estimate lacks (an epoch, rows, rates): named by its file
            raise ValueError(f"{estimate_file}: {exc}") from None
    if epoch is not None and est.epoch:
        typer.echo(
            f"note: --epoch {epoch} used in place of the epoch {est.epoch} that {estimate_file.name} carries", err=True
        )
    where = f"epoch from {estimate_file.name}" if epoch is None else "epoch from --epoch"
    console.print(f"wrote {out}: AEM {aem_version}.0, {len(est)} records, {options.time_system} ({where})")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
