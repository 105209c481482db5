"""Telemetry in the astrosins contract (DESIGN.md §3) from Basilisk's own dynamics and sensor models.

Basilisk (AVSLab, ``pip install bsk``) models used, by source file of its repository:

- ``src/simulation/dynamics/spacecraft`` — rigid hub, RK4 with a step ≤ 10 ms that divides Tq;
- ``src/simulation/dynamics/reactionWheels`` (``ReactionWheelStateEffector``, ``JitterSimple``) — a
  four-wheel pyramid spinning at ``wheel_hz`` (alternate signs, near null motion) with a dynamic
  imbalance U_d sized for ``jitter_arcsec`` (U_d ≈ θ·I: the body's response above the control
  bandwidth); the wheel speeds are the jitter tones;
- FSW at 10 Hz: ``inertial3D`` → ``mrpRotation`` (reference rate, updated every 0.1 s from
  :func:`basilisk_scenario.rate_command`) → ``attTrackingError`` (on ``simpleNav``, no nav noise) →
  ``mrpFeedback`` → ``rwMotorTorque``;
- ``src/simulation/sensors/imuSensor`` — ``DRFramePlatform`` is the principal rotation vector (angle·axis)
  of [P(t) P(t − Tq)] (``computePlatformDR``: C2PRV of the DCM between consecutive IMU calls) plus
  (errors)·Tq, times ``gyroScale``. With ``dcm_PB`` = S^Δ and ``gyroScale`` = 1 − m it is eq. (1):
  i = (1 − m)[S^Δ φ_B + (n + b_P)·Tq], so ``senRotBias`` b_P = −S^Δ b^g (Basilisk adds the bias, eq. (1)
  subtracts it). Its Gauss–Markov error is white (``AMatrixGyro`` = 0: ARW) or a walk (= I), not both:
  a second IMU with the walk and a noise-free third one (same S^Δ, m) give the bias walk exactly as
  i_white + i_walk − i_clean (the model is linear in its errors). φ_B is the rotation vector of the
  increment, astrosins's increment is ∫ω dt: they differ by the non-commutativity term ½∫α×ω dt
  (Bortz), measured ≪ the gyro noise (docs/independent-validation.md).
- ``src/simulation/sensors/starTracker`` — ``qInrtl2Case`` = β of ``dcm_CB``·[B'N], B' the body turned
  by a body-axes error rotation vector drawn white (``AMatrix`` = 0) with covariance P Pᵀ,
  P = C(μ)·diag(σ, σ, k·σ) (cross-boresight σ, about the case z boresight k·σ).

The time tags are Basilisk's integer nanoseconds / 1e9 + ``clock_offset_s``. Conventions:
:mod:`basilisk_scenario`.
"""

from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from astrosins.telemetry import GyroData, Segment, StarData, Telemetry, TruthData

from .basilisk_scenario import (
    NS_PER_S,
    RAD_PER_ARCSEC,
    RAD_PER_DEG,
    BasiliskScenario,
    head_mount,
    initial_mrp,
    misalignment_dcm,
    motion_plan,
    mrp_to_quaternion,
    quat_conj,
    quat_mul,
    quaternion_to_dcm,
    rate_command,
    segments,
    sign_continuous,
)

#: The largest RK4 step of the dynamics [s]: ≥ 10 steps per period of a 10 Hz jitter tone (RK4 phase
#: error ≈ (ωh)⁵/120 ≈ 1e-3 rad per step there). The sensors read the integrated states, so truth, gyro
#: and star agree whatever the step; it only sets how closely the motion solves the ODE.
DYN_STEP_MAX_S = 0.010
#: Flight software (guidance and control) period [ns].
FSW_NS = 100_000_000
#: Hub inertia [kg m²] (a small agile satellite) and the MRP feedback design (ω_n, ζ).
INERTIA_KG_M2 = (30.0, 25.0, 20.0)
CONTROL_WN_RAD_S = 0.6
CONTROL_ZETA = 0.9
#: Pyramid of four wheels, spin axes 54.74° from body z at 45° + k·90° azimuth; null vector (1, −1, 1, −1):
#: the wheels' speed signs.
PYRAMID_TILT_RAD = math.acos(1.0 / math.sqrt(3.0))
NULL_MOTION = (1.0, -1.0, 1.0, -1.0)
#: Wheel torque limit [N m] (above the HR16's 0.2 N m: the slews need ≈ 0.35 N m in total).
WHEEL_U_MAX_NM = 0.4


@dataclass(frozen=True)
class BasiliskRun:
    """What Basilisk recorded, in its own units and frames (ns, σ_BN, rad, β_CN)."""

    t_ns: np.ndarray  # (N+1,) IMU / truth instants k·Tq, k = 0..N
    sigma_bn: np.ndarray  # (N+1, 3)
    omega_bn_b: np.ndarray  # (N+1, 3) rad/s
    dr_meas: np.ndarray  # (N+1, 3) DRFramePlatform, white noise + bias (row 0 is Basilisk's zero message)
    dr_walk: np.ndarray | None  # (N+1, 3) the walk IMU
    dr_clean: np.ndarray  # (N+1, 3) the error-free IMU
    star_t_ns: list[np.ndarray]  # per head: timeTag
    star_q_case: list[np.ndarray]  # per head: qInrtl2Case (β_CN)
    wheel_hz: np.ndarray  # (M, 4) wheel speeds every FSW step [Hz] (empty for "spin")
    wall_s: float


def _dyn_step_ns(tq_ns: int) -> int:
    n = max(1, math.ceil(tq_ns / (DYN_STEP_MAX_S * NS_PER_S)))
    while tq_ns % n:
        n += 1
    return tq_ns // n


def _imu(imuSensor: Any, scn: BasiliskScenario, name: str, seed: int) -> Any:
    imu = imuSensor.ImuSensor()
    imu.ModelTag = name
    imu.RNGSeed = seed
    imu.dcm_PB = misalignment_dcm(scn)
    imu.gyroScale = [1.0 - scn.scale_error] * 3
    imu.setAMatrixGyro(np.zeros((3, 3)))
    return imu


def _add_wheels(sim: Any, scn: BasiliskScenario, sc: Any) -> tuple[Any, Any]:
    from Basilisk.architecture import messaging
    from Basilisk.simulation import reactionWheelStateEffector
    from Basilisk.utilities import simIncludeRW

    factory = simIncludeRW.rwFactory()
    model = messaging.JitterSimple if scn.jitter_arcsec > 0 else messaging.BalancedWheels
    u_d = scn.jitter_arcsec * RAD_PER_ARCSEC * float(np.mean(INERTIA_KG_M2))
    for k, (sign, hz) in enumerate(zip(NULL_MOTION, scn.wheel_hz, strict=True)):
        az = math.radians(45.0 + 90.0 * k)
        g = [math.sin(PYRAMID_TILT_RAD) * math.cos(az), math.sin(PYRAMID_TILT_RAD) * math.sin(az)]
        g.append(math.cos(PYRAMID_TILT_RAD))
        rw = factory.create(
            "Honeywell_HR16",
            g,
            maxMomentum=50.0,
            Omega=sign * hz * 60.0,  # RPM
            RWModel=model,
            u_max=WHEEL_U_MAX_NM,
        )
        rw.U_d, rw.U_s = u_d, 0.0
    eff = reactionWheelStateEffector.ReactionWheelStateEffector()
    eff.ModelTag = "wheels"
    factory.addToSpacecraft(eff.ModelTag, eff, sc)
    sim.AddModelToTask("dyn", eff, 90)
    return factory, eff


def _add_control(sim: Any, scn: BasiliskScenario, sc: Any, factory: Any, eff: Any, sigma0: np.ndarray) -> Any:
    """Guidance and MRP feedback on the wheels; returns the ``mrpRotation`` module (rate commands)."""
    from Basilisk.architecture import messaging
    from Basilisk.fswAlgorithms import attTrackingError, inertial3D, mrpFeedback, mrpRotation, rwMotorTorque
    from Basilisk.simulation import simpleNav

    nav = simpleNav.SimpleNav()
    nav.ModelTag = "nav"
    nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    sim.AddModelToTask("dyn", nav, 80)
    ref0 = inertial3D.inertial3D()
    ref0.ModelTag = "ref0"
    ref0.sigma_R0N = list(sigma0)
    rot = mrpRotation.mrpRotation()
    rot.ModelTag = "rot"
    w0 = rate_command(motion_plan(scn), 0.0)
    rot.omega_RR0_R = list(w0)
    # mrpRotation integrates with dt = 0 on its first two calls: start one FSW step ahead (σ ≈ θ/4).
    rot.mrpSet = list(w0 * (FSW_NS / NS_PER_S) / 4.0)
    rot.attRefInMsg.subscribeTo(ref0.attRefOutMsg)
    err = attTrackingError.attTrackingError()
    err.ModelTag = "err"
    err.attNavInMsg.subscribeTo(nav.attOutMsg)
    err.attRefInMsg.subscribeTo(rot.attRefOutMsg)
    ctl = mrpFeedback.mrpFeedback()
    ctl.ModelTag = "ctl"
    i_mean = float(np.mean(INERTIA_KG_M2))
    # Small angles: I θ̈ + P θ̇ + (K/4) θ = 0 (σ ≈ θ/4) → K = 4 I ω_n², P = 2 ζ I ω_n.
    ctl.K = 4.0 * i_mean * CONTROL_WN_RAD_S**2
    ctl.P = 2.0 * CONTROL_ZETA * i_mean * CONTROL_WN_RAD_S
    ctl.Ki = -1.0
    vc = messaging.VehicleConfigMsg().write(messaging.VehicleConfigMsgPayload(ISCPntB_B=_inertia_list()))
    rw_params = factory.getConfigMessage()
    ctl.guidInMsg.subscribeTo(err.attGuidOutMsg)
    ctl.vehConfigInMsg.subscribeTo(vc)
    ctl.rwParamsInMsg.subscribeTo(rw_params)
    ctl.rwSpeedsInMsg.subscribeTo(eff.rwSpeedOutMsg)
    torque = rwMotorTorque.rwMotorTorque()
    torque.ModelTag = "torque"
    torque.controlAxes_B = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    torque.rwParamsInMsg.subscribeTo(rw_params)
    torque.vehControlInMsg.subscribeTo(ctl.cmdTorqueOutMsg)
    eff.rwMotorCmdInMsg.subscribeTo(torque.rwMotorTorqueOutMsg)
    for k, m in enumerate((ref0, rot, err, ctl, torque)):
        sim.AddModelToTask("fsw", m, 100 - k)
    # Keep the Python references alive with the simulation (messages written from Python).
    sim._astrosins_keep = (vc, rw_params, nav)
    return rot


def _inertia_list() -> list[float]:
    i = INERTIA_KG_M2
    return [i[0], 0.0, 0.0, 0.0, i[1], 0.0, 0.0, 0.0, i[2]]


@functools.cache
def run_basilisk(scn: BasiliskScenario) -> BasiliskRun:
    """Runs the pass in Basilisk (cached per process: one run per scenario and pytest session)."""
    from Basilisk.simulation import imuSensor, spacecraft, starTracker
    from Basilisk.utilities import SimulationBaseClass

    start = time.perf_counter()
    tq, to = scn.tq_ns, scn.to_ns
    sim = SimulationBaseClass.SimBaseClass()
    dyn_proc = sim.CreateNewProcess("dynamics", 100)
    fsw_proc = sim.CreateNewProcess("flight_software", 10)
    # Task priorities: at a shared instant the dynamics step runs first, so every sensor reads the state at t.
    dyn_proc.addTask(sim.CreateNewTask("dyn", _dyn_step_ns(tq)), 300)
    dyn_proc.addTask(sim.CreateNewTask("imu", tq), 200)
    dyn_proc.addTask(sim.CreateNewTask("star", to), 150)
    fsw_proc.addTask(sim.CreateNewTask("fsw", FSW_NS), 100)

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "sat"
    sc.hub.mHub = 150.0
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    sc.hub.IHubPntBc_B = np.diag(INERTIA_KG_M2).tolist()
    sigma0 = initial_mrp(scn)
    if scn.motion == "spin":
        w0 = np.zeros(3)
        w0[scn.spin_axis] = scn.spin_deg_s * RAD_PER_DEG
    elif scn.motion == "agile":
        w0 = rate_command(motion_plan(scn), 0.0)
    else:
        raise ValueError(f"motion = {scn.motion!r}: 'agile' or 'spin'")
    sc.hub.sigma_BNInit = [[float(x)] for x in sigma0]
    sc.hub.omega_BN_BInit = [[float(x)] for x in w0]
    sim.AddModelToTask("dyn", sc, 100)
    rot = wheels = None
    if scn.motion == "agile":
        factory, wheels = _add_wheels(sim, scn, sc)
        rot = _add_control(sim, scn, sc, factory, wheels, sigma0)

    s_mat = misalignment_dcm(scn)
    tq_s = tq / NS_PER_S
    meas = _imu(imuSensor, scn, "imu_white", _seed(scn, 1))
    meas.PMatrixGyro = np.eye(3) * scn.gyro_noise_arcsec * RAD_PER_ARCSEC / ((1.0 - scn.scale_error) * tq_s)
    meas.senRotBias = list(-s_mat @ (np.asarray(scn.bias_arcsec_s) * RAD_PER_ARCSEC))
    clean = _imu(imuSensor, scn, "imu_clean", _seed(scn, 2))
    imus = [meas, clean]
    walk = None
    if scn.rrw_arcsec_s_rt_s > 0:
        walk = _imu(imuSensor, scn, "imu_walk", _seed(scn, 3))
        walk.setAMatrixGyro(np.eye(3))
        walk.PMatrixGyro = np.eye(3) * scn.rrw_arcsec_s_rt_s * RAD_PER_ARCSEC * math.sqrt(tq_s)
        imus.append(walk)
    for imu in imus:
        imu.scStateInMsg.subscribeTo(sc.scStateOutMsg)
        sim.AddModelToTask("imu", imu, 100)

    heads = []
    for h in range(scn.heads):
        st = starTracker.StarTracker()
        st.ModelTag = f"star{h}"
        st.RNGSeed = _seed(scn, 10 + h)
        c_bc = quaternion_to_dcm(head_mount(h, scn.heads))
        st.dcm_CB = c_bc.T.tolist()
        sig = scn.star_noise_arcsec * RAD_PER_ARCSEC
        st.PMatrix = c_bc @ np.diag([sig, sig, sig * scn.star_boresight_factor])
        st.setAMatrix(np.zeros((3, 3)))
        st.scStateInMsg.subscribeTo(sc.scStateOutMsg)
        sim.AddModelToTask("star", st, 100)
        heads.append(st)

    truth_rec = sc.scStateOutMsg.recorder(tq)
    sim.AddModelToTask("imu", truth_rec, 1)
    imu_recs = [imu.sensorOutMsg.recorder(tq) for imu in imus]
    for r in imu_recs:
        sim.AddModelToTask("imu", r, 0)
    star_recs = [st.sensorOutMsg.recorder(to) for st in heads]
    for r in star_recs:
        sim.AddModelToTask("star", r, 0)
    wheel_rec = None
    if wheels is not None:
        wheel_rec = wheels.rwSpeedOutMsg.recorder(FSW_NS)
        sim.AddModelToTask("fsw", wheel_rec, 0)

    sim.InitializeSimulation()
    stop_ns = round(scn.duration_s * NS_PER_S)
    if rot is None:
        sim.ConfigureStopTime(stop_ns)
        sim.ExecuteSimulation()
    else:
        plan = motion_plan(scn)
        for k in range(1, stop_ns // FSW_NS + 2):
            end = min(k * FSW_NS, stop_ns)
            rot.omega_RR0_R = list(rate_command(plan, end / NS_PER_S))
            sim.ConfigureStopTime(end)
            sim.ExecuteSimulation()
            if end == stop_ns:
                break

    wheel_hz = np.zeros((0, 4))
    if wheel_rec is not None:
        wheel_hz = np.asarray(wheel_rec.wheelSpeeds)[:, :4] / (2.0 * math.pi)
    return BasiliskRun(
        t_ns=np.asarray(truth_rec.times(), dtype=np.int64),
        sigma_bn=np.asarray(truth_rec.sigma_BN, dtype=np.float64),
        omega_bn_b=np.asarray(truth_rec.omega_BN_B, dtype=np.float64),
        dr_meas=np.asarray(imu_recs[0].DRFramePlatform, dtype=np.float64),
        dr_walk=np.asarray(imu_recs[2].DRFramePlatform, dtype=np.float64) if walk is not None else None,
        dr_clean=np.asarray(imu_recs[1].DRFramePlatform, dtype=np.float64),
        star_t_ns=[np.asarray(r.timeTag, dtype=np.int64) for r in star_recs],
        star_q_case=[np.asarray(r.qInrtl2Case, dtype=np.float64) for r in star_recs],
        wheel_hz=wheel_hz,
        wall_s=time.perf_counter() - start,
    )


def _seed(scn: BasiliskScenario, stream: int) -> int:
    """One uint32 Basilisk RNG seed per sensor stream."""
    return (scn.seed * 7919 + stream * 104729) % (2**32 - 1) + 1


def star_noise_body_rms_rad(scn: BasiliskScenario) -> float:
    """Per-axis RMS of a head's body-axes star noise [rad]: √(tr(P Pᵀ)/3) = σ·√((2 + k²)/3)."""
    k = scn.star_boresight_factor
    return scn.star_noise_arcsec * RAD_PER_ARCSEC * math.sqrt((2.0 + k * k) / 3.0)


@functools.cache
def telemetry(scn: BasiliskScenario) -> Telemetry:
    """The pass as astrosins containers (cached; do not modify the arrays): gyro increments on
    (t − Tq, t], the star stream (every head, body quaternions, rows in time order), the truth at
    every gyro instant and t = t0, the segments, and ``meta`` in the layout of
    :class:`astrosins.telemetry.Telemetry` (``bias_truth_rad_s`` the per-increment b^g)."""
    run = run_basilisk(scn)
    t0 = scn.clock_offset_s
    t = t0 + run.t_ns * 1e-9
    s_mat = misalignment_dcm(scn)
    dtheta = run.dr_meas[1:].copy()  # row 0: Basilisk's first IMU call writes a zero message
    b0 = np.asarray(scn.bias_arcsec_s, dtype=np.float64) * RAD_PER_ARCSEC
    bias_truth = np.tile(b0, (len(dtheta), 1))
    if run.dr_walk is not None:
        walk_incr = run.dr_walk[1:] - run.dr_clean[1:]
        dtheta += walk_incr
        # i = (1 − m)[S φ + (−S b0 + w) Tq]  ⇒  b^g = b0 − Sᵀ w  (w the walk state, platform axes)
        w = walk_incr / ((1.0 - scn.scale_error) * scn.tq_s)
        bias_truth = b0 - w @ s_mat
    gyro = GyroData(t[1:].copy(), dtheta)
    truth = TruthData(t.copy(), sign_continuous(mrp_to_quaternion(run.sigma_bn)), run.omega_bn_b.copy())

    heads = []
    for h in range(scn.heads):
        mu = head_mount(h, scn.heads)
        q_body = quat_mul(run.star_q_case[h], quat_conj(mu)[None])  # Λ_B = Λ_C ∘ μ̃
        ts = t0 + run.star_t_ns[h] * 1e-9
        heads.append(StarData.from_arrays(ts, q_body, None, np.full(len(ts), h)))
    order = np.lexsort((np.concatenate([s.head for s in heads]), np.concatenate([s.t for s in heads])))
    star = StarData(
        np.concatenate([s.t for s in heads])[order],
        sign_continuous(np.concatenate([s.q for s in heads])[order]),
        np.ones(len(order), dtype=bool),
        np.concatenate([s.head for s in heads])[order],
    )
    segs = [Segment(n, k, a + t0, b + t0) for n, k, a, b in segments(scn)]
    meta: dict[str, Any] = {
        "name": f"basilisk {scn.label()}",
        "source": f"Basilisk {_basilisk_version()}",
        "scenario_params": asdict(scn),
        "tq_s": scn.tq_s,
        "to_s": scn.to_s,
        "seed": scn.seed,
        "clock_offset_s": t0,
        "bias_rad_s": b0.tolist(),
        "bias_truth_rad_s": bias_truth,
        "scale_error": scn.scale_error,
        "misalignment_rad": [x * RAD_PER_ARCSEC for x in scn.misalignment_arcsec],
        "gyro_noise_rad": scn.gyro_noise_arcsec * RAD_PER_ARCSEC,
        "rrw_rad_s_rt_s": scn.rrw_arcsec_s_rt_s * RAD_PER_ARCSEC,
        "star_noise_rad": star_noise_body_rms_rad(scn),
        "heads": [
            {
                "mount_quaternion": head_mount(h, scn.heads).tolist(),
                "cross_boresight_noise_rad": scn.star_noise_arcsec * RAD_PER_ARCSEC,
                "about_boresight_noise_rad": scn.star_noise_arcsec * scn.star_boresight_factor * RAD_PER_ARCSEC,
            }
            for h in range(scn.heads)
        ],
        "wheel_hz": run.wheel_hz,
        "basilisk_wall_s": run.wall_s,
    }
    return Telemetry(gyro, star, truth, heads, segs, meta)


def _basilisk_version() -> str:
    from Basilisk import __version__

    return str(__version__)


def noise_toml(scn: BasiliskScenario) -> str:
    """The estimator configuration that tells the true noise (``astrosins estimate --config``): the
    ``[sensors]`` table with each head's mounting and per-axis noise (``[sensors.heads.N]``: every
    estimator is given the same noise model, the SINS as well as the MEKF and the smoother)."""
    lines = [
        "# The noise this Basilisk pass was generated with (tests/independent/basilisk_telemetry.py).",
        "[sensors]",
        f"noise_arcsec_per_increment = {scn.gyro_noise_arcsec!r}",
        f"tq_s = {scn.tq_s!r}",
        f"star_noise_arcsec = {star_noise_body_rms_rad(scn) / RAD_PER_ARCSEC!r}",
        f"rrw_arcsec_s_rt_s = {scn.rrw_arcsec_s_rt_s!r}",
    ]
    if scn.heads > 1 or scn.star_boresight_factor != 1.0:
        for h in range(scn.heads):
            s = scn.star_noise_arcsec
            lines += [
                f"[sensors.heads.{h}]",
                f"q_bh = [{', '.join(repr(float(x)) for x in head_mount(h, scn.heads))}]",
                f"noise_arcsec = [{s!r}, {s!r}, {s * scn.star_boresight_factor!r}]",
            ]
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, header: str, columns: list[np.ndarray], int_cols: int = 0) -> None:
    data = np.column_stack(columns)
    fmt = ["%.17g"] * (data.shape[1] - int_cols) + ["%d"] * int_cols
    np.savetxt(path, data, fmt=fmt, delimiter=",", header=header, comments="")


def write_files(scn: BasiliskScenario, directory: str | Path) -> dict[str, Path]:
    """Writes ``gyro.csv``, ``star.csv``, ``truth.csv``, ``bias_truth.csv`` (t, bx, by, bz on the
    gyro clock), ``noise.toml`` (:func:`noise_toml`) and ``scenario.json`` into ``directory``."""
    tel = telemetry(scn)
    assert tel.truth is not None
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = {k: d / f"{k}.csv" for k in ("gyro", "star", "truth", "bias_truth")}
    _write_csv(paths["gyro"], "t,dtheta_x,dtheta_y,dtheta_z", [tel.gyro.t, tel.gyro.dtheta])
    star = tel.star
    _write_csv(
        paths["star"], "t,q0,q1,q2,q3,valid,head", [star.t, star.q, star.valid.astype(np.int64), star.head], int_cols=2
    )
    _write_csv(paths["truth"], "t,q0,q1,q2,q3,wx,wy,wz", [tel.truth.t, tel.truth.q, tel.truth.omega])
    _write_csv(paths["bias_truth"], "t,bx,by,bz", [tel.gyro.t, tel.meta["bias_truth_rad_s"]])
    paths["noise"] = d / "noise.toml"
    paths["noise"].write_text(noise_toml(scn))
    paths["scenario"] = d / "scenario.json"
    paths["scenario"].write_text(json.dumps({**asdict(scn), "source": tel.meta["source"]}, indent=1) + "\n")
    return paths
