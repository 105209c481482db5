//! 6×6 matrices of the (attitude, bias) error state, row-major `m[row][col]`, and the few
//! operations the filters and the smoother need. Fixed size, no heap.

use crate::math::Mat3;

/// A 6×6 matrix, row-major `m[row][col]`.
pub type Mat6 = [[f64; 6]; 6];

/// The zero matrix.
pub const ZERO: Mat6 = [[0.0; 6]; 6];

/// The identity matrix.
#[must_use]
pub fn identity() -> Mat6 {
    let mut m = ZERO;
    for (i, row) in m.iter_mut().enumerate() {
        if let Some(x) = row.get_mut(i) {
            *x = 1.0;
        }
    }
    m
}

/// `a b`.
#[must_use]
pub fn mul(a: &Mat6, b: &Mat6) -> Mat6 {
    let mut out = ZERO;
    for (orow, arow) in out.iter_mut().zip(a.iter()) {
        for (k, aik) in arow.iter().enumerate() {
            if let Some(brow) = b.get(k) {
                for (o, bkj) in orow.iter_mut().zip(brow.iter()) {
                    *o += aik * bkj;
                }
            }
        }
    }
    out
}

/// `aᵀ`.
#[must_use]
pub fn transpose(a: &Mat6) -> Mat6 {
    let mut out = ZERO;
    for (i, row) in a.iter().enumerate() {
        for (j, x) in row.iter().enumerate() {
            if let Some(o) = out.get_mut(j).and_then(|r| r.get_mut(i)) {
                *o = *x;
            }
        }
    }
    out
}

/// `a + b`.
#[must_use]
pub fn add(a: &Mat6, b: &Mat6) -> Mat6 {
    let mut out = *a;
    for (orow, brow) in out.iter_mut().zip(b.iter()) {
        for (o, x) in orow.iter_mut().zip(brow.iter()) {
            *o += x;
        }
    }
    out
}

/// `a − b`.
#[must_use]
pub fn sub(a: &Mat6, b: &Mat6) -> Mat6 {
    let mut out = *a;
    for (orow, brow) in out.iter_mut().zip(b.iter()) {
        for (o, x) in orow.iter_mut().zip(brow.iter()) {
            *o -= x;
        }
    }
    out
}

/// `a v`.
#[must_use]
pub fn mul_vec(a: &Mat6, v: &[f64; 6]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for (o, row) in out.iter_mut().zip(a.iter()) {
        *o = row.iter().zip(v.iter()).map(|(x, y)| x * y).sum();
    }
    out
}

/// `(a + aᵀ)/2`: removes the asymmetry that rounding leaves in a covariance.
#[must_use]
pub fn symmetrized(a: &Mat6) -> Mat6 {
    let t = transpose(a);
    let mut out = ZERO;
    for ((orow, arow), trow) in out.iter_mut().zip(a.iter()).zip(t.iter()) {
        for ((o, x), y) in orow.iter_mut().zip(arow.iter()).zip(trow.iter()) {
            *o = 0.5 * (x + y);
        }
    }
    out
}

/// Block `(bi, bj)` (each 0 or 1) of the 2×2 partition into 3×3 blocks.
#[must_use]
pub fn block(a: &Mat6, bi: usize, bj: usize) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, orow) in out.iter_mut().enumerate() {
        for (j, o) in orow.iter_mut().enumerate() {
            *o = a.get(3 * bi + i).and_then(|r| r.get(3 * bj + j)).copied().unwrap_or(0.0);
        }
    }
    out
}

/// Assembles a 6×6 matrix from its four 3×3 blocks.
#[must_use]
pub fn from_blocks(b11: &Mat3, b12: &Mat3, b21: &Mat3, b22: &Mat3) -> Mat6 {
    let mut out = ZERO;
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = b11[i][j];
            out[i][j + 3] = b12[i][j];
            out[i + 3][j] = b21[i][j];
            out[i + 3][j + 3] = b22[i][j];
        }
    }
    out
}

/// Cholesky factor L (lower, `a = L Lᵀ`) of a symmetric positive-definite matrix; `None` if a
/// pivot is not positive and finite.
// Index loops with constant bounds over fixed-size arrays: structurally in bounds.
#[allow(clippy::needless_range_loop)]
#[must_use]
pub fn cholesky(a: &Mat6) -> Option<Mat6> {
    let mut l = ZERO;
    for i in 0..6 {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i][i] = libm::sqrt(s);
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// `a⁻¹` of a symmetric positive-definite matrix by Cholesky; `None` if it is not.
#[allow(clippy::needless_range_loop)]
#[must_use]
pub fn spd_inverse(a: &Mat6) -> Option<Mat6> {
    let l = cholesky(a)?;
    let mut inv = ZERO;
    for c in 0..6 {
        // Solve L y = e_c, then Lᵀ x = y.
        let mut y = [0.0; 6];
        for i in 0..6 {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        let mut x = [0.0; 6];
        for i in (0..6).rev() {
            let mut s = y[i];
            for k in (i + 1)..6 {
                s -= l[k][i] * x[k];
            }
            x[i] = s / l[i][i];
        }
        for (i, xi) in x.iter().enumerate() {
            inv[i][c] = *xi;
        }
    }
    Some(inv)
}
