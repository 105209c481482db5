//! Symmetric positive-definite band matrices: the Cholesky factorisation `A = L Lᵀ` in band storage
//! and its triangular solves (Golub & Van Loan, *Matrix Computations*, 4th ed., Alg. 4.3.5, band
//! Cholesky: `n p²` operations for n rows and p sub-diagonals).
//!
//! The covariance of the SG-differentiated rate noise is banded (two rate samples more than one
//! window apart share no sensor sample), so the generalised least squares of the calibration
//! whiten the residuals with `L⁻¹` in O(n p) per column instead of inverting a dense matrix.

/// A symmetric n×n matrix with `p` sub-diagonals, the lower band stored row by row.
#[derive(Clone, Debug, PartialEq)]
pub struct BandMatrix {
    n: usize,
    p: usize,
    /// Row i holds A[i][i − p ..= i] at positions 0 ..= p (element (i, j) at `i·(p + 1) + j + p − i`).
    data: Vec<f64>,
}

impl BandMatrix {
    /// The zero matrix of size n with p sub-diagonals.
    #[must_use]
    pub fn zeros(n: usize, p: usize) -> Self {
        Self { n, p, data: vec![0.0; n * (p + 1)] }
    }

    #[must_use]
    pub fn size(&self) -> usize {
        self.n
    }

    #[must_use]
    pub fn bandwidth(&self) -> usize {
        self.p
    }

    fn slot(&self, i: usize, j: usize) -> Option<usize> {
        let (i, j) = if j > i { (j, i) } else { (i, j) };
        (i < self.n && i - j <= self.p).then(|| i * (self.p + 1) + j + self.p - i)
    }

    /// Element (i, j) (symmetric; zero outside the band).
    #[must_use]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.slot(i, j).map_or(0.0, |s| self.data[s])
    }

    /// Adds `v` to elements (i, j) and (j, i). Returns false (and changes nothing) outside the band.
    pub fn add(&mut self, i: usize, j: usize, v: f64) -> bool {
        match self.slot(i, j) {
            Some(s) => {
                self.data[s] += v;
                true
            }
            None => false,
        }
    }

    /// `D A D` with D = diag(d): rescales row and column i by d_i (positive d keeps A positive definite).
    #[must_use]
    pub fn scaled(&self, d: &[f64]) -> Self {
        let mut out = self.clone();
        for i in 0..self.n {
            for j in i.saturating_sub(self.p)..=i {
                out.data[i * (self.p + 1) + j + self.p - i] *= d[i] * d[j];
            }
        }
        out
    }

    /// `A x`.
    #[must_use]
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.n];
        for i in 0..self.n {
            for j in i.saturating_sub(self.p)..=i {
                let a = self.data[i * (self.p + 1) + j + self.p - i];
                y[i] += a * x[j];
                if j != i {
                    y[j] += a * x[i];
                }
            }
        }
        y
    }

    /// The Cholesky factor, or `None` when a pivot is not positive (the matrix is not positive
    /// definite to working precision).
    #[must_use]
    pub fn cholesky(&self) -> Option<BandCholesky> {
        let (n, p) = (self.n, self.p);
        let w = p + 1;
        let mut l = vec![0.0; n * w];
        for i in 0..n {
            let lo = i.saturating_sub(p);
            for j in lo..=i {
                let mut s = self.data[i * w + j + p - i];
                for k in lo.max(j.saturating_sub(p))..j {
                    s -= l[i * w + k + p - i] * l[j * w + k + p - j];
                }
                if j == i {
                    if !(s > 0.0 && s.is_finite()) {
                        return None;
                    }
                    l[i * w + p] = s.sqrt();
                } else {
                    l[i * w + j + p - i] = s / l[j * w + p];
                }
            }
        }
        Some(BandCholesky { n, p, l })
    }
}

/// The lower-triangular band factor L of `A = L Lᵀ`.
#[derive(Clone, Debug, PartialEq)]
pub struct BandCholesky {
    n: usize,
    p: usize,
    l: Vec<f64>,
}

impl BandCholesky {
    #[must_use]
    pub fn size(&self) -> usize {
        self.n
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.l[i * (self.p + 1) + j + self.p - i]
    }

    /// Solves `L y = b` in place (whitening: for b with covariance A, y has covariance I).
    pub fn whiten(&self, b: &mut [f64]) {
        for i in 0..self.n {
            let mut s = b[i];
            for j in i.saturating_sub(self.p)..i {
                s -= self.at(i, j) * b[j];
            }
            b[i] = s / self.at(i, i);
        }
    }

    /// Solves `Lᵀ x = y` in place.
    pub fn unwhiten_transpose(&self, y: &mut [f64]) {
        for i in (0..self.n).rev() {
            let mut s = y[i];
            for k in i + 1..(i + self.p + 1).min(self.n) {
                s -= self.at(k, i) * y[k];
            }
            y[i] = s / self.at(i, i);
        }
    }

    /// `A⁻¹ b`.
    #[must_use]
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let mut x = b.to_vec();
        self.whiten(&mut x);
        self.unwhiten_transpose(&mut x);
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_and_solve_match_dense_elimination() {
        // A random symmetric diagonally dominant band matrix against the dense solver.
        let (n, p) = (17, 4);
        let mut a = BandMatrix::zeros(n, p);
        let mut state = 12345_u64;
        let mut rnd = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..n {
            for j in i.saturating_sub(p)..i {
                a.add(i, j, rnd());
            }
            a.add(i, i, 3.0 + rnd());
        }
        assert!(!a.add(10, 2, 1.0), "outside the band");
        let dense: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| a.get(i, j)).collect()).collect();
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let x = a.cholesky().expect("positive definite").solve(&b);
        let bx: Vec<Vec<f64>> = b.iter().map(|v| vec![*v]).collect();
        let xd = super::super::linalg::solve(&dense, &bx).expect("regular");
        for i in 0..n {
            assert!((x[i] - xd[i][0]).abs() < 1e-12, "row {i}: {} vs {}", x[i], xd[i][0]);
        }
        // A x reproduces b.
        let ax = a.mul_vec(&x);
        assert!(ax.iter().zip(&b).all(|(u, v)| (u - v).abs() < 1e-12));
        // Not positive definite: refused.
        let mut bad = BandMatrix::zeros(3, 1);
        bad.add(0, 0, 1.0);
        bad.add(1, 0, 2.0);
        bad.add(1, 1, 1.0);
        bad.add(2, 2, 1.0);
        assert!(bad.cholesky().is_none());
    }
}
