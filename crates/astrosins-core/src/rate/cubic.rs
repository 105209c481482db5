//! Cubic rate polynomial per To, pasted to its neighbours (paper §5).
//!
//! On each interval [t_k, t_k + To) the four sub-interval increments I_1..I_4 (each over To/4) are
//! known. Two cubics are built from them (u = τ/To ∈ [0, 1], one cubic per component):
//!
//! * the **unique cubic** `c_k` with `∫_{(j−1)/4}^{j/4} c_k du · To = I_j`, j = 1..4 (exact when ω is a
//!   cubic, but discontinuous from one interval to the next);
//! * the **pasted cubic** `p_k` with `p_k(0) = n_k`, `p_k(1) = n_{k+1}`, `∫_0^{½} p_k = I_1 + I_2`,
//!   `∫_{½}^1 p_k = I_3 + I_4`, where the node value `n_k = ½(c_{k−1}(1) + c_k(0))` is the mean of the
//!   two unique cubics meeting at t_k.
//!
//! The pasted ω̂(t) is **C0-continuous** at every node (to roundoff), its integral over each half
//! interval equals the filtered increments (so it adds no attitude random walk), and it reproduces a
//! cubic ω(t) exactly (then c_{k−1} and c_k are the same cubic, so n_k is exact and the four
//! conditions are met by the true ω). It needs one interval of look-ahead (n_{k+1} needs c_{k+1}).
//! The paper refers to Somov (2009) for its own explicit relations; this construction is ours and is
//! documented in docs/sins.md. [`Cubic::eval`] outside [0, To] extrapolates (real-time mode).

use crate::math::Vec3;

/// A vector cubic ω(τ) = Σ_m a_m (τ/T)^m on an interval of length T = `span_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cubic {
    /// Coefficients a_0..a_3 (rad/s), each a 3-vector.
    pub a: [Vec3; 4],
    /// Interval length T [s].
    pub span_s: f64,
}

impl Cubic {
    /// The zero rate on an interval of length `span_s`.
    #[must_use]
    pub const fn zero(span_s: f64) -> Self {
        Self { a: [[0.0; 3]; 4], span_s }
    }

    /// ω at τ seconds after the interval start (any τ: outside [0, T] it extrapolates).
    #[inline]
    #[must_use]
    pub fn eval(&self, tau_s: f64) -> Vec3 {
        let u = tau_s / self.span_s;
        let [a0, a1, a2, a3] = self.a;
        let mut out = [0.0; 3];
        for (i, o) in out.iter_mut().enumerate() {
            *o = a0[i] + u * (a1[i] + u * (a2[i] + u * a3[i]));
        }
        out
    }

    /// ω at the interval start.
    #[must_use]
    pub fn start(&self) -> Vec3 {
        self.a[0]
    }

    /// ω at the interval end.
    #[must_use]
    pub fn end(&self) -> Vec3 {
        let [a0, a1, a2, a3] = self.a;
        [a0[0] + a1[0] + a2[0] + a3[0], a0[1] + a1[1] + a2[1] + a3[1], a0[2] + a1[2] + a2[2] + a3[2]]
    }

    /// ∫ ω dτ from τ0 to τ1 (rad).
    #[must_use]
    pub fn integral(&self, tau0_s: f64, tau1_s: f64) -> Vec3 {
        let (u0, u1) = (tau0_s / self.span_s, tau1_s / self.span_s);
        let prim = |u: f64, i: usize| {
            let [a0, a1, a2, a3] = self.a;
            u * (a0[i] + u * (a1[i] / 2.0 + u * (a2[i] / 3.0 + u * a3[i] / 4.0)))
        };
        let t = self.span_s;
        [t * (prim(u1, 0) - prim(u0, 0)), t * (prim(u1, 1) - prim(u0, 1)), t * (prim(u1, 2) - prim(u0, 2))]
    }
}

/// Inverse of a 4×4 matrix by Gauss–Jordan with partial pivoting (construction time only).
fn invert4(m: [[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut a = m;
    let mut inv = [[0.0; 4]; 4];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..4 {
        let mut piv = col;
        for r in col + 1..4 {
            if a[r][col].abs() > a[piv][col].abs() {
                piv = r;
            }
        }
        a.swap(col, piv);
        inv.swap(col, piv);
        let d = a[col][col];
        for k in 0..4 {
            a[col][k] /= d;
            inv[col][k] /= d;
        }
        for r in 0..4 {
            if r != col {
                let f = a[r][col];
                for k in 0..4 {
                    a[r][k] -= f * a[col][k];
                    inv[r][k] -= f * inv[col][k];
                }
            }
        }
    }
    inv
}

/// ∫_{u0}^{u1} u^m du.
fn mono_integral(m: usize, u0: f64, u1: f64) -> f64 {
    let p = (m + 1) as i32;
    (libm::pow(u1, f64::from(p)) - libm::pow(u0, f64::from(p))) / f64::from(p)
}

/// The linear maps from sub-interval increments (and node values) to cubic coefficients.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubicMaps {
    /// a = G⁻¹ (I/T): the unique cubic of four quarter-interval integrals.
    unique: [[f64; 4]; 4],
    /// a = H⁻¹ (n0, n1, J1/T, J2/T): the pasted cubic of two node values and two half integrals.
    pasted: [[f64; 4]; 4],
}

impl Default for CubicMaps {
    fn default() -> Self {
        Self::new()
    }
}

impl CubicMaps {
    /// Builds both maps (a few hundred flops; once per estimator).
    #[must_use]
    pub fn new() -> Self {
        let mut g = [[0.0; 4]; 4];
        for (j, row) in g.iter_mut().enumerate() {
            for (m, x) in row.iter_mut().enumerate() {
                *x = mono_integral(m, j as f64 / 4.0, (j + 1) as f64 / 4.0);
            }
        }
        let mut h = [[1.0, 0.0, 0.0, 0.0], [1.0; 4], [0.0; 4], [0.0; 4]];
        for (m, x2) in h[2].iter_mut().enumerate() {
            *x2 = mono_integral(m, 0.0, 0.5);
        }
        for (m, x3) in h[3].iter_mut().enumerate() {
            *x3 = mono_integral(m, 0.5, 1.0);
        }
        Self { unique: invert4(g), pasted: invert4(h) }
    }

    fn apply(map: &[[f64; 4]; 4], rhs: [Vec3; 4]) -> [Vec3; 4] {
        let mut a = [[0.0; 3]; 4];
        for (m, am) in a.iter_mut().enumerate() {
            for (j, r) in rhs.iter().enumerate() {
                for i in 0..3 {
                    am[i] += map[m][j] * r[i];
                }
            }
        }
        a
    }

    /// The unique cubic whose integrals over the four quarters of [0, T] are `incr` (rad).
    #[must_use]
    pub fn unique(&self, incr: &[Vec3; 4], span_s: f64) -> Cubic {
        let k = 1.0 / span_s;
        let rhs = [
            crate::math::vec3::scale(incr[0], k),
            crate::math::vec3::scale(incr[1], k),
            crate::math::vec3::scale(incr[2], k),
            crate::math::vec3::scale(incr[3], k),
        ];
        Cubic { a: Self::apply(&self.unique, rhs), span_s }
    }

    /// The pasted cubic: ω(0) = `n0`, ω(T) = `n1`, integrals `incr[0]+incr[1]` over the first half and
    /// `incr[2]+incr[3]` over the second.
    #[must_use]
    pub fn pasted(&self, n0: Vec3, n1: Vec3, incr: &[Vec3; 4], span_s: f64) -> Cubic {
        use crate::math::vec3;
        let k = 1.0 / span_s;
        let rhs = [n0, n1, vec3::scale(vec3::add(incr[0], incr[1]), k), vec3::scale(vec3::add(incr[2], incr[3]), k)];
        Cubic { a: Self::apply(&self.pasted, rhs), span_s }
    }
}

/// The streaming paster: feed the quarter increments of consecutive intervals, get the pasted
/// cubic of the previous interval (one interval of look-ahead).
#[derive(Clone, Copy, Debug)]
pub struct Paster {
    maps: CubicMaps,
    span_s: f64,
    /// The previous interval: its increments, unique cubic and start node.
    prev: Option<([Vec3; 4], Cubic, Vec3)>,
    /// Real-time mode: the end value of the last closed interval.
    causal_node: Option<Vec3>,
}

impl Paster {
    /// A paster for intervals of length `span_s` (To).
    #[must_use]
    pub fn new(span_s: f64) -> Self {
        Self { maps: CubicMaps::new(), span_s, prev: None, causal_node: None }
    }

    /// Forgets the history (a gap in the data): the next interval starts a new C0 piece.
    pub fn reset(&mut self) {
        self.prev = None;
        self.causal_node = None;
    }

    /// Real-time (causal) mode: the cubic of this interval at once, from the previous interval's end
    /// value to this interval's unique-cubic end value, with the two half integrals (C0, exact half
    /// integrals, exact for cubic ω; no look-ahead).
    pub fn push_causal(&mut self, incr: &[Vec3; 4]) -> Cubic {
        let c = self.maps.unique(incr, self.span_s);
        let start = self.causal_node.unwrap_or(c.start());
        let p = self.maps.pasted(start, c.end(), incr, self.span_s);
        self.causal_node = Some(c.end());
        self.prev = Some((*incr, c, start));
        p
    }

    /// Adds interval k's quarter increments; returns the pasted cubic of interval k − 1 (None for the first).
    pub fn push(&mut self, incr: &[Vec3; 4]) -> Option<Cubic> {
        let c = self.maps.unique(incr, self.span_s);
        let out = self.prev.map(|(pi, pc, pn)| {
            let node = crate::math::vec3::scale(crate::math::vec3::add(pc.end(), c.start()), 0.5);
            (self.maps.pasted(pn, node, &pi, self.span_s), node)
        });
        let start = match out {
            Some((_, node)) => node,
            None => c.start(),
        };
        self.prev = Some((*incr, c, start));
        out.map(|(p, _)| p)
    }

    /// The end of the record: the last interval's pasted cubic, ending on its own unique cubic's end value.
    pub fn flush(&mut self) -> Option<Cubic> {
        let out = self.prev.map(|(pi, pc, pn)| self.maps.pasted(pn, pc.end(), &pi, self.span_s));
        self.prev = None;
        out
    }
}
