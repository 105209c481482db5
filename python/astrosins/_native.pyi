# Type stubs of the private native module (crates/astrosins-py). Checked by `make stubtest`.
# Quaternions (N, 4) scalar first, Hamilton product; vectors (N, 3); SI units.
from collections.abc import Sequence
from typing import Any, final

import numpy as np
from numpy.typing import NDArray

__version__: str

# --- math (crates/astrosins-py/src/math.rs) ---
def quat_multiply(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]: ...
def quat_conjugate(q: NDArray[np.float64]) -> NDArray[np.float64]: ...
def quat_normalize(q: NDArray[np.float64]) -> NDArray[np.float64]: ...
def quat_rotate(q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]: ...
def quat_from_rotvec(phi: NDArray[np.float64]) -> NDArray[np.float64]: ...
def quat_to_rotvec(q: NDArray[np.float64]) -> NDArray[np.float64]: ...
def quat_to_dcm(q: NDArray[np.float64]) -> NDArray[np.float64]: ...
def quat_from_dcm(c: NDArray[np.float64]) -> NDArray[np.float64]: ...
def mrp_from_quat(q: NDArray[np.float64]) -> NDArray[np.float64]: ...
def mrp_to_quat(sigma: NDArray[np.float64]) -> NDArray[np.float64]: ...
def mrp_shadow(sigma: NDArray[np.float64]) -> NDArray[np.float64]: ...
def mrp_sigma_dot(sigma: NDArray[np.float64], omega: NDArray[np.float64]) -> NDArray[np.float64]: ...
def mrp_omega(sigma: NDArray[np.float64], sigma_dot: NDArray[np.float64]) -> NDArray[np.float64]: ...
def attitude_error(q_ref: NDArray[np.float64], q_est: NDArray[np.float64]) -> NDArray[np.float64]: ...
def error_vector(q_est: NDArray[np.float64], q_meas: NDArray[np.float64]) -> NDArray[np.float64]: ...

# --- sim (crates/astrosins-py/src/sim.rs) ---
def embedded_scenario_names() -> list[str]: ...
def embedded_scenario(name: str) -> str: ...
def sim_validate(text: str, seed: int | None = None, overrides: list[tuple[str, str]] = ...) -> str: ...
def sim_run(text: str, seed: int | None = None, overrides: list[tuple[str, str]] = ...) -> dict[str, object]: ...
def sim_truth_at(
    text: str, t: NDArray[np.float64], seed: int | None = None, overrides: list[tuple[str, str]] = ...
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...

# --- sins (crates/astrosins-py/src/sins.rs) ---
def sins_defaults() -> dict[str, Any]: ...
def savgol_coeffs(window: int, order: int, deriv: int = 0, pos: int | None = None) -> NDArray[np.float64]: ...

_SinsRows = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.float64],
    NDArray[np.bool_],
]

@final
class SinsStream:
    def push(
        self,
        gyro_t: NDArray[np.float64],
        gyro_dtheta: NDArray[np.float64],
        star_t: NDArray[np.float64],
        star_q: NDArray[np.float64],
        star_valid: NDArray[np.float64],
        star_r_body: NDArray[np.float64] | None = None,
    ) -> _SinsRows: ...
    def finish(self) -> _SinsRows: ...
    def counters(self) -> dict[str, float]: ...
    @property
    def unflagged(self) -> tuple[float, float] | None: ...

def sins_stream(
    *,
    tq_s: float,
    to_s: float,
    tp_s: float,
    sg_window: int,
    sg_order: int,
    sg_in_integration: bool,
    dp5_substeps: int,
    arw_rad_rt_s: float,
    rrw_rad_s_rt_s: float,
    star_noise_rad: float,
    gains: str,
    g1: float,
    g2_per_s: float,
    rate_threshold_rad_s: float,
    gap_reset_s: float,
    forecast_window_s: float,
    forecast_z: float,
    gate_sigma: float,
    initial_bias_rad_s: list[float],
    initial_bias_sigma_rad_s: float,
    initial_attitude_sigma_rad: float,
    initial_quaternion: list[float] | None,
    scale_error: float,
    misalignment_rad: list[float],
    mode: str,
    quat_norm_tol: float,
    covariance: str,
    gap_update_chi2: float,
    integration: str,
    max_angular_accel_rad_s2: float,
    gyro_rate_limit_rad_s: float,
    star_rate_noise_gain_per_deg_s: float,
    star_time_sigma_s: float,
    gate_chi2: float,
) -> SinsStream: ...

# --- baselines (crates/astrosins-py/src/baselines.rs) ---

CHI2_3DOF_999: float

def mekf_defaults() -> dict[str, Any]: ...

INSTANT_BYTES: int

@final
class MekfStream:
    def push(
        self,
        t_gyro: NDArray[np.float64],
        dtheta: NDArray[np.float64],
        t_star: NDArray[np.float64],
        q_star: NDArray[np.float64],
        valid: NDArray[np.bool_],
        r_star: NDArray[np.float64],
    ) -> dict[str, Any]: ...
    def finish(self) -> dict[str, Any]: ...
    def pop_smoothed(self, max_rows: int) -> dict[str, Any]: ...
    def counters(self) -> dict[str, int]: ...
    @property
    def core_s(self) -> float: ...
    @property
    def instants_held(self) -> int: ...
    @property
    def instants_spilled(self) -> int: ...

def mekf_stream(
    *,
    tq_s: float,
    arw_rad_rt_s: float,
    rrw_rad_s_rt_s: float,
    star_noise_rad: float,
    gate_chi2: float,
    initial_attitude_sigma_rad: float,
    initial_bias_sigma_rad_s: float,
    initial_bias_rad_s: Sequence[float],
    scale_error: float,
    misalignment_rad: Sequence[float],
    coning_correction: bool,
    integration: str,
    max_consecutive_rejections: int,
    max_update_rate_rad_s: float,
    star_rate_noise_gain_per_deg_s: float,
    star_time_sigma_s: float,
    max_angular_accel_rad_s2: float,
    gyro_rate_limit_rad_s: float,
    q0: Sequence[float] | None,
    tp_s: float | None,
    smooth: bool,
    with_cov: bool,
) -> MekfStream: ...
def farrenkopf(
    sigma_n_rad: float, sigma_v_rad_rt_s: float, sigma_u_rad_s_rt_s: float, dt_s: float
) -> dict[str, Any]: ...
def riccati_steady_state(
    sigma_n_rad: float,
    sigma_v_rad_rt_s: float,
    sigma_u_rad_s_rt_s: float,
    dt_s: float,
    rel_tol: float = 1e-14,
    max_iter: int = 5000000,
) -> dict[str, Any]: ...
def head_noise_body(q_bh: NDArray[np.float64], sigma_h_rad: NDArray[np.float64]) -> NDArray[np.float64]: ...

# --- calib (crates/astrosins-py/src/calib.rs) ---
def calibrate_gyro(
    gyro_t: NDArray[np.float64],
    gyro_dtheta: NDArray[np.float64],
    star_t: NDArray[np.float64],
    star_q: NDArray[np.float64],
    star_valid: NDArray[np.float64] | None = None,
    *,
    sg_half_window: int = 6,
    sg_order: int = 5,
    min_rate_rad_s: float | None = None,
    bias_max_rate_rad_s: float | None = None,
    iterations: int = 10,
    min_rate_spread_rad_s: float | None = None,
    gyro_rate: str = "same_filter",
    weighting: str = "uniform",
    bias_knot_spacing_s: float | None = None,
    star_cov_rad2: NDArray[np.float64] | None = None,
    star_rate_gain_s_per_rad: float = 0.0,
    gyro_arw2_rad2_s: float = 0.0,
    gyro_quant2_rad2: float = 0.0,
    gyro_rrw2_rad2_s3: float | None = None,
) -> dict[str, Any]: ...
def quest_solve(
    weights: NDArray[np.float64], body: NDArray[np.float64], reference: NDArray[np.float64]
) -> tuple[NDArray[np.float64], float]: ...

# --- retime
def retime_star(
    t_gyro: NDArray[np.float64],
    dtheta: NDArray[np.float64],
    t_star: NDArray[np.float64],
    q_star: NDArray[np.float64],
    t_target: NDArray[np.float64],
    mask: NDArray[np.bool_],
    *,
    scale_error: float,
    misalignment_rad: Sequence[float],
    bias_rad_s: Sequence[float],
) -> NDArray[np.float64]: ...

# --- rates (the node-rate filter at given gyro nodes)
def node_rates(
    t_gyro: NDArray[np.float64],
    dtheta: NDArray[np.float64],
    t_rows: NDArray[np.float64],
    *,
    tq_s: float,
    window: int,
    rate_order: int,
    causal: bool,
    scale_error: float,
    misalignment_rad: Sequence[float],
) -> NDArray[np.float64]: ...

# --- observer design (the paper's stationary Luenberger gains)
def luenberger_double_pole_gains(tau_s: float, to_s: float) -> tuple[float, float]: ...
def luenberger_steady_state_gains(
    arw_rad_rt_s: float, rrw_rad_s_rt_s: float, star_noise_rad: float, to_s: float
) -> tuple[float, float]: ...

# --- noise (Allan deviation, star-tracker noise)
def allan_variance(
    dtheta: NDArray[np.float64],
    tau0_s: float,
    factors: Sequence[int],
    *,
    motion_half: int | None = None,
    clip_sigma: float | None = None,
) -> dict[str, Any]: ...
def allan_basis(tau0_s: float, factors: Sequence[int], *, motion_half: int | None = None) -> NDArray[np.float64]: ...
def allan_edf(n_phase: int, m: int, alpha: int) -> float: ...
def deviation_interval(dev: float, edf: float, ci: float) -> tuple[float, float]: ...
def chi2_quantile(p: float, k: float) -> float: ...
def allan_fit(
    avar: NDArray[np.float64],
    basis: NDArray[np.float64],
    n_phase: int,
    factors: Sequence[int],
    use_term: Sequence[bool],
    edf_scale: float = 1.0,
) -> dict[str, Any]: ...
def gyro_floor(dtheta: NDArray[np.float64], tau0_s: float) -> dict[str, Any]: ...
def star_noise(
    t_gyro: NDArray[np.float64],
    dtheta: NDArray[np.float64],
    t_star: NDArray[np.float64],
    q_star: NDArray[np.float64],
    *,
    scale_error: float,
    misalignment_rad: Sequence[float],
    arw2_rad2_s: float,
    arw2_var: float,
    quant2_rad2: float,
) -> dict[str, Any]: ...
def star_time_offset(
    t_gyro: NDArray[np.float64],
    dtheta: NDArray[np.float64],
    t_star: NDArray[np.float64],
    q_star: NDArray[np.float64],
    *,
    scale_error: float,
    misalignment_rad: Sequence[float],
    tq_s: float,
    star_sigma_rad: float,
) -> dict[str, Any] | None: ...

# --- rate residuals (crates/astrosins-py/src/residual.rs)
def star_rate_residuals(
    t_gyro: NDArray[np.float64],
    dtheta: NDArray[np.float64],
    t_star: NDArray[np.float64],
    q_star: NDArray[np.float64],
    head: NDArray[np.int64],
    *,
    scale_error: float,
    misalignment_rad: Sequence[float],
) -> dict[str, Any] | None: ...
