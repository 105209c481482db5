"""Vectorised attitude math over numpy arrays (the Rust core does the numerics).

Quaternions are ``(N, 4)`` arrays, **scalar first, Hamilton product**; the quaternion of the body
B relative to the inertial frame I maps body components to inertial ones, ``v_I = Λ ∘ v_B ∘ Λ̃``.
Vectors are ``(N, 3)``. A single quaternion or vector (shape ``(4,)`` / ``(3,)``) is accepted and
returned with the same rank. Angles in rad (:mod:`astrosins.units` converts for reports).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from astrosins import _native

Array = NDArray[np.float64]


def _rows(a: ArrayLike, cols: int, name: str) -> tuple[Array, bool]:
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (N, {cols}) or ({cols},), got {np.shape(a)}")
    return arr, single


def _unary(fn: Callable[[Array], Array], a: ArrayLike, cols: int, name: str) -> Array:
    arr, single = _rows(a, cols, name)
    out = fn(arr)
    return out[0] if single else out


def _binary(
    fn: Callable[[Array, Array], Array], a: ArrayLike, ca: int, na: str, b: ArrayLike, cb: int, nb: str
) -> Array:
    arr_a, sa = _rows(a, ca, na)
    arr_b, sb = _rows(b, cb, nb)
    out = fn(arr_a, arr_b)
    return out[0] if (sa and sb) else out


def multiply(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a ∘ b`` (rows broadcast when one side has a single row)."""
    return _binary(_native.quat_multiply, a, 4, "a", b, 4, "b")


def conjugate(q: ArrayLike) -> Array:
    """Conjugate ``Λ̃ = (λ0, −λ)``: the inverse of a unit quaternion."""
    return _unary(_native.quat_conjugate, q, 4, "q")


def normalize(q: ArrayLike) -> Array:
    """Unit quaternions; a zero or non-finite row becomes NaN."""
    return _unary(_native.quat_normalize, q, 4, "q")


def rotate(q: ArrayLike, v_b: ArrayLike) -> Array:
    """Body-to-inertial rotation ``v_I = Λ ∘ v_B ∘ Λ̃``."""
    return _binary(_native.quat_rotate, q, 4, "q", v_b, 3, "v")


def from_rotvec(phi: ArrayLike) -> Array:
    """Quaternions of rotation vectors ``θ·e`` [rad]."""
    return _unary(_native.quat_from_rotvec, phi, 3, "phi")


def to_rotvec(q: ArrayLike) -> Array:
    """Rotation vectors (θ ∈ [0, π]) of quaternions [rad]."""
    return _unary(_native.quat_to_rotvec, q, 4, "q")


def to_dcm(q: ArrayLike) -> Array:
    """Direction cosine matrices ``C`` with ``v_I = C v_B``, shape (N, 3, 3)."""
    arr, single = _rows(q, 4, "q")
    out = _native.quat_to_dcm(arr)
    return out[0] if single else out


def from_dcm(c: ArrayLike) -> Array:
    """Quaternions (scalar ≥ 0) of direction cosine matrices (N, 3, 3) or (3, 3)."""
    arr = np.ascontiguousarray(np.asarray(c, dtype=np.float64))
    single = arr.ndim == 2
    if single:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (3, 3):
        raise ValueError(f"c: expected shape (N, 3, 3) or (3, 3), got {np.shape(c)}")
    out = _native.quat_from_dcm(arr)
    return out[0] if single else out


def mrp_from_quat(q: ArrayLike) -> Array:
    """Modified Rodrigues parameters ``σ = λ/(1+λ0)``, the set with ``|σ| ≤ 1``."""
    return _unary(_native.mrp_from_quat, q, 4, "q")


def mrp_to_quat(sigma: ArrayLike) -> Array:
    """Quaternions of MRPs (either set)."""
    return _unary(_native.mrp_to_quat, sigma, 3, "sigma")


def mrp_shadow(sigma: ArrayLike) -> Array:
    """Shadow set ``−σ/σ²``."""
    return _unary(_native.mrp_shadow, sigma, 3, "sigma")


def mrp_sigma_dot(sigma: ArrayLike, omega_b_rad_s: ArrayLike) -> Array:
    """Direct MRP kinematics ``σ̇ = ¼{I(1−σ²) + 2[σ×] + 2σσᵀ}ω``."""
    return _binary(_native.mrp_sigma_dot, sigma, 3, "sigma", omega_b_rad_s, 3, "omega")


def mrp_omega(sigma: ArrayLike, sigma_dot: ArrayLike) -> Array:
    """Inverse MRP kinematics ``ω = 4/(1+σ²)² {I(1−σ²) − 2[σ×] + 2σσᵀ}σ̇``."""
    return _binary(_native.mrp_omega, sigma, 3, "sigma", sigma_dot, 3, "sigma_dot")


def attitude_error(q_ref: ArrayLike, q_est: ArrayLike) -> Array:
    """Rotation vector of ``Λ̃_ref ∘ Λ_est`` [rad], in the reference body axes."""
    return _binary(_native.attitude_error, q_ref, 4, "q_ref", q_est, 4, "q_est")


def error_vector(q_est: ArrayLike, q_meas: ArrayLike) -> Array:
    """Observer error vector ``δ = 2·vect(Λ̃_est ∘ Λ_meas)`` [rad], body axes."""
    return _binary(_native.error_vector, q_est, 4, "q_est", q_meas, 4, "q_meas")
