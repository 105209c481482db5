//! The smoother's forward instants and its backward RTS pass (equations in the docs of [`super`]).
//! An instant holds the prior and posterior state and covariance at one gyro step with AS updates
//! or an output row, and the transition from the previous instant; after the backward pass its
//! posterior fields hold the smoothed values. The instants live in a [`Store`] (memory, then a
//! temporary file).

use super::store::{Store, BLOCK};
use super::{Row, RunError};
use astrosins_core::correct::mekf::MekfState;
use astrosins_core::math::{error_vector, mat3, mat6, vec3, Mat3, Mat6, Quat, Vec3};

/// A symmetric 6×6 matrix as its upper triangle, row by row (21 numbers).
type Sym6 = [f64; 21];

fn pack(p: &Mat6) -> Sym6 {
    let mut out = [0.0; 21];
    let mut n = 0;
    for (i, row) in p.iter().enumerate() {
        for x in row.iter().skip(i) {
            out[n] = *x;
            n += 1;
        }
    }
    out
}

// Index loops with constant bounds over fixed-size arrays (the triangle): structurally in bounds.
#[allow(clippy::needless_range_loop)]
fn unpack(s: &Sym6) -> Mat6 {
    let mut p = mat6::ZERO;
    let mut n = 0;
    for i in 0..6 {
        for j in i..6 {
            p[i][j] = s[n];
            p[j][i] = s[n];
            n += 1;
        }
    }
    p
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Instant {
    t: f64,
    is_row: bool,
    /// The filter restarted here: the backward pass does not cross it.
    restart: bool,
    q_prior: Quat,
    b_prior: Vec3,
    p_prior: Sym6,
    q_post: Quat,
    b_post: Vec3,
    p_post: Sym6,
    omega: Vec3,
    /// Φ from the previous instant to this one, blocks (A, B) of [[A, B], [0, I]].
    phi_a: Mat3,
    phi_b: Mat3,
}

/// Memory per instant [bytes].
pub const INSTANT_BYTES: usize = core::mem::size_of::<Instant>();

fn put(out: &mut [f64], at: &mut usize, xs: &[f64]) {
    out[*at..*at + xs.len()].copy_from_slice(xs);
    *at += xs.len();
}

fn take<const N: usize>(src: &[f64], at: &mut usize) -> [f64; N] {
    let mut out = [0.0; N];
    out.copy_from_slice(&src[*at..*at + N]);
    *at += N;
    out
}

fn mat3_flat(m: &Mat3) -> [f64; 9] {
    [m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2]]
}

fn mat3_of(f: [f64; 9]) -> Mat3 {
    [[f[0], f[1], f[2]], [f[3], f[4], f[5]], [f[6], f[7], f[8]]]
}

impl Instant {
    /// Numbers of an instant as the temporary file holds it.
    pub(super) const F64S: usize = 80;

    /// Every field as numbers (the flags as 0/1), exactly.
    pub(super) fn write_f64s(&self, out: &mut [f64; Self::F64S]) {
        let mut at = 0;
        put(out, &mut at, &[self.t, f64::from(u8::from(self.is_row)), f64::from(u8::from(self.restart))]);
        for xs in [&self.q_prior.0[..], &self.b_prior, &self.p_prior, &self.q_post.0, &self.b_post, &self.p_post] {
            put(out, &mut at, xs);
        }
        put(out, &mut at, &self.omega);
        put(out, &mut at, &mat3_flat(&self.phi_a));
        put(out, &mut at, &mat3_flat(&self.phi_b));
    }

    pub(super) fn from_f64s(src: &[f64; Self::F64S]) -> Instant {
        let mut at = 0;
        let [t, row, restart] = take::<3>(src, &mut at);
        Instant {
            t,
            is_row: row != 0.0,
            restart: restart != 0.0,
            q_prior: Quat(take(src, &mut at)),
            b_prior: take(src, &mut at),
            p_prior: take(src, &mut at),
            q_post: Quat(take(src, &mut at)),
            b_post: take(src, &mut at),
            p_post: take(src, &mut at),
            omega: take(src, &mut at),
            phi_a: mat3_of(take(src, &mut at)),
            phi_b: mat3_of(take(src, &mut at)),
        }
    }
}

/// The instants of a forward pass, in time order.
#[derive(Debug, Default)]
pub struct Instants {
    store: Store,
    /// After the backward pass: the next instant to read rows from.
    next: usize,
}

impl Instants {
    /// A store keeping at most `blocks` blocks of [`BLOCK`] instants in memory.
    #[must_use]
    pub fn with_memory_blocks(blocks: usize) -> Self {
        Self { store: Store::with_memory_blocks(blocks), next: 0 }
    }

    /// Number of instants held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.store.len()
    }

    /// No instant held.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.store.len() == 0
    }

    /// Instants in the temporary file.
    #[must_use]
    pub fn spilled(&self) -> usize {
        self.store.spilled()
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn record(
        &mut self,
        t: f64,
        is_row: bool,
        restart: bool,
        prior: &MekfState,
        post: &MekfState,
        phi_a: &Mat3,
        phi_b: &Mat3,
    ) -> Result<(), RunError> {
        self.store.push(Instant {
            t,
            is_row,
            restart,
            q_prior: prior.q_bi,
            b_prior: prior.bias_rad_s,
            p_prior: pack(&prior.p),
            q_post: post.q_bi,
            b_post: post.bias_rad_s,
            p_post: pack(&post.p),
            omega: post.omega_b_rad_s,
            phi_a: *phi_a,
            phi_b: *phi_b,
        })
    }

    /// The backward pass: every instant's posterior fields become the smoothed values (ω̂ with the
    /// smoothed bias). False when there is no instant.
    pub(super) fn smooth(&mut self) -> Result<bool, RunError> {
        let n = self.store.len();
        if n == 0 {
            return Ok(false);
        }
        // `next` holds the forward values of instant k + 1, the loop variables its smoothed ones.
        let mut next = self.store.get(n - 1)?;
        let (mut qs, mut bs, mut ps) = (next.q_post, next.b_post, unpack(&next.p_post));
        for k in (0..n - 1).rev() {
            let cur = self.store.get(k)?;
            let p_post = unpack(&cur.p_post);
            let p_prior_next = unpack(&next.p_prior);
            let phi = mat6::from_blocks(&next.phi_a, &next.phi_b, &[[0.0; 3]; 3], &mat3::IDENTITY);
            // C = P⁺_k Φᵀ (P⁻_{k+1})⁻¹; a singular prior (no process noise at all) leaves the forward value.
            let c = match mat6::spd_inverse(&p_prior_next) {
                Some(inv) if !next.restart => mat6::mul(&mat6::mul(&p_post, &mat6::transpose(&phi)), &inv),
                _ => mat6::ZERO,
            };
            let dth = error_vector(&next.q_prior, &qs);
            let db = vec3::sub(bs, next.b_prior);
            let dx = mat6::mul_vec(&c, &[dth[0], dth[1], dth[2], db[0], db[1], db[2]]);
            let q_k = cur.q_post.mul(&Quat::from_rotvec([dx[0], dx[1], dx[2]])).normalized().unwrap_or(cur.q_post);
            let b_k = vec3::add(cur.b_post, [dx[3], dx[4], dx[5]]);
            let dp = mat6::sub(&ps, &p_prior_next);
            let p_k = mat6::symmetrized(&mat6::add(&p_post, &mat6::mul(&mat6::mul(&c, &dp), &mat6::transpose(&c))));
            self.store.set(k + 1, Self::smoothed(next, qs, bs, &ps))?;
            if (k + 1) % BLOCK == 0 {
                self.store.release((k + 1) / BLOCK)?;
            }
            (qs, bs, ps) = (q_k, b_k, p_k);
            next = cur;
        }
        self.store.set(0, Self::smoothed(next, qs, bs, &ps))?;
        self.store.release(0)?;
        self.next = 0;
        Ok(true)
    }

    fn smoothed(mut inst: Instant, q: Quat, b: Vec3, p: &Mat6) -> Instant {
        // ω̂ = corrected gyro rate + b̂: replace the forward bias by the smoothed one.
        inst.omega = vec3::add(vec3::sub(inst.omega, inst.b_post), b);
        inst.q_post = q;
        inst.b_post = b;
        inst.p_post = pack(p);
        inst
    }

    /// Up to `max` rows (the instants that are output rows), in time order, from where the last
    /// call stopped; returns how many were appended.
    pub(super) fn pop_rows(&mut self, max: usize, rows: &mut Vec<Row>) -> Result<usize, RunError> {
        let mut added = 0;
        while added < max && self.next < self.store.len() {
            let inst = self.store.get(self.next)?;
            if inst.is_row {
                rows.push(Row {
                    t: inst.t,
                    q: inst.q_post,
                    omega: inst.omega,
                    bias: inst.b_post,
                    p: unpack(&inst.p_post),
                    quality: true,
                });
                added += 1;
            }
            self.next += 1;
            if self.next % BLOCK == 0 {
                self.store.release(self.next / BLOCK - 1)?;
            }
        }
        Ok(added)
    }
}
