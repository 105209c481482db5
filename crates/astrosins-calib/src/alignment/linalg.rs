//! Small dense linear algebra for the offline calibration (std, heap allowed): Gaussian
//! elimination with partial pivoting, the symmetric 3×3 eigenproblem by cyclic Jacobi rotations
//! (Golub & Van Loan, *Matrix Computations*, 4th ed., Alg. 8.5.3) and the polar decomposition by
//! Higham's Newton iteration R ← ½(R + R⁻ᵀ) (Higham 1986, SIAM J. Sci. Stat. Comput. 7(4), eq. 3.1).

#![allow(clippy::needless_range_loop)]

use astrosins_core::math::{mat3, Mat3, Vec3};

/// Solves `A X = B` for a square `A` (n×n, row-major `Vec<Vec<f64>>`) and `B` (n×k).
/// `None` when a pivot is below `1e-14 ×` the largest |a_ij| (singular to working precision).
#[must_use]
pub fn solve(a: &[Vec<f64>], b: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    if n == 0 || b.len() != n || a.iter().any(|r| r.len() != n) {
        return None;
    }
    let k = b.first().map_or(0, Vec::len);
    let scale = a.iter().flatten().fold(0.0_f64, |m, x| m.max(x.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let mut m: Vec<Vec<f64>> =
        a.iter().zip(b.iter()).map(|(ra, rb)| ra.iter().chain(rb.iter()).copied().collect()).collect();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[piv][col].abs() <= 1e-14 * scale {
            return None;
        }
        m.swap(col, piv);
        let pivot_row = m[col].clone();
        for (r, row) in m.iter_mut().enumerate() {
            if r == col {
                continue;
            }
            let f = row[col] / pivot_row[col];
            if f != 0.0 {
                for (x, p) in row.iter_mut().zip(pivot_row.iter()).skip(col) {
                    *x -= f * p;
                }
            }
        }
    }
    Some((0..n).map(|r| (0..k).map(|c| m[r][n + c] / m[r][r]).collect()).collect())
}

/// The Cholesky factor L (row-major, lower) of a symmetric positive-definite matrix (Golub & Van
/// Loan, Alg. 4.2.1); `None` when a pivot is not positive.
#[must_use]
pub fn cholesky(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s = a[i][j] - l[i][..j].iter().zip(&l[j][..j]).map(|(x, y)| x * y).sum::<f64>();
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// `A⁻¹ b` and `ln det A = 2 Σ ln L_ii` of a symmetric positive-definite A by one factorisation.
#[must_use]
pub fn cholesky_solve_ln_det(a: &[Vec<f64>], b: &[f64]) -> Option<(Vec<f64>, f64)> {
    let l = cholesky(a)?;
    let n = l.len();
    let mut y = b.to_vec();
    for i in 0..n {
        y[i] = (y[i] - l[i][..i].iter().zip(&y[..i]).map(|(u, v)| u * v).sum::<f64>()) / l[i][i];
    }
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k][i] * y[k]).sum();
        y[i] = (y[i] - s) / l[i][i];
    }
    Some((y, (0..n).map(|i| 2.0 * l[i][i].ln()).sum()))
}

/// Inverse of a square matrix (see [`solve`]).
#[must_use]
pub fn inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let eye: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect()).collect();
    solve(a, &eye)
}

/// Eigen-decomposition of a symmetric 3×3 matrix: eigenvalues in descending order and the
/// corresponding unit eigenvectors (as the columns' transposes: `vecs[k]` belongs to `vals[k]`).
#[must_use]
pub fn sym_eigen3(a: &Mat3) -> (Vec3, [Vec3; 3]) {
    let mut d = *a;
    let mut v = mat3::IDENTITY;
    for _sweep in 0..50 {
        let off = d[0][1].abs() + d[0][2].abs() + d[1][2].abs();
        let diag = d[0][0].abs() + d[1][1].abs() + d[2][2].abs();
        if off <= 1e-17 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if d[p][q] == 0.0 {
                continue;
            }
            let theta = (d[q][q] - d[p][p]) / (2.0 * d[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // D ← Jᵀ D J with the rotation J in the (p, q) plane.
            for k in 0..3 {
                let (dkp, dkq) = (d[k][p], d[k][q]);
                d[k][p] = c * dkp - s * dkq;
                d[k][q] = s * dkp + c * dkq;
            }
            for k in 0..3 {
                let (dpk, dqk) = (d[p][k], d[q][k]);
                d[p][k] = c * dpk - s * dqk;
                d[q][k] = s * dpk + c * dqk;
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| d[j][j].total_cmp(&d[i][i]));
    let vals = [d[idx[0]][idx[0]], d[idx[1]][idx[1]], d[idx[2]][idx[2]]];
    let col = |j: usize| [v[0][j], v[1][j], v[2][j]];
    (vals, [col(idx[0]), col(idx[1]), col(idx[2])])
}

/// Polar decomposition `M = R P` of a matrix with positive determinant: `R` proper orthogonal
/// (the closest rotation to `M` in the Frobenius norm), `P = Rᵀ M` symmetric positive definite.
#[must_use]
pub fn polar(m: &Mat3) -> Option<(Mat3, Mat3)> {
    if mat3::determinant(m) <= 0.0 {
        return None;
    }
    let mut r = *m;
    for _ in 0..100 {
        let inv_t = mat3::transpose(&mat3::inverse(&r)?);
        let next = mat3::scale(&mat3::add(&r, &inv_t), 0.5);
        let diff = next.iter().flatten().zip(r.iter().flatten()).fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        r = next;
        if diff <= 1e-16 {
            break;
        }
    }
    let p = mat3::mul(&mat3::transpose(&r), m);
    // Symmetrise the rounding.
    let p = mat3::scale(&mat3::add(&p, &mat3::transpose(&p)), 0.5);
    Some((r, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solve_and_ln_det_against_a_known_factor() {
        // A = L Lᵀ with a chosen L: det A = Π L_ii² exactly, and A x = b checked by product.
        let l = [[2.0, 0.0, 0.0, 0.0], [0.5, 1.5, 0.0, 0.0], [-1.0, 0.25, 0.8, 0.0], [0.3, -0.7, 0.1, 1.2]];
        let n = l.len();
        let a: Vec<Vec<f64>> =
            (0..n).map(|i| (0..n).map(|j| (0..n).map(|k| l[i][k] * l[j][k]).sum()).collect()).collect();
        let b = [1.0, -2.0, 0.5, 3.0];
        let (x, ln_det) = cholesky_solve_ln_det(&a, &b).expect("positive definite");
        let expected_ln_det: f64 = (0..n).map(|i| 2.0 * l[i][i].ln()).sum();
        assert!((ln_det - expected_ln_det).abs() < 1e-12, "{ln_det} vs {expected_ln_det}");
        for i in 0..n {
            let ax: f64 = (0..n).map(|j| a[i][j] * x[j]).sum();
            assert!((ax - b[i]).abs() < 1e-12, "row {i}: {ax} vs {}", b[i]);
        }
        // The same solution as the general solver.
        let bb: Vec<Vec<f64>> = b.iter().map(|v| vec![*v]).collect();
        let xd = solve(&a, &bb).expect("regular");
        assert!((0..n).all(|i| (x[i] - xd[i][0]).abs() < 1e-12));
        // Indefinite (a negative eigenvalue): refused.
        let bad = vec![vec![1.0, 2.0], vec![2.0, 1.0]];
        assert!(cholesky_solve_ln_det(&bad, &[1.0, 1.0]).is_none());
    }
}
