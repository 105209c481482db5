"""Exact (rational) coefficient tables of the strapdown attitude algorithms in
crates/astrosins-core/src/integrate/strapdown_tables.rs (docs/integration.md, "Design").

    python scripts/strapdown_coefficients.py > crates/astrosins-core/src/integrate/strapdown_tables.rs && cargo fmt

For a window of increments θ_n = ∫ over step n of ω (unit steps, n relative to the step s = 0):
* pairs c_ij (i < j) of the second-order term Σ c_ij θ_i × θ_j: the least-norm solution of
  (a) exactness for polynomial rates of degree ≤ p (the term equals ½∫α×ω over step 0) and
  (b) Taylor matching of the coning response 8 sin²(λ/2) Σ c_ij sin((j−i)λ) = λ − sin λ through λ^(2q+1);
* the histopolation matrix M: the polynomial ω̃(u) = Σ a_k u^k (u ∈ [0, 1] over step 0) whose integral
  over every step n of the window is θ_n, a = M θ;
* the weights of the Legendre moments w1, w2, w3 of that polynomial over step 0 (the α's of the
  sixth-order Magnus method of Blanes, Casas & Ros, BIT 40 (2000)).
Only the standard library (fractions) is used, so the tables are reproducible anywhere.

    python scripts/strapdown_coefficients.py --compare

prints the frequency responses of the candidate designs (docs/integration.md, "Choice").
"""

import cmath
import math
import sys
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


def exact_pair(k: int, m: int) -> F:
    """Coefficient of a_k × a_m (k < m) in ½∫_0^1 α × ω̃, α(u) = ∫_0^u ω̃."""
    return F(m - k, 2 * (k + 1) * (m + 1) * (k + m + 2))


def solve(a: list[list[F]], b: list[F]) -> list[F]:
    n = len(b)
    m = [[*row[:], b[i]] for i, row in enumerate(a)]
    for i in range(n):
        p = next(r for r in range(i, n) if m[r][i] != 0)
        m[i], m[p] = m[p], m[i]
        for r in range(n):
            if r != i and m[r][i] != 0:
                f = m[r][i] / m[i][i]
                m[r] = [x - f * y for x, y in zip(m[r], m[i], strict=True)]
    return [m[i][n] / m[i][i] for i in range(n)]


def independent_rows(a: list[list[F]], b: list[F]) -> tuple[list[list[F]], list[F]]:
    """Drops rows that are combinations of earlier ones (checking consistency)."""
    basis: list[list[F]] = []
    keep_a, keep_b = [], []
    for row, rhs in zip(a, b, strict=True):
        r = [*row[:], rhs]
        for v in basis:
            piv = next(i for i, x in enumerate(v) if x != 0)
            if r[piv] != 0:
                f = r[piv] / v[piv]
                r = [x - f * y for x, y in zip(r, v, strict=True)]
        if any(x != 0 for x in r[:-1]):
            basis.append(r)
            keep_a.append(row)
            keep_b.append(rhs)
        elif r[-1] != 0:
            raise ValueError("inconsistent constraints")
    return keep_a, keep_b


def constraints(nodes: list[int], p: int, q: int) -> tuple[list[tuple[int, int]], list[list[F]], list[F]]:
    pairs = [(i, j) for a, i in enumerate(nodes) for j in nodes[a + 1 :]]
    rows, rhs = [], []
    for k in range(p + 1):
        for m in range(k + 1, p + 1):
            rows.append([theta_mono(i, k) * theta_mono(j, m) - theta_mono(i, m) * theta_mono(j, k) for i, j in pairs])
            rhs.append(exact_pair(k, m))
    n = 2 * q + 3
    e = cone_exact(n)
    cr = {d: cone_row(d, n) for d in range(1, len(nodes))}
    for k in range(3, 2 * q + 2, 2):
        rows.append([cr[j - i][k] for i, j in pairs])
        rhs.append(e[k])
    a, b = independent_rows(rows, rhs)
    return pairs, a, b


def least_norm(a: list[list[F]], b: list[F]) -> list[F]:
    """c = Aᵀ (A Aᵀ)⁻¹ b (A of full row rank)."""
    g = [[sum(x * y for x, y in zip(r1, r2, strict=True)) for r2 in a] for r1 in a]
    y = solve(g, b)
    return [sum(a[r][m] * y[r] for r in range(len(a))) for m in range(len(a[0]))]


def design(nodes: list[int], p: int, q: int) -> list[tuple[int, int, F]]:
    """The least-norm coefficients meeting the conditions (exact rationals)."""
    pairs, a, b = constraints(nodes, p, q)
    c = least_norm(a, b)
    return [(i, j, v) for (i, j), v in zip(pairs, c, strict=True) if v != 0]


def null_space(a: list[list[F]]) -> list[list[F]]:
    """A basis of {x : A x = 0} by exact reduction to row echelon form."""
    m = [row[:] for row in a]
    n = len(m[0])
    piv_cols, r = [], 0
    for c in range(n):
        p = next((i for i in range(r, len(m)) if m[i][c] != 0), None)
        if p is None:
            continue
        m[r], m[p] = m[p], m[r]
        m[r] = [x / m[r][c] for x in m[r]]
        for i in range(len(m)):
            if i != r and m[i][c] != 0:
                f = m[i][c]
                m[i] = [x - f * y for x, y in zip(m[i], m[r], strict=True)]
        piv_cols.append(c)
        r += 1
    basis = []
    for free in (c for c in range(n) if c not in piv_cols):
        v = [F(0)] * n
        v[free] = F(1)
        for i, pc in enumerate(piv_cols):
            v[pc] = -m[i][free]
        basis.append(v)
    return basis


def solve_float(a: list[list[float]], b: list[float]) -> list[float]:
    n = len(b)
    m = [[*row[:], b[i]] for i, row in enumerate(a)]
    for i in range(n):
        p = max(range(i, n), key=lambda r: abs(m[r][i]))
        m[i], m[p] = m[p], m[i]
        for r in range(i + 1, n):
            f = m[r][i] / m[i][i]
            m[r] = [x - f * y for x, y in zip(m[r], m[i], strict=True)]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = (m[i][n] - sum(m[i][k] * x[k] for k in range(i + 1, n))) / m[i][i]
    return x


def tone_exact(lam: float) -> complex:
    """½∫_0^1 (u e^{iλu} − (e^{iλu} − 1)/(iλ)) du, the exact cross term of a constant rate with a tone
    (composite Simpson, 2000 panels: error below 1e-13)."""
    n = 2000
    acc = 0j
    for m in range(n + 1):
        u = m / n
        w = 1 if m in (0, n) else (4 if m % 2 else 2)
        acc += w * (u * cmath.exp(1j * lam * u) - (cmath.exp(1j * lam * u) - 1) / (1j * lam))
    return 0.5 * acc / (3 * n)


def tone_form(pairs: list[tuple[int, int, F]], lam: float) -> complex:
    """The form's cross term of a constant rate with a tone: g(λ) Σ c_ij (e^{iλj} − e^{iλi})."""
    g = (cmath.exp(1j * lam) - 1) / (1j * lam)
    return g * sum(float(c) * (cmath.exp(1j * lam * j) - cmath.exp(1j * lam * i)) for i, j, c in pairs)


def design_minimax_tone(nodes: list[int], p: int, q: int, iterations: int = 300) -> list[tuple[int, int, float]]:
    """The coefficients meeting the conditions whose constant × tone error, relative to the two-sample
    algorithm's, has the smallest maximum over f/fg ∈ (0, ½) (Lawson's iteratively reweighted least
    squares over the null space of the conditions; the conditions hold to rounding)."""
    pairs, a, b = constraints(nodes, p, q)
    c0 = [float(x) for x in least_norm(a, b)]
    basis = [[float(x) for x in v] for v in null_space(a)]
    lams = [2 * math.pi * (k + 0.5) / 400 for k in range(200)]
    two = [(-1, 0, F(1, 12))]
    rows, rhs = [], []
    for lam in lams:
        ex = tone_exact(lam)
        scale = 1.0 / abs(tone_form(two, lam) - ex)
        base = tone_form([(i, j, c) for (i, j), c in zip(pairs, c0, strict=True)], lam)
        cols = [tone_form([(i, j, v) for (i, j), v in zip(pairs, vec, strict=True)], lam) for vec in basis]
        rows.append([scale * z for z in cols])
        rhs.append(scale * (ex - base))
    w = [1.0 / len(lams)] * len(lams)
    z = [0.0] * len(basis)
    for _ in range(iterations):
        # Weighted normal equations on the real and imaginary parts.
        k = len(basis)
        g = [
            [sum(w[r] * (rows[r][i].conjugate() * rows[r][j]).real for r in range(len(lams))) for j in range(k)]
            for i in range(k)
        ]
        h = [sum(w[r] * (rows[r][i].conjugate() * rhs[r]).real for r in range(len(lams))) for i in range(k)]
        # Directions the tone response does not see stay at the least-norm solution (a tiny ridge).
        ridge = 1e-12 * max(g[i][i] for i in range(k))
        for i in range(k):
            g[i][i] += ridge
        z = solve_float(g, h)
        err = [abs(sum(rows[r][i] * z[i] for i in range(k)) - rhs[r]) for r in range(len(lams))]
        w = [wi * e for wi, e in zip(w, err, strict=True)]
        tot = sum(w)
        w = [wi / tot for wi in w]
    c = [c0[m] + sum(z[i] * basis[i][m] for i in range(len(basis))) for m in range(len(pairs))]
    return [(i, j, v) for (i, j), v in zip(pairs, c, strict=True)]


def histopolation(nodes: list[int]) -> list[list[F]]:
    """M with a = M θ for the polynomial of degree len(nodes) − 1 (u = 0 at the start of step 0)."""
    n = len(nodes)
    a = [[theta_mono(i, k) for k in range(n)] for i in nodes]
    cols = [solve([r[:] for r in a], [F(int(r == c)) for r in range(n)]) for c in range(n)]
    return [[cols[j][i] for j in range(n)] for i in range(n)]


def moment(pw: int, k: int) -> F:
    """∫_0^1 (u − ½)^pw u^k du."""
    return sum(
        F(factorial(pw), factorial(m) * factorial(pw - m)) * F(-1, 2) ** (pw - m) * F(1, m + k + 1)
        for m in range(pw + 1)
    )


def alphas(nodes: list[int]) -> list[list[F]]:
    """Weights on θ_n of w1, w2, w3: the quadratic Legendre projection of ω̃ over step 0 written as
    w1 + w2 (u − ½) + w3 (u − ½)² (exact moments m0, m1, m2: w2 = 12 m1, w3 = 180 (m2 − m0/12),
    w1 = m0 − w3/12)."""
    mm = histopolation(nodes)
    n = len(nodes)
    m = [[sum(moment(pw, k) * mm[k][j] for k in range(n)) for j in range(n)] for pw in range(3)]
    w2 = [12 * x for x in m[1]]
    w3 = [180 * (x - y / 12) for x, y in zip(m[2], m[0], strict=True)]
    w1 = [x - y / 12 for x, y in zip(m[0], w3, strict=True)]
    return [w1, w2, w3]


def lit(x: F | float) -> str:
    return repr(float(x)) if x != 0 else "0.0"


VARIANTS = {
    # name: (nodes relative to step 0, exact polynomial degree p, coning orders q, minimax tone)
    "SMOOTHED": ([-3, -2, -1, 0, 1, 2, 3], 5, 6, False),
    "CAUSAL": ([-5, -4, -3, -2, -1, 0], 2, 5, True),
    "TWO_SAMPLE": ([-1, 0], 1, 1, False),
}


def taylor_past(d_max: int) -> list[tuple[int, int, F]]:
    """Coning-optimal cross products θ_{s−d} × θ_s, d = 1..d_max (Miller 1983, Ignagni 1990)."""
    n = 2 * d_max + 3
    e = cone_exact(n)
    rows = [cone_row(d, n) for d in range(1, d_max + 1)]
    ks = list(range(3, 2 * d_max + 2, 2))
    c = solve([[rows[j][k] for j in range(d_max)] for k in ks], [e[k] for k in ks])
    return [(-d, 0, c[d - 1]) for d in range(1, d_max + 1)]


def cone_ratio(pairs: list[tuple[int, int, F]], f: float) -> float:
    """|coning error| / |two-sample coning error| at f = f_cone / f_gyro."""
    lam = 2 * math.pi * f
    s2 = math.sin(lam / 2) ** 2
    ex = lam - math.sin(lam)
    r = 8 * s2 * sum(float(c) * math.sin((j - i) * lam) for i, j, c in pairs)
    two = 8 * s2 * math.sin(lam) / 12
    return abs(r - ex) / abs(two - ex)


def tone_ratio(pairs: list[tuple[int, int, F]], f: float) -> float:
    """|error| / |two-sample error| of the cross term of a constant rate with a tone at f = f_tone/f_gyro."""
    lam = 2 * math.pi * f
    ex = tone_exact(lam)
    return abs(tone_form(pairs, lam) - ex) / abs(tone_form([(-1, 0, F(1, 12))], lam) - ex)


def compare() -> None:
    cands = [
        ("two-sample (Savage 1998)", [(-1, 0, F(1, 12))], 1, 0),
        ("past cross products d ≤ 2 (Miller/Ignagni)", taylor_past(2), 1, 0),
        ("past cross products d ≤ 3", taylor_past(3), 1, 0),
        ("past cross products d ≤ 4", taylor_past(4), 1, 0),
        ("rate polynomial, window 5 (s−2..s+2)", design([-2, -1, 0, 1, 2], 4, 0), 4, 2),
        ("rate polynomial, window 7 (s−3..s+3)", design([-3, -2, -1, 0, 1, 2, 3], 6, 0), 6, 3),
        ("rate polynomial, causal window 4 (s−3..s)", design([-3, -2, -1, 0], 3, 0), 3, 0),
        ("designed, window 5 (p = 3, q = 4)", design([-2, -1, 0, 1, 2], 3, 4), 3, 2),
        ("**smoothed**: designed, window 7 (p = 5, q = 6)", design([-3, -2, -1, 0, 1, 2, 3], 5, 6), 5, 3),
        ("designed, window s−4..s (p = 2, q = 4), least norm", design([-4, -3, -2, -1, 0], 2, 4), 2, 0),
        ("designed, window s−4..s (p = 3, q = 4), least norm", design([-4, -3, -2, -1, 0], 3, 4), 3, 0),
        ("designed, window s−4..s (p = 2, q = 4), minimax tone", design_minimax_tone([-4, -3, -2, -1, 0], 2, 4), 2, 0),
        (
            "**causal**: designed, window s−5..s (p = 2, q = 5), minimax tone",
            design_minimax_tone([-5, -4, -3, -2, -1, 0], 2, 5),
            2,
            0,
        ),
    ]
    fs = [1 / 32, 1 / 16, 1 / 8, 1 / 4, 3 / 8]
    above = [0.25 + 0.25 * k / 40 for k in range(1, 40)]
    print(
        "| candidate | exact degree | look-ahead | coning ratio at f/fg = 1/32, 1/16, 1/8, 1/4, 3/8 "
        "| coning max (1/4, 1/2) | tone ratio at 1/16, 1/4 | tone max (0, 1/2) |"
    )
    print("|---|---:|---:|---|---:|---|---:|")
    for name, pairs, p, ahead in cands:
        cr = ", ".join(f"{cone_ratio(pairs, f):.2g}" for f in fs)
        cmax = max(cone_ratio(pairs, f) for f in above)
        tr = ", ".join(f"{tone_ratio(pairs, f):.2g}" for f in (1 / 16, 1 / 4))
        tmax = max(tone_ratio(pairs, k / 80) for k in range(1, 40))
        print(f"| {name} | {p} | {ahead} | {cr} | {cmax:.2f} | {tr} | {tmax:.2f} |")


def rate_noise() -> None:
    """Noise gain of the rate polynomial's ω(τ): |weights on the window| relative to θ_s/Tq (gain 1)."""
    print()
    print("| rate polynomial | τ = 0 | τ = 0.5 | τ = 1 |")
    print("|---|---:|---:|---:|")
    for name, (nodes, *_rest) in VARIANTS.items():
        mm = histopolation(nodes)
        gains = []
        for tau in (F(0), F(1, 2), F(1)):
            w = [sum(mm[k][j] * tau**k for k in range(len(nodes))) for j in range(len(nodes))]
            gains.append(math.sqrt(sum(float(x) ** 2 for x in w)))
        print(f"| {name.lower()} ({nodes[0]}..{nodes[-1]}) | " + " | ".join(f"{g:.2f}" for g in gains) + " |")


def main() -> None:
    if "--compare" in sys.argv:
        compare()
        rate_noise()
        return
    print("//! Generated by `python scripts/strapdown_coefficients.py` + `cargo fmt` (exact rational design, as f64);")
    print("//! do not edit. The constraints each table meets are re-checked by tests/val_strapdown.rs.")
    print("#![allow(clippy::excessive_precision, clippy::unreadable_literal)]")
    for name, (nodes, p, q, minimax) in VARIANTS.items():
        n = len(nodes)
        # The classical two-sample algorithm is the unique design on two increments.
        pairs: list[tuple[int, int, F | float]] = list(
            design_minimax_tone(nodes, p, q) if minimax else design(nodes, p, q)
        )
        off = -nodes[0]
        how = ", smallest largest constant × tone error" if minimax else ", least norm"
        print()
        span = f"{nodes[0]}..={nodes[-1]}"
        print(f"/// {name}: window offsets {span}, exact to degree {p}, coning through λ^{2 * q + 1}{how}.")
        print(f"pub const {name}_PAIRS: [(usize, usize, f64); {len(pairs)}] = [")
        for i, j, v in pairs:
            note = f" // {v}" if isinstance(v, F) else ""
            print(f"    ({i + off}, {j + off}, {lit(v)}),{note}")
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
