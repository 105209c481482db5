"""Exact (rational) coefficient tables of the strapdown attitude algorithms in
crates/astrosins-core/src/integrate/strapdown_tables.rs (docs/integration.md, "Design").

    python scripts/strapdown_coefficients.py > crates/astrosins-core/src/integrate/strapdown_tables.rs

For a window of increments θ_n = ∫ over step n of ω (unit steps, n relative to the step s = 0):
* pairs c_ij (i < j) of the second-order term Σ c_ij θ_i × θ_j: the least-norm solution of
  (a) exactness for polynomial rates of degree ≤ p (the term equals ½∫α×ω over step 0) and
  (b) Taylor matching of the coning response 8 sin²(λ/2) Σ c_ij sin((j−i)λ) = λ − sin λ through λ^(2q+1);
* the histopolation matrix M: the polynomial ω̃(u) = Σ a_k u^k (u ∈ [0, 1] over step 0) whose integral
  over every step n of the window is θ_n, a = M θ;
* the weights of the Legendre moments w1, w2, w3 of that polynomial over step 0 (the α's of the
  sixth-order Magnus method of Blanes, Casas & Ros, BIT 40 (2000)).
Only the standard library (fractions) is used, so the tables are reproducible anywhere.
"""

from fractions import Fraction as F
from math import factorial


def sin_ser(d: int, n: int) -> list[F]:
    return [F(0) if k % 2 == 0 else F((-1) ** ((k - 1) // 2) * d**k, factorial(k)) for k in range(n + 1)]


def cos_ser(d: int, n: int) -> list[F]:
    return [F((-1) ** (k // 2) * d**k, factorial(k)) if k % 2 == 0 else F(0) for k in range(n + 1)]


def mul(a: list[F], b: list[F], n: int) -> list[F]:
    out = [F(0)] * (n + 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            if i + j <= n:
                out[i + j] += x * y
    return out


def cone_row(d: int, n: int) -> list[F]:
    """Taylor series of 8 sin²(λ/2) sin(dλ) = 4 (1 − cos λ) sin(dλ)."""
    omc = [-c for c in cos_ser(1, n)]
    omc[0] += 1
    return [4 * x for x in mul(omc, sin_ser(d, n), n)]


def cone_exact(n: int) -> list[F]:
    """Taylor series of λ − sin λ."""
    s = [-x for x in sin_ser(1, n)]
    s[1] += 1
    return s


def theta_mono(i: int, k: int) -> F:
    """∫ over [i, i+1] of u^k."""
    return F((i + 1) ** (k + 1) - i ** (k + 1), k + 1)


def exact_pair(k: int, l: int) -> F:
    """Coefficient of a_k × a_l (k < l) in ½∫_0^1 α × ω̃, α(u) = ∫_0^u ω̃."""
    return F(l - k, 2 * (k + 1) * (l + 1) * (k + l + 2))


def solve(a: list[list[F]], b: list[F]) -> list[F]:
    n = len(b)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for i in range(n):
        p = next(r for r in range(i, n) if m[r][i] != 0)
        m[i], m[p] = m[p], m[i]
        for r in range(n):
            if r != i and m[r][i] != 0:
                f = m[r][i] / m[i][i]
                m[r] = [x - f * y for x, y in zip(m[r], m[i])]
    return [m[i][n] / m[i][i] for i in range(n)]


def independent_rows(a: list[list[F]], b: list[F]) -> tuple[list[list[F]], list[F]]:
    """Drops rows that are combinations of earlier ones (checking consistency)."""
    basis: list[list[F]] = []
    keep_a, keep_b = [], []
    for row, rhs in zip(a, b):
        r = row[:] + [rhs]
        for v in basis:
            piv = next(i for i, x in enumerate(v) if x != 0)
            if r[piv] != 0:
                f = r[piv] / v[piv]
                r = [x - f * y for x, y in zip(r, v)]
        if any(x != 0 for x in r[:-1]):
            basis.append(r)
            keep_a.append(row)
            keep_b.append(rhs)
        elif r[-1] != 0:
            raise ValueError("inconsistent constraints")
    return keep_a, keep_b


def design(nodes: list[int], p: int, q: int) -> list[tuple[int, int, F]]:
    pairs = [(i, j) for a, i in enumerate(nodes) for j in nodes[a + 1 :]]
    rows, rhs = [], []
    for k in range(p + 1):
        for l in range(k + 1, p + 1):
            rows.append([theta_mono(i, k) * theta_mono(j, l) - theta_mono(i, l) * theta_mono(j, k) for i, j in pairs])
            rhs.append(exact_pair(k, l))
    n = 2 * q + 3
    e = cone_exact(n)
    cr = {d: cone_row(d, n) for d in range(1, len(nodes))}
    for k in range(3, 2 * q + 2, 2):
        rows.append([cr[j - i][k] for i, j in pairs])
        rhs.append(e[k])
    a, b = independent_rows(rows, rhs)
    # Least norm: c = Aᵀ (A Aᵀ)⁻¹ b.
    g = [[sum(x * y for x, y in zip(r1, r2)) for r2 in a] for r1 in a]
    y = solve(g, b)
    c = [sum(a[r][m] * y[r] for r in range(len(a))) for m in range(len(pairs))]
    return [(i, j, v) for (i, j), v in zip(pairs, c) if v != 0]


def histopolation(nodes: list[int]) -> list[list[F]]:
    """M with a = M θ for the polynomial of degree len(nodes) − 1 (u = 0 at the start of step 0)."""
    n = len(nodes)
    a = [[theta_mono(i, k) for k in range(n)] for i in nodes]
    cols = [solve([r[:] for r in a], [F(int(r == c)) for r in range(n)]) for c in range(n)]
    return [[cols[j][i] for j in range(n)] for i in range(n)]


def moment(pw: int, k: int) -> F:
    """∫_0^1 (u − ½)^pw u^k du."""
    return sum(F(factorial(pw), factorial(m) * factorial(pw - m)) * F(-1, 2) ** (pw - m) * F(1, m + k + 1) for m in range(pw + 1))


def alphas(nodes: list[int]) -> list[list[F]]:
    """Weights on θ_n of w1, w2, w3: the quadratic Legendre projection of ω̃ over step 0 written as
    w1 + w2 (u − ½) + w3 (u − ½)² (exact moments m0, m1, m2: w2 = 12 m1, w3 = 180 (m2 − m0/12),
    w1 = m0 − w3/12)."""
    mm = histopolation(nodes)
    n = len(nodes)
    m = [[sum(moment(pw, k) * mm[k][j] for k in range(n)) for j in range(n)] for pw in range(3)]
    w2 = [12 * x for x in m[1]]
    w3 = [180 * (x - y / 12) for x, y in zip(m[2], m[0])]
    w1 = [x - y / 12 for x, y in zip(m[0], w3)]
    return [w1, w2, w3]


def lit(x: F) -> str:
    return repr(float(x)) if x != 0 else "0.0"


VARIANTS = {
    # name: (nodes relative to step 0, exact polynomial degree p, coning orders q)
    "SMOOTHED": ([-3, -2, -1, 0, 1, 2, 3], 5, 6),
    "CAUSAL": ([-4, -3, -2, -1, 0], 2, 4),
    "TWO_SAMPLE": ([-1, 0], 1, 1),
}


def main() -> None:
    print("//! Generated by `python scripts/strapdown_coefficients.py` (exact rational design, printed as f64);")
    print("//! do not edit. The constraints each table meets are re-checked by tests/val_strapdown.rs.")
    print("#![allow(clippy::excessive_precision, clippy::unreadable_literal)]")
    for name, (nodes, p, q) in VARIANTS.items():
        n = len(nodes)
        # The classical two-sample algorithm is the unique design on two increments.
        pairs = design(nodes, p, q)
        off = -nodes[0]
        print()
        print(f"/// {name}: window offsets {nodes[0]}..={nodes[-1]}, exact to degree {p}, coning through λ^{2 * q + 1}.")
        print(f"pub const {name}_PAIRS: [(usize, usize, f64); {len(pairs)}] = [")
        for i, j, v in pairs:
            print(f"    ({i + off}, {j + off}, {lit(v)}), // {v}")
        print("];")
        mm = histopolation(nodes)
        print(f"/// {name}: a = M θ, ω̃(u) = Σ a_k u^k over the step (u ∈ [0, 1]).")
        print(f"pub const {name}_POLY: [[f64; {n}]; {n}] = [")
        for row in mm:
            print("    [" + ", ".join(lit(x) for x in row) + "],")
        print("];")
        if name == "TWO_SAMPLE":
            continue  # the classical algorithm has no higher-order terms
        al = alphas(nodes)
        print(f"/// {name}: weights of the Legendre moments w1, w2, w3 over the step.")
        print(f"pub const {name}_ALPHA: [[f64; {n}]; 3] = [")
        for row in al:
            print("    [" + ", ".join(lit(x) for x in row) + "],")
        print("];")


if __name__ == "__main__":
    main()
