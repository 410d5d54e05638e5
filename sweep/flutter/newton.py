"""The Newton iteration of the batched p-k (:mod:`sweep.flutter.batch`), compiled.

For every root of a stack, on its own, Newton's method for the nonlinear eigenproblem
(Ruhe, SIAM J. Numer. Anal. 10(4), 1973, Sec. 3, "nonlinear inverse iteration") of
the p-k matrix of mass-normalised modes (:mod:`sweep.flutter.batch`, module docstring):

    T(p; k) = p^2 I - (rho c V / 4) (Q_I(k) / k) p + (1 + i g) K - (rho V^2 / 2) Q_R(k),
    T'(p)   = 2p I - (rho c V / 4) Q_I(k) / k,
    u = T(p)^-1 T'(p) x,   p <- p - (v^H x) / (v^H u),   x <- u / (v^H u),   k <- |Im p| c / (2V),

from (p0, x0), v = x0, x scaled so that v^H x = 1, until p moves by at most
``p_tol`` (|p| + w_tiny) and k by at most ``tol`` max(k, 1e-3) in one step (k = 0 for a
real root, |Im p| <= ``osc`` |p|: :func:`sweep.flutter.pk.is_real`).  With ``estimate``
the iteration also stops where the error left after a step is estimated within those
tolerances: with d_n = |p_n - p_(n-1)| and rho = d_n / d_(n-1) < 1/2 (a contraction; the
k-consistency converges linearly, as a fixed-point iteration, Newton's step in p
quadratically), the error is at most about d_n rho / (1 - rho) (the a posteriori bound of a
contraction mapping, e.g. Ortega and Rheinboldt, Iterative Solution of Nonlinear Equations,
1970, 12.1), and the same in k: one step fewer where the last step only confirmed.  Q_R(k) and
Q_I(k) / k come from the piecewise cubics of :class:`sweep.flutter.batch._Interp`
(highest power first, k clamped to the table), for a matched-point stack blended over
the Mach numbers with the root's weights (:func:`sweep.flutter.pk.mach_weights`).

T(p) u = T'(p) x is solved by Gaussian elimination with partial pivoting (the pivot of
largest |Re| + |Im| in its column, as LAPACK's zgesv chooses it: Golub and Van Loan,
Matrix Computations, 4th ed., Alg. 3.4.1); an exact zero pivot (a singular T) ends the
root's iteration unconverged, as a NaN from LAPACK did.

The loops are compiled by numba (machine code, cached on disk after the first call of
a process): a 10 x 10 complex system and its spline evaluation are a few microseconds
of arithmetic, which numpy's per-call overhead on stacks of small arrays multiplied
several times over (BENCHMARKS.md, "Where a loading's flutter time goes").
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["newton_roots"]

#: floating-point freedoms given to LLVM: fused multiply-add, reciprocals, the sign of zero (not NaN or
#: infinity, which the iteration tests): the roots move by round-off (2e-16 relative on the example's stack),
#: the kernel runs about 10 % faster; error_model "numpy" drops Python's zero-division checks, where an
#: exact zero pivot is tested for before any division (bit for bit the same roots)
FASTMATH = {"contract", "arcp", "nsz"}


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _k_of(p: complex, V: float, c_ref: float, tiny: float, osc: float) -> float:
    """k = |Im p| c / (2V), 0 for a real root (|Im p| <= tiny or <= osc |p|: sweep.flutter.pk.is_real)."""
    w = abs(p.imag)
    if w <= tiny or w <= osc * abs(p):
        return 0.0
    return w * c_ref / (2.0 * V)


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _lu_solve(A: np.ndarray, b: np.ndarray, piv: np.ndarray) -> bool:
    """A x = b in place (A overwritten by its LU factors, b by x); False if a pivot is exactly 0."""
    n = A.shape[0]
    for j in range(n):
        best = j
        big = abs(A[j, j].real) + abs(A[j, j].imag)
        for i in range(j + 1, n):
            a = abs(A[i, j].real) + abs(A[i, j].imag)
            if a > big:
                big = a
                best = i
        piv[j] = best
        if big == 0.0:
            return False
        if best != j:
            for c in range(n):
                tmp = A[j, c]
                A[j, c] = A[best, c]
                A[best, c] = tmp
            tmp = b[j]
            b[j] = b[best]
            b[best] = tmp
        inv = 1.0 / A[j, j]
        for i in range(j + 1, n):
            f = A[i, j] * inv
            A[i, j] = f
            if f != 0:
                for c in range(j + 1, n):
                    A[i, c] -= f * A[j, c]
                b[i] -= f * b[j]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for c in range(i + 1, n):
            s -= A[i, c] * b[c]
        b[i] = s / A[i, i]
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _interval(knots: np.ndarray, k: float) -> tuple[int, float]:
    """The interval of k clamped to the knots, and the offset in it (as numpy's searchsorted, side right)."""
    m = knots.size
    kc = min(max(k, knots[0]), knots[m - 1])
    i = 0
    while i < m - 2 and knots[i + 1] <= kc:
        i += 1
    return i, kc - knots[i]


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _blend(coef: np.ndarray, b: int, i: int, w: np.ndarray, out: np.ndarray) -> None:
    """out (4, 2, n, n) = sum_j w_j coef[b, j, i]: the cubics of interval i at the root's Mach weights."""
    nm = coef.shape[1]
    n = coef.shape[5]
    for p in range(4):
        for s in range(2):
            for a in range(n):
                for c in range(n):
                    acc = 0.0
                    for j in range(nm):
                        acc += w[j] * coef[b, j, i, p, s, a, c]
                    out[p, s, a, c] = acc


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _assemble(cc, t, q, c4, p, Kd, x, T, u) -> None:
    """T(p; k) into ``T`` and T'(p) x into ``u``, Q_R and Q_I / k from the cubics ``cc`` at offset t
    (Horner's rule)."""
    n = x.size
    for a in range(n):
        s = 0.0 + 0.0j
        for c in range(n):
            qr = ((cc[0, 0, a, c] * t + cc[1, 0, a, c]) * t + cc[2, 0, a, c]) * t + cc[3, 0, a, c]
            qi = ((cc[0, 1, a, c] * t + cc[1, 1, a, c]) * t + cc[2, 1, a, c]) * t + cc[3, 1, a, c]
            T[a, c] = -q * qr - (c4 * p) * qi
            s += qi * x[c]
        T[a, a] += p * p + Kd[a]
        u[a] = 2.0 * p * x[a] - c4 * s


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _all_finite(u) -> bool:
    for a in range(u.size):
        if not (np.isfinite(u[a].real) and np.isfinite(u[a].imag)):
            return False
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def _newton_one(
    coef, knots, b, w, V, q, c4, Kd, tiny, osc, c_ref, tol, p_tol, max_iter, estimate, p0, x0, cc, T, x, u, piv
):
    """One root's iteration (module docstring).  Returns (p, k, ok, steps) and leaves x (scaled,
    v^H x = 1) in ``x``; ok is False when it did not converge or met a singular T."""
    n = x0.size
    nrm = 0.0 + 0.0j
    for a in range(n):
        nrm += np.conj(x0[a]) * x0[a]
    for a in range(n):
        x[a] = x0[a] / nrm
    p = p0
    k = _k_of(p, V, c_ref, tiny, osc)
    i_have = -1
    nan = complex(np.nan, np.nan)
    dp_last = -1.0
    dk_last = -1.0
    for it in range(max_iter):
        i, t = _interval(knots, k)
        if i != i_have:
            _blend(coef, b, i, w, cc)
            i_have = i
        _assemble(cc, t, q, c4, p, Kd, x, T, u)
        if not _lu_solve(T, u, piv):
            return nan, k, False, it + 1
        den = 0.0 + 0.0j
        num = 0.0 + 0.0j
        for a in range(n):
            v = np.conj(x0[a])
            den += v * u[a]
            num += v * x[a]
        if den == 0 or not _all_finite(u) or not (np.isfinite(den.real) and np.isfinite(den.imag)):
            x[:] = nan
            return nan, k, False, it + 1
        p_new = p - num / den
        for a in range(n):
            x[a] = u[a] / den
        k_new = _k_of(p_new, V, c_ref, tiny, osc)
        dp = abs(p_new - p)
        dk = abs(k_new - k)
        p_ok = dp <= p_tol * (abs(p_new) + tiny)
        k_ok = dk <= tol * max(k, 1e-3)
        if estimate and dp_last > 0.0 and not (p_ok and k_ok):
            # the error left after this step from the contraction of the last two (module docstring)
            rp = dp / dp_last
            if rp < 0.5:
                p_ok = p_ok or dp * rp / (1.0 - rp) <= p_tol * (abs(p_new) + tiny)
                if not k_ok and dk_last > 0.0:
                    rk = dk / dk_last
                    k_ok = rk < 0.5 and dk * rk / (1.0 - rk) <= tol * max(k_new, 1e-3)
        if p_ok and k_ok:
            return p_new, k_new, True, it + 1
        p = p_new
        k = k_new
        dp_last = dp
        dk_last = dk
    return p, k, False, max_iter


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)
def newton_roots(coef, knots, b, w, V, q, c4, Kd, tiny, osc, c_ref, tol, p_tol, max_iter, estimate, p0, x0):
    """Newton's method (module docstring) for N roots, each on its own.

    coef (B, n_mach, n_int, 4, 2, n, n) float: the cubics of Q_R and Q_I / k of every problem
    (n_mach = 1 for a fixed Mach number); knots (n_int + 1,) their breakpoints; per root:
    problem b (N,) int, Mach weights w (N, n_mach), speed V, q = rho V^2 / 2, c4 = rho c V / 4
    (N,) each, Kd (N, n) complex the diagonal of (1 + i g) K, tiny (N,) rad/s and osc: a root
    with |Im p| <= tiny or <= osc |p| is real, k = 0 (sweep.flutter.pk.is_real; c_ref = 0 holds
    every root at k = 0), start p0 (N,) complex and x0 (N, n) complex (also v); ``estimate``:
    stop also where the error left, estimated from the last two steps, is within the
    tolerances (module docstring).

    Returns p (N,) complex, x (N, n) complex (v^H x = 1; NaN after a singular T), k (N,),
    ok (N,) bool: converged, steps (N,) int: the Newton steps taken (linear solves)."""
    N = p0.size
    n = x0.shape[1]
    p_out = np.empty(N, dtype=np.complex128)
    x_out = np.empty((N, n), dtype=np.complex128)
    k_out = np.empty(N)
    ok = np.zeros(N, dtype=np.bool_)
    steps = np.zeros(N, dtype=np.int64)
    cc = np.empty((4, 2, n, n))
    T = np.empty((n, n), dtype=np.complex128)
    x = np.empty(n, dtype=np.complex128)
    u = np.empty(n, dtype=np.complex128)
    piv = np.empty(n, dtype=np.int64)
    for r in range(N):
        p, k, good, steps[r] = _newton_one(
            coef,
            knots,
            b[r],
            w[r],
            V[r],
            q[r],
            c4[r],
            Kd[r],
            tiny[r],
            osc,
            c_ref,
            tol,
            p_tol,
            max_iter,
            estimate,
            p0[r],
            x0[r],
            cc,
            T,
            x,
            u,
            piv,
        )
        p_out[r] = p
        k_out[r] = k
        ok[r] = good
        x_out[r] = x
    return p_out, x_out, k_out, ok, steps
