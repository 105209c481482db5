//! The smoother's store of forward instants and its backward RTS pass (equations in the docs of
//! [`super`]). An instant holds the prior and posterior state and covariance at one gyro step with
//! AS updates or an output row, and the transition from the previous instant; after the backward
//! pass its posterior fields hold the smoothed values.

use super::Row;
use astrosins_core::correct::mekf::MekfState;
use astrosins_core::math::{error_vector, mat6, vec3, Mat3, Mat6, Quat, Vec3};

/// Instants per storage block (blocks, not one growing vector: no reallocation of the whole store).
const BLOCK: usize = 4096;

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

#[derive(Clone, Copy, Debug)]
struct Instant {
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

/// The instants of a forward pass, in time order.
#[derive(Clone, Debug, Default)]
pub struct Instants {
    blocks: Vec<Vec<Instant>>,
    len: usize,
    /// After the backward pass: the next instant to read rows from.
    next: usize,
}

impl Instants {
    /// Number of instants held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// No instant held.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn get(&self, k: usize) -> &Instant {
        &self.blocks[k / BLOCK][k % BLOCK]
    }

    fn get_mut(&mut self, k: usize) -> &mut Instant {
        &mut self.blocks[k / BLOCK][k % BLOCK]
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
    ) {
        if self.len % BLOCK == 0 {
            self.blocks.push(Vec::with_capacity(BLOCK));
        }
        let inst = Instant {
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
        };
        if let Some(b) = self.blocks.last_mut() {
            b.push(inst);
            self.len += 1;
        }
    }

    /// The backward pass: every instant's posterior fields become the smoothed values (ω̂ with the
    /// smoothed bias). False when there is no instant.
    pub(super) fn smooth(&mut self) -> bool {
        let n = self.len;
        if n == 0 {
            return false;
        }
        let last = self.get(n - 1);
        let (mut qs, mut bs, mut ps) = (last.q_post, last.b_post, unpack(&last.p_post));
        for k in (0..n - 1).rev() {
            let (cur, next) = (*self.get(k), *self.get(k + 1));
            let p_post = unpack(&cur.p_post);
            let p_prior_next = unpack(&next.p_prior);
            let phi =
                mat6::from_blocks(&next.phi_a, &next.phi_b, &[[0.0; 3]; 3], &astrosins_core::math::mat3::IDENTITY);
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
            Self::set_smoothed(self.get_mut(k + 1), qs, bs, &ps);
            (qs, bs, ps) = (q_k, b_k, p_k);
        }
        Self::set_smoothed(self.get_mut(0), qs, bs, &ps);
        self.next = 0;
        true
    }

    fn set_smoothed(inst: &mut Instant, q: Quat, b: Vec3, p: &Mat6) {
        // ω̂ = corrected gyro rate + b̂: replace the forward bias by the smoothed one.
        inst.omega = vec3::add(vec3::sub(inst.omega, inst.b_post), b);
        inst.q_post = q;
        inst.b_post = b;
        inst.p_post = pack(p);
    }

    /// Up to `max` rows (the instants that are output rows), in time order, from where the last
    /// call stopped; returns how many were appended.
    pub(super) fn pop_rows(&mut self, max: usize, rows: &mut Vec<Row>) -> usize {
        let mut added = 0;
        while added < max && self.next < self.len {
            let inst = self.get(self.next);
            if inst.is_row {
                rows.push(Row {
                    t: inst.t,
                    q: inst.q_post,
                    omega: inst.omega,
                    bias: inst.b_post,
                    p: unpack(&inst.p_post),
                });
                added += 1;
            }
            self.next += 1;
        }
        added
    }
}
