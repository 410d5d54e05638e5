"""Batched p-k flutter: the p-k problems of many loadings solved together (the fast path).

The equations, the interpolation of Q in k, the damping, the root tracking rules
and the crossings are those of :func:`sweep.flutter.pk.solve_pk` (NASTRAN's PK
method; see that module), for mass-normalised modes (M = I, B = 0,
K = diag(omega^2)):

    T(p; k, V) q = [ p^2 I - (rho c V / 4) (Q_I(k) / k) p + (1 + i g) K - (rho V^2 / 2) Q_R(k) ] q = 0,
    k = |Im p| c / (2V)   (0 for a real root),

each root iterated until the k of its own frequency equals the k at which Q is
interpolated.  What differs is how each iteration is solved.  The per-loading
loop (:func:`sweep.flutter.pk.solve_pk`) computes every eigenvalue of the
2n x 2n companion matrix at every iteration of every root (about 700
eigensolutions per loading for 10 modes and 21 speeds); here every root of
every loading of a batch is advanced together, as a stack, by Newton's method
for the nonlinear eigenproblem (Ruhe, SIAM J. Numer. Anal. 10(4), 1973, Sec. 3:
"nonlinear inverse iteration"), one n x n complex linear solve per root and
iteration:

    u = T(p)^-1 T'(p) x,   p <- p - (v^H x) / (v^H u),   x <- u / (v^H u),
    T'(p) = 2p I - (rho c V / 4) Q_I(k) / k,   k <- k(p) after each step,

with v the root's eigenvector at the previous speed.  Its fixed point is the
p-k fixed point; it converges quadratically in p at a fixed k, and the
k-consistency converges as fast as the p-k substitution itself.

Full eigensolutions remain where Newton cannot be trusted, each done exactly
as the per-loading loop does it (eigenvalues of the companion matrix at the
root's k, the root chosen by eigenvector MAC, ties within 0.02 by the nearest
eigenvalue, iterated to k-consistency): at the lowest speed (the roots start at
the in-vacuo modes), and for a root whose Newton iteration did not converge,
that left its eigenvector (MAC below :data:`MIN_STEP_MAC` against the previous
speed's), or that landed on the same eigenvalue as another root of its loading
(then every root of that loading at that speed, assigned by MAC as the loop
does).  A neutral root (p = 0 with T(0) x = 0 exactly: a rigid-body
displacement the air does not resist, fore-aft or lateral translation, plunge,
roll) stays at p = 0 while its vector remains a null vector of T(0).  The
rigid-body modes (in-vacuo frequency 0, the multiple root p = 0, whose in-vacuo
vectors are any basis of their subspace) start at the lowest speed on the roots
the loop starts them on, by the loop's rule (:func:`sweep.flutter.pk._rigid_start`:
the neutral roots, the oscillatory rigid roots, else the most unstable real one, a
divergence), not from their in-vacuo vectors: a real pitch root's eigenvector is
mostly plunge, its MAC with the in-vacuo pitch mode can be below 1e-3, and the MAC
choice then fell on p = 0.  The loop takes its candidates from all the eigenvalues
of the companion matrix at k = 0; here the rigid family of every problem of the
stack comes at once from the r x r quadratic problem of the rigid coordinates with
the elastic ones condensed out to second order in p, each root polished by Newton's
method on the whole T(p) (:func:`_rigid_starts`), and only a problem where one of
the rule's decisions is too close to call is left to the loop's own function.

Crossings follow :func:`sweep.flutter.pk._crossings` (a zero crossing of g from
below between two speeds; hard, hump or initial) and are refined between the
bracketing speeds by the Illinois variant of regula falsi (Dowell and Jarratt,
BIT 11, 1971), all crossings of the batch together, to the same tolerance as
the loop's Brent iteration; the root is followed from the lower bracketing
speed as the loop follows it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import permutations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.linalg.lapack import zggev
from scipy.optimize import linear_sum_assignment

from sweep.errors import ModelError
from sweep.flutter.newton import newton_roots
from sweep.flutter.pk import (
    _PK,
    DUPLICATE_P,
    HELD_SHARE,
    NEUTRAL_G,
    NULL_RTOL,
    OSCILLATORY,
    RIGID_W,
    Crossing,
    FlutterCurves,
    _rigid_start,
    is_real,
    mach_weights,
    upward_crossings,
)

__all__ = ["BatchCurves", "MIN_STEP_MAC", "compile_kernels", "solve_pk_batch"]

#: a Newton step whose eigenvector has a MAC below this with the previous speed's is redone by eigensolution
MIN_STEP_MAC = 0.8
#: Newton iterations per root and speed before the eigensolution takes over
NEWTON_ITER = 25
#: relative change of p at which a Newton iteration counts as converged (with the k tolerance): the
#: loop's tolerance in k, 1e-7 (sweep.flutter.pk.solve_pk), applied to p too; against 1e-8, 11 % fewer
#: steps on the example's stack, its roots moved by at most 4e-9 relative, g by 5e-9, flutter speeds by 5e-10
P_TOL = 1e-7
#: problems solved together at most: with the Newton steps compiled, the per-speed numpy work is
#: shared by more problems in a larger chunk (measured 17 % faster than 64 at once on the example's
#: stack of 256); the working arrays of 256 problems (10 modes, 21 speeds) are about 25 MB, a
#: matched stack's spline coefficients of four Mach numbers 60 MB
CHUNK = 256


@dataclass(frozen=True)
class BatchCurves:
    """V-g-f curves of every root of a stack of B flutter problems.

    Attributes
    ----------
    speeds : (n_V,) true airspeed, m/s; density : (B,) kg/m^3
    damping, frequency_hz, k : (B, n_V, n) as in :class:`sweep.flutter.pk.FlutterCurves`
    eigenvalues : (B, n_V, n) complex p, 1/s
    converged : (B, n_V, n) bool, the iteration met its tolerance
    crossings : per problem, its crossings, lowest speed first
    eigensolutions : how many companion-matrix eigensolutions were needed (the
        rest of the work is Newton steps)
    vectors : (B, n_V, n, n) complex eigenvector of each root (columns), unit norm, or None
    newton_steps : how many Newton steps (complex n x n linear solves) were taken, in all
    """

    speeds: np.ndarray
    density: np.ndarray
    damping: np.ndarray
    frequency_hz: np.ndarray
    k: np.ndarray
    eigenvalues: np.ndarray
    converged: np.ndarray
    crossings: tuple
    eigensolutions: int = 0
    vectors: np.ndarray | None = None
    newton_steps: int = 0

    @property
    def size(self) -> int:
        return int(self.damping.shape[0])

    def curves(self, b: int, labels: tuple = ()) -> FlutterCurves:
        """Problem ``b`` as a :class:`~sweep.flutter.pk.FlutterCurves` (without kept eigenvectors: empty)."""
        n = self.damping.shape[2]
        vec = self.vectors[b] if self.vectors is not None else np.zeros((self.speeds.size, n, 0), dtype=complex)
        return FlutterCurves(
            speeds=self.speeds,
            density=float(self.density[b]),
            damping=self.damping[b],
            frequency_hz=self.frequency_hz[b],
            k=self.k[b],
            eigenvalues=self.eigenvalues[b],
            vectors=vec,
            converged=self.converged[b],
            crossings=self.crossings[b],
            labels=tuple(labels) if labels else tuple(str(r + 1) for r in range(n)),
        )


def _cubic_map(x: np.ndarray) -> np.ndarray:
    """(n_x - 1, 4, n_x): the piecewise-cubic coefficients (highest power first, scipy PPoly
    order) of the spline through data y at the knots x as linear maps of y, c[i, p] = M[i, p] @ y:
    the not-a-knot cubic (scipy CubicSpline) through three or more knots, the straight line
    through two.  A spline is linear in its data: the map is the spline of the identity."""
    m = x.size
    if m >= 3:
        return np.ascontiguousarray(np.asarray(CubicSpline(x, np.eye(m), axis=0).c).transpose(1, 0, 2))
    M = np.zeros((1, 4, 2))
    M[0, 2] = [-1.0 / (x[1] - x[0]), 1.0 / (x[1] - x[0])]
    M[0, 3, 0] = 1.0
    return M


@lru_cache(maxsize=32)
def _spline_maps(ks: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The maps (n_k - 1, 4, n_k) from Q_R and from Q_I at the tabulated k to the cubics of
    Q_R(k) and of Q_I(k) / k on the intervals of k (:class:`_Interp`): Q_I / k through the
    k > 0, and for ks[0] = 0 constant on [0, ks[1]] at its value there."""
    x = np.asarray(ks, dtype=float)
    Mr = _cubic_map(x)
    pos = np.nonzero(x > 0)[0]
    Mi = np.zeros_like(Mr)
    Mi[x.size - pos.size :, :, pos] = _cubic_map(x[pos]) / x[pos]
    if pos.size < x.size:  # ks[0] = 0
        Mi[0, 3, 1] = 1.0 / x[1]
    Mr.setflags(write=False)
    Mi.setflags(write=False)
    return Mr, Mi


class _Interp:
    """Q_R(k) and Q_I(k)/k of every problem by the splines of :class:`sweep.flutter.pk._Interp`
    (cubic, not-a-knot, through the tabulated k; linear through two), k clamped to the table
    (Q_I / k to its positive part).  Both are held on the breakpoints of Q_R, so that one
    gather serves both: below the first positive k, Q_I / k is its value there.

    A matched-point stack (``machs`` given, Q of shape (B, n_mach, n_k, n, n), ``a`` (B,)
    the speed of sound of each problem) holds the coefficients of every Mach number; a
    root at speed V gets sum_j w_j(V / a) c_j (:func:`sweep.flutter.pk.mach_weights`: the
    splines in k are linear in their data, so this is the spline of the Mach-interpolated Q)."""

    def __init__(self, ks: np.ndarray, Q: np.ndarray, machs: np.ndarray | None = None, a: np.ndarray | None = None):
        self.machs = machs
        self.a = a
        self.x = ks
        lead = Q.shape[:-3]  # (B,) or (B, n_mach)
        n, nk = Q.shape[-1], ks.size
        Mr, Mi = _spline_maps(tuple(float(k) for k in ks))  # (n_k - 1, 4, n_k) each
        Y = Q.reshape((-1, nk, n * n))
        c = np.empty((Y.shape[0], nk - 1, 4, 2, n * n))
        c[:, :, :, 0] = np.matmul(Mr.reshape(-1, nk), np.ascontiguousarray(Y.real)).reshape(-1, nk - 1, 4, n * n)
        c[:, :, :, 1] = np.matmul(Mi.reshape(-1, nk), np.ascontiguousarray(Y.imag)).reshape(-1, nk - 1, 4, n * n)
        # (B, [n_mach,] n_k - 1, 4, 2, n, n): per problem and interval, contiguous for the gather
        self.c = c.reshape(lead + (nk - 1, 4, 2, n, n))
        # (B, n_mach, n_k - 1, 4, 2, n, n), n_mach = 1 for a fixed Mach number, as the Newton kernel takes it
        self.coef = self.c if machs is not None else self.c[:, None]

    def interval(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The interval of each k (clamped to the table) and the offset in it."""
        x = self.x
        kc = np.clip(k, x[0], x[-1])
        i = np.clip(np.searchsorted(x, kc, side="right") - 1, 0, x.size - 2)
        return i, kc - x[i]

    @staticmethod
    def values(cc: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(N, 2, n, n) Q_R and Q_I / k from one interval's coefficients (N, 4, 2, n, n) each."""
        powers = np.stack([t**3, t**2, t, np.ones_like(t)], axis=1)
        return np.einsum("nj,njsab->nsab", powers, cc)

    def weights(self, b: np.ndarray, V: np.ndarray) -> np.ndarray:
        """(N, n_mach) the Mach weights of problems b at speeds V (ones for a fixed Mach number)."""
        if self.machs is None:
            return np.ones((b.size, 1))
        assert self.a is not None
        return np.ascontiguousarray(mach_weights(self.machs, V / self.a[b]))

    def gather(self, b: np.ndarray, i: np.ndarray, V: np.ndarray) -> np.ndarray:
        """The coefficients (N, 4, 2, n, n) of interval i of problems b at speeds V."""
        if self.machs is None:
            return self.c[b, i]
        assert self.a is not None
        w = mach_weights(self.machs, V / self.a[b])  # (N, n_mach)
        return np.einsum("nj,nj...->n...", w, self.c[b, :, i])

    def __call__(self, b: np.ndarray, k: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i, t = self.interval(k)
        v = self.values(self.gather(b, i, V), t)
        return v[:, 0], v[:, 1]


class _Solver:
    """The stack's p-k matrices and the two ways of solving them (Newton steps, eigensolutions)."""

    def __init__(
        self,
        omega: np.ndarray,
        ks: np.ndarray,
        Q: np.ndarray,
        c_ref: float,
        g: float,
        rho: np.ndarray,
        machs: np.ndarray | None = None,
        a: np.ndarray | None = None,
    ):
        self.B, self.n = omega.shape
        self.interp = _Interp(ks, Q, machs, a)
        self.K = (1.0 + 1j * g) * (omega**2)  # (B, n), the diagonal of (1 + i g) K
        self.rho = rho
        self.c = float(c_ref)
        scale = np.sqrt(np.maximum((omega**2).max(axis=1), 1.0))
        self.w_tiny = 1e-9 * scale  # rad/s, per problem: below this a root is real (as in sweep.flutter.pk)
        self.eye = np.eye(self.n)
        self.eigensolutions = 0
        self.newton_steps = 0

    def real(self, b: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Whether the roots p of problems b are real (sweep.flutter.pk.is_real: frequency 0, k = 0)."""
        return is_real(p, self.w_tiny[b])

    def k_of(self, b: np.ndarray, p: np.ndarray, V: np.ndarray) -> np.ndarray:
        return np.where(self.real(b, p), 0.0, np.abs(p.imag) * self.c / (2.0 * V))

    def damping(self, b: np.ndarray, p: np.ndarray, V: np.ndarray) -> np.ndarray:
        w = np.abs(p.imag)
        real = self.real(b, p)
        return np.where(real, p.real * self.c / V, 2.0 * p.real / np.where(real, 1.0, w))

    def matrices(self, b: np.ndarray, V: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """K_eff = (1 + i g) K - q_dyn Q_R(k) and B_eff = -(rho c V / 4) Q_I(k) / k, (N, n, n) each."""
        QR, QIk = self.interp(b, k, V)
        rho = self.rho[b]
        Keff = -(0.5 * rho * V * V)[:, None, None] * QR + self.K[b][:, :, None] * self.eye
        Beff = -(rho * self.c * V / 4.0)[:, None, None] * QIk
        return Keff, Beff

    def keff0(self, b: np.ndarray, V: np.ndarray) -> np.ndarray:
        """K_eff at k = 0, (1 + i g) K - q_dyn Q_R(0), (N, n, n): Q_R(0) is the value at the first
        knot of the first interval (k clamped to the table), the last of its cubic's coefficients."""
        w = self.interp.weights(b, V)  # (N, n_mach)
        QR0 = np.einsum("nj,njab->nab", w, self.interp.coef[b, :, 0, 3, 0])
        rho = self.rho[b]
        Keff = (-(0.5 * rho * V * V)[:, None, None] * QR0).astype(complex)
        Keff[:, np.arange(self.n), np.arange(self.n)] += self.K[b]
        return Keff

    def eig(self, b: np.ndarray, V: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eigenvalues (N, 2n), unit eigenvectors' displacement parts (N, n, 2n) of the
        companion matrices, and which roots are kept (Im p >= -w_tiny, or real), as sweep.flutter.pk does."""
        Keff, Beff = self.matrices(b, V, k)
        n = self.n
        A = np.zeros((b.size, 2 * n, 2 * n), dtype=complex)
        A[:, :n, n:] = self.eye
        A[:, n:, :n] = -Keff
        A[:, n:, n:] = -Beff
        p, X = np.linalg.eig(A)
        self.eigensolutions += b.size
        X = X[:, :n, :]
        X = X / np.maximum(np.linalg.norm(X, axis=1, keepdims=True), 1e-300)
        return p, X, (p.imag >= -self.w_tiny[b][:, None]) | is_real(p, self.w_tiny[b][:, None])

    def eig_track(self, b, V, k0, ref, p_prev, tol, max_iter, held=None):
        """The per-loading loop's step (sweep.flutter.pk._track) for every (b, root) given:
        eigensolution at k, the root chosen by MAC with ``ref`` (within 0.02 of the best,
        the nearest to ``p_prev``; not one of the held neutral roots, ``held``: :func:`_pick`),
        k updated, until k is consistent.  After the first
        eigensolution the chosen root is polished by Newton's method (k-consistency
        included); where that fails or leaves the chosen eigenvector, the eigensolutions go on."""
        N = b.size
        p_out = np.zeros(N, dtype=complex)
        x_out = np.zeros((N, self.n), dtype=complex)
        k_out = np.zeros(N)
        ok = np.zeros(N, dtype=bool)
        k = np.asarray(k0, dtype=float).copy()
        live = np.arange(N)
        for it in range(max_iter):
            if live.size == 0:
                break
            bb, VV = b[live], V[live]
            p, X, keep = self.eig(bb, VV, k[live])
            j = _pick(p, X, keep, ref[live], p_prev[live], None if held is None else held[live])
            rows = np.arange(live.size)
            pj, xj = p[rows, j], X[rows, :, j]
            k_new = self.k_of(bb, pj, VV)
            done = np.abs(k_new - k[live]) <= tol * np.maximum(k[live], 1e-3)
            p_out[live], x_out[live], k_out[live], ok[live] = pj, xj, k_new, done
            k[live] = k_new
            if it == 0 and not done.all():
                pol = np.nonzero(~done & (np.abs(pj) > self.w_tiny[bb]))[0]  # p = 0: no Newton (T(0) may be singular)
                if pol.size:
                    pn, xn, kn, okn = self.newton(bb[pol], VV[pol], pj[pol], xj[pol], tol)
                    mac = np.abs(np.sum(np.conj(xj[pol]) * xn, axis=1)) ** 2
                    take = okn & (mac >= MIN_STEP_MAC)
                    at = live[pol[take]]
                    p_out[at], x_out[at], k_out[at], ok[at] = pn[take], xn[take], kn[take], True
                    done[pol[take]] = True
            live = live[~done]
        if live.size:  # the substitution did not settle (it can oscillate): Newton from its last iterate
            pn, xn, kn, okn = self.newton(b[live], V[live], p_out[live], x_out[live], tol)
            mac = np.abs(np.sum(np.conj(x_out[live]) * xn, axis=1)) ** 2
            take = okn & (mac >= MIN_STEP_MAC)
            at = live[take]
            p_out[at], x_out[at], k_out[at], ok[at] = pn[take], xn[take], kn[take], True
        return p_out, x_out, k_out, ok

    def newton(self, b, V, p0, x0, tol, estimate=False):
        """Newton's method for T(p; k(p)) x = 0 from (p0, x0), v = x0 (module docstring;
        the iteration of each root compiled: :func:`sweep.flutter.newton.newton_roots`; with
        ``estimate`` stopped where the error estimated from the last two steps is within the
        tolerances, the speed steps' roots).  Returns p, x (unit), k, and whether it converged."""
        if b.size == 0:
            return np.zeros(0, complex), np.zeros((0, self.n), complex), np.zeros(0), np.zeros(0, bool)
        rho = self.rho[b]
        V = np.asarray(V, dtype=float)
        x0 = np.ascontiguousarray(x0, dtype=complex)
        p, x, k, ok, steps = newton_roots(
            self.interp.coef,
            self.interp.x,
            np.ascontiguousarray(b, dtype=np.int64),
            self.interp.weights(b, V),
            V,
            0.5 * rho * V * V,
            rho * self.c * V / 4.0,
            np.ascontiguousarray(self.K[b]),
            np.ascontiguousarray(self.w_tiny[b]),
            OSCILLATORY,
            self.c,
            float(tol),
            P_TOL,
            NEWTON_ITER,
            bool(estimate),
            np.ascontiguousarray(p0, dtype=complex),
            x0,
        )
        self.newton_steps += int(steps.sum())
        # an oscillatory root in the lower half-plane is not a p-k root (sweep.flutter.pk keeps Im p >= -w_tiny
        # or real only): with g = 0 it is the conjugate of one, which Newton can reach from a complex start
        upper = (p.imag >= -self.w_tiny[b]) | self.real(b, p)
        good = ok & np.isfinite(p) & np.all(np.isfinite(x), axis=1) & upper
        x = np.where(good[:, None], x, x0)
        x = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)
        return p, x, k, good


def _mac_rows(ref: np.ndarray, X: np.ndarray) -> np.ndarray:
    """MAC of ref (N, n) with every column of X (N, n, c): (N, c)."""
    num = np.abs(np.einsum("ni,nic->nc", np.conj(ref), X)) ** 2
    den = np.real(np.sum(np.conj(ref) * ref, axis=1))[:, None] * np.real(np.einsum("nic,nic->nc", np.conj(X), X))
    return num / (den + 1e-300)


def _pick(p, X, keep, ref, p_prev, held=None) -> np.ndarray:
    """sweep.flutter.pk._pick for a stack: the kept root of best MAC, among MACs within
    0.02 of the best the eigenvalue nearest p_prev.  ``held`` (N, n, h), an orthonormal basis
    of each row's held neutral roots' vectors (zero columns: none): a kept root whose vector
    lies in it (share above 1 - HELD_SHARE) is one of those roots and is not taken, unless
    every kept root is."""
    mac = np.where(keep, _mac_rows(ref, X), -1.0)
    if held is not None:
        share = np.sum(np.abs(np.einsum("nih,nic->nhc", np.conj(held), X)) ** 2, axis=1)
        share /= np.real(np.einsum("nic,nic->nc", np.conj(X), X)) + 1e-300
        taken = keep & (share >= 1.0 - HELD_SHARE)
        some = ~(taken | ~keep).all(axis=1, keepdims=True)
        mac = np.where(taken & some, -1.0, mac)
    good = mac >= mac.max(axis=1, keepdims=True) - 0.02
    dist = np.where(good, np.abs(p - p_prev[:, None]), np.inf)
    return np.argmin(dist, axis=1)


def _predict(P: np.ndarray, V: np.ndarray, i: int, p_prev: np.ndarray) -> np.ndarray:
    """Each root's p at speed V[i] extrapolated through the last (up to three) speeds
    (Lagrange polynomial in V); the starting point of its Newton iteration."""
    j = list(range(max(0, i - 3), i))
    if len(j) < 2:
        return p_prev
    out = np.zeros_like(p_prev)
    for a in j:
        w = np.prod([(V[i] - V[c]) / (V[a] - V[c]) for c in j if c != a])
        out += w * P[:, a].reshape(-1)
    return out


def _held_bases(X: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """(B, n, n) an orthonormal basis of each problem's held roots' vectors (the columns of X
    (B, n, n) where ``hold`` (B, n)), zero columns beyond their number (sweep.flutter.pk._held_basis)."""
    U, sv_, _ = np.linalg.svd(np.where(hold[:, None, :], X, 0.0))
    return U * (sv_ > 1e-8)[:, None, :]  # unit vectors: their span has singular values 1, the rest 0


def _advance(sv: _Solver, bi, Vs, p_prev, p_guess, x_prev, k0, tol, max_iter, was_held):
    """Every root (bi, ...) from its state at the previous speed (p_prev, unit x_prev) to the
    speeds Vs (the stack's B problems, n roots each, problem-major): a neutral root (held at
    p = 0 at the previous speed, ``was_held``; at the lowest speed, started there by the rigid
    start) stays while its vector is a null vector of K_eff(0) (sweep.flutter.pk._PK.neutral,
    as the loop holds only the roots it held before); the others by
    Newton from ``p_guess``; where Newton fails or leaves the eigenvector, the eigensolution
    step from (x_prev, p_prev, k0), which does not take a held root's eigenvalue (the loop's
    _speed_step).  Returns p, x, k, converged, and which roots were held at p = 0 (a root that
    Newton took to p = 0 is not one of them: it met a neutral root, which the clash check catches)."""
    N = bi.size
    p = np.zeros(N, dtype=complex)
    x = np.zeros_like(x_prev)
    k = np.zeros(N)
    ok = np.zeros(N, dtype=bool)
    zero = was_held
    held = np.zeros(N, dtype=bool)
    redo = np.zeros(0, dtype=np.int64)
    if zero.any():  # p = 0 stays a root while T(0) x = K_eff(0) x = 0
        iz = np.nonzero(zero)[0]
        Keff = sv.keff0(bi[iz], Vs[iz])
        res = np.linalg.norm(np.einsum("nij,nj->ni", Keff, x_prev[iz]), axis=1)
        still = res <= NULL_RTOL * np.maximum(np.abs(Keff).max(axis=(1, 2)), 1.0)
        hold = iz[still]
        p[hold], x[hold], k[hold], ok[hold] = 0.0, x_prev[hold], 0.0, True
        held[hold] = True
        redo = iz[~still]
    newt = np.nonzero(~zero)[0]
    if newt.size:
        pn, xn, kn, okn = sv.newton(bi[newt], Vs[newt], p_guess[newt], x_prev[newt], tol, estimate=True)
        p[newt], x[newt], k[newt], ok[newt] = pn, xn, kn, okn
        mac = np.abs(np.sum(np.conj(x_prev[newt]) * xn, axis=1)) ** 2  # both unit
        redo = np.concatenate([redo, newt[~okn | (mac < MIN_STEP_MAC)]])
    if redo.size:
        hb = None
        if held.any():
            n = sv.n
            hb = _held_bases(x.reshape(-1, n, n).transpose(0, 2, 1), held.reshape(-1, n))[redo // n]
        pr, xr, kr, okr = sv.eig_track(bi[redo], Vs[redo], k0[redo], x_prev[redo], p_prev[redo], tol, max_iter, hb)
        p[redo], x[redo], k[redo], ok[redo] = pr, xr, kr, okr
    return p, x, k, ok, held


def _speed_eig(sv: _Solver, b_rows: np.ndarray, V: float, refs, p_prev, k0, tol, max_iter, hold):
    """Every root of the problems ``b_rows`` at speed V by eigensolutions (sweep.flutter.pk._speed_step):
    the held neutral roots (``hold`` (nb, n), at p = 0 with their vectors ``refs`` still null vectors)
    stay, each other root tracked on its own (not onto a held root's eigenvalue), then roots of one
    problem that share an eigenvalue assigned by MAC."""
    n = sv.n
    nb = b_rows.size
    b = np.repeat(b_rows, n)
    Vs = np.full(b.size, V)
    free = np.nonzero(~hold.reshape(-1))[0]
    hb = np.repeat(_held_bases(refs, hold), n, axis=0)[free] if hold.any() else None
    pf = np.zeros(b.size, dtype=complex)
    xf = refs.transpose(0, 2, 1).reshape(-1, n).copy()  # the held roots keep their vectors
    kf = np.zeros(b.size)
    okf = np.ones(b.size, dtype=bool)
    pf[free], xf[free], kf[free], okf[free] = sv.eig_track(
        b[free], Vs[free], k0.reshape(-1)[free], xf[free], p_prev.reshape(-1)[free], tol, max_iter, hb
    )
    p, k, ok = pf.reshape(nb, n), kf.reshape(nb, n), okf.reshape(nb, n)
    x = xf.reshape(nb, n, n).transpose(0, 2, 1)  # (nb, dof, root)
    scale = np.abs(p).max(axis=1) + 1.0
    for ib in range(nb):
        for r in range(n):
            if hold[ib, r]:
                continue
            dup = np.nonzero((np.abs(p[ib] - p[ib, r]) <= DUPLICATE_P * scale[ib]) & ~hold[ib])[0]
            if dup.size < 2:
                continue
            bb = np.array([b_rows[ib]])
            k_eig = float(k[ib, r])  # the eigenvalues are those at this k (sweep.flutter.pk._speed_step)
            pe, Xe, keep = sv.eig(bb, np.array([V]), np.array([k_eig]))
            pe, Xe = pe[:, keep[0]], Xe[:, :, keep[0]]  # the kept roots only, as sweep.flutter.pk's eig returns them
            cost = -np.stack([_mac_rows(refs[ib][:, s][None], Xe)[0] for s in dup])
            rows, cols = linear_sum_assignment(cost)
            for i_, j_ in zip(rows, cols):
                s = dup[i_]
                p[ib, s], x[ib, :, s] = pe[0, j_], Xe[0, :, j_]
                k[ib, s] = sv.k_of(bb, pe[0, j_ : j_ + 1], np.array([V]))[0]
                ok[ib, s] = abs(k[ib, s] - k_eig) <= tol * max(k_eig, 1e-3)
            # each reassigned root made k-consistent by Newton from its eigenvalue (kept if it stays there)
            ds = dup[np.isin(dup, dup[rows])]
            pn, xn, kn, okn = sv.newton(np.full(ds.size, b_rows[ib]), np.full(ds.size, V), p[ib, ds], x[ib, :, ds], tol)
            mac = np.abs(np.sum(np.conj(x[ib, :, ds]) * xn, axis=1)) ** 2
            for j, s_ in enumerate(ds):
                others = np.delete(p[ib], s_)
                lands = np.abs(others - pn[j]).min() <= DUPLICATE_P * scale[ib] if others.size else False
                if okn[j] and mac[j] >= MIN_STEP_MAC and not lands:
                    p[ib, s_], x[ib, :, s_], k[ib, s_], ok[ib, s_] = pn[j], xn[j], kn[j], True
    return p, x, k, ok


def solve_pk_batch(
    omega,
    ks,
    Q,
    c_ref: float,
    density,
    speeds,
    structural_damping: float = 0.0,
    *,
    tol: float = 1e-7,
    max_iter: int = 60,
    refine: bool = True,
    machs=None,
    speed_of_sound=None,
) -> BatchCurves:
    """p-k flutter of B problems at once: the V-g-f curves of every root over ``speeds``
    (m/s, ascending) and each problem's crossings (module docstring).

    ``omega`` (B, n) rad/s: the natural frequencies of mass-normalised modes, ascending
    (exact zeros for rigid-body modes), M = I, B = 0, K = diag(omega^2); ``Q`` (B, n_k, n, n)
    complex: each problem's GAF at the reduced frequencies ``ks`` (n_k,), aerodynamic force
    q_dyn Q q; ``c_ref`` m; ``density`` kg/m^3, one value or (B,); ``structural_damping`` g,
    applied as (1 + i g) K.  ``tol`` and ``max_iter`` as in :func:`sweep.flutter.pk.solve_pk`.

    Matched point: with ``machs`` (ascending Mach numbers) ``Q`` is (B, n_mach, n_k, n, n)
    and at every speed V each problem's Q is interpolated in Mach at M = V / a
    (``speed_of_sound`` a, m/s, one value or (B,); :func:`sweep.flutter.pk.mach_weights`),
    so that a crossing's Mach number is its own speed over a: the p-k problems of
    :class:`sweep.flutter.pk.FlutterProblem` with ``machs``.
    """
    omega = np.atleast_2d(np.asarray(omega, dtype=float))
    Q = np.asarray(Q)
    ks = np.asarray(ks, dtype=float)
    V = np.asarray(speeds, dtype=float)
    B, n = omega.shape
    if V.ndim != 1 or V.size < 2 or np.any(V <= 0) or np.any(np.diff(V) <= 0) or not np.all(np.isfinite(V)):
        raise ModelError(f"flutter: speeds must be positive and ascending, at least 2, got {V.tolist()[:6]}")
    if ks.ndim != 1 or ks.size < 2 or np.any(np.diff(ks) <= 0) or ks[0] < 0 or ks[ks > 0].size < 2:
        raise ModelError(f"flutter: reduced frequencies must be >= 0, ascending, with two above 0: {ks.tolist()}")
    mach_arr = None if machs is None else np.asarray(machs, dtype=float)
    lead: tuple = () if mach_arr is None else (mach_arr.size,)
    if Q.shape != (B,) + lead + (ks.size, n, n) or not np.all(np.isfinite(Q)) or not np.all(np.isfinite(omega)):
        raise ModelError(f"flutter: Q must be finite, shape {(B,) + lead + (ks.size, n, n)}, got {Q.shape}")
    a_arr = None
    if mach_arr is not None:
        if mach_arr.ndim != 1 or np.any(np.diff(mach_arr) <= 0):
            raise ModelError(f"flutter: Mach numbers must be ascending, got {mach_arr.tolist()}")
        a_arr = np.broadcast_to(np.asarray(speed_of_sound, dtype=float), (B,)).copy()
        if not np.all(np.isfinite(a_arr) & (a_arr > 0)):
            raise ModelError("flutter: a matched-point stack needs positive speeds of sound")
    rho = np.broadcast_to(np.asarray(density, dtype=float), (B,)).copy()
    if not np.all(np.isfinite(rho) & (rho > 0)):
        raise ModelError("flutter: densities must be positive")
    if B > CHUNK:  # the problems are independent: solved in chunks, the results joined
        parts = [
            solve_pk_batch(
                omega[a : a + CHUNK],
                ks,
                Q[a : a + CHUNK],
                c_ref,
                rho[a : a + CHUNK],
                V,
                structural_damping,
                tol=tol,
                max_iter=max_iter,
                refine=refine,
                machs=mach_arr,
                speed_of_sound=None if a_arr is None else a_arr[a : a + CHUNK],
            )
            for a in range(0, B, CHUNK)
        ]
        return BatchCurves(
            speeds=V,
            density=rho,
            damping=np.concatenate([c.damping for c in parts]),
            frequency_hz=np.concatenate([c.frequency_hz for c in parts]),
            k=np.concatenate([c.k for c in parts]),
            eigenvalues=np.concatenate([c.eigenvalues for c in parts]),
            converged=np.concatenate([c.converged for c in parts]),
            crossings=tuple(x for c in parts for x in c.crossings),
            eigensolutions=sum(c.eigensolutions for c in parts),
            vectors=np.concatenate([c.vectors for c in parts]) if all(c.vectors is not None for c in parts) else None,
            newton_steps=sum(c.newton_steps for c in parts),
        )
    nv = V.size
    P = np.zeros((B, nv, n), dtype=complex)
    XV = np.zeros((B, nv, n, n), dtype=complex)  # (problem, speed, dof, root)
    KK = np.zeros((B, nv, n))
    OK = np.zeros((B, nv, n), dtype=bool)
    if B == 0:
        return BatchCurves(V, rho, np.zeros((0, nv, n)), np.zeros((0, nv, n)), KK, P, OK, ())
    sv = _Solver(omega, ks, Q, c_ref, structural_damping, rho, mach_arr, a_arr)
    bi = np.repeat(np.arange(B), n)
    # before the lowest speed: the in-vacuo modes (unit vectors, i omega), as sweep.flutter.pk starts,
    # the rigid-body modes on the loop's rigid roots at the lowest speed (:func:`_rigid_starts`)
    p_prev = (1j * omega).reshape(-1)
    x_prev = np.broadcast_to(np.eye(n, dtype=complex), (B, n, n)).reshape(-1, n).copy()
    k_prev = (omega * c_ref / (2.0 * V[0])).reshape(-1)
    _rigid_starts(sv, omega, float(V[0]), tol, (p_prev, x_prev, k_prev))
    hold = p_prev == 0  # the neutral rigid roots the start put at p = 0 exactly (the loop's held)
    for i in range(nv):
        # a real root starts from where it was: real roots jump between branches (a divergence that turns
        # back, two real roots that meet and part), so an extrapolation can reach another real root whose
        # vector is as much alike (the rigid ones are mostly plunge), where the loop's choice is the nearest
        p_guess = np.where(sv.real(bi, p_prev), p_prev, _predict(P, V, i, p_prev))
        Vs = np.full(bi.size, V[i])
        p, x, k, ok, hold = _advance(sv, bi, Vs, p_prev, p_guess, x_prev, k_prev, tol, max_iter, hold)
        p2, x2, k2, ok2 = p.reshape(B, n), x.reshape(B, n, n).transpose(0, 2, 1), k.reshape(B, n), ok.reshape(B, n)
        # that problem's speed by eigensolutions (sweep.flutter.pk's step, every root) where Newton may have
        # left the loop's choice: two roots on one eigenvalue (an iteration jumped), or a root whose
        # previous eigenvector resembles another root's new one more (by over 0.02 in MAC) than its own
        held = hold.reshape(B, n)
        scale = np.abs(p2).max(axis=1) + 1.0
        diff = np.abs(p2[:, :, None] - p2[:, None, :]) <= DUPLICATE_P * scale[:, None, None]
        diff &= ~(held[:, :, None] & held[:, None, :])
        diff[:, np.arange(n), np.arange(n)] = False
        xp = x_prev.reshape(B, n, n)  # (problem, root, dof), unit
        mac = np.abs(np.einsum("brd,bds->brs", np.conj(xp), x2)) ** 2
        own = mac[:, np.arange(n), np.arange(n)]
        other = mac > own[:, :, None] + 0.02
        other &= ~held[:, None, :] & ~held[:, :, None]
        clash = np.nonzero(diff.any(axis=(1, 2)) | other.any(axis=(1, 2)))[0]
        if clash.size:
            refs = x_prev.reshape(B, n, n)[clash].transpose(0, 2, 1)
            pc, xc, kc, okc = _speed_eig(
                sv,
                clash,
                V[i],
                refs,
                p_prev.reshape(B, n)[clash],
                k_prev.reshape(B, n)[clash],
                tol,
                max_iter,
                held[clash],
            )
            p2[clash], x2[clash], k2[clash], ok2[clash] = pc, xc, kc, okc
        P[:, i], XV[:, i], KK[:, i], OK[:, i] = p2, x2, k2, ok2
        p_prev, x_prev = P[:, i].reshape(-1), XV[:, i].transpose(0, 2, 1).reshape(-1, n)
        if i + 1 < nv:
            k_prev = KK[:, i].reshape(-1) * V[i] / V[i + 1]  # the same frequency at the next speed
    Vb = np.broadcast_to(V[None, :, None], P.shape)
    bb = np.broadcast_to(np.arange(B)[:, None, None], P.shape)
    G = sv.damping(bb.reshape(-1), P.reshape(-1), Vb.reshape(-1)).reshape(P.shape)
    F = np.abs(P.imag) / (2.0 * np.pi)
    F[is_real(P, sv.w_tiny[:, None, None])] = 0.0
    crossings = _crossings(sv, V, G, F, KK, P, XV, tol, max_iter, refine)
    return BatchCurves(
        speeds=V,
        density=rho,
        damping=G,
        frequency_hz=F,
        k=KK,
        eigenvalues=P,
        converged=OK,
        crossings=crossings,
        eigensolutions=sv.eigensolutions,
        vectors=XV,
        newton_steps=sv.newton_steps,
    )


#: substitution steps of a rigid root at the lowest speed (sweep.flutter.pk._track) before Newton goes on
RIGID_START_ITER = 1


class _OneProblem(_PK):
    """Problem ``b`` of a stack as the per-loading loop's :class:`sweep.flutter.pk._PK` sees it, for
    :func:`sweep.flutter.pk._rigid_start`: K_eff(0), the companion eigensolution by QZ (as the loop
    solves it: no balancing), k and g of a root, on the stack's own interpolation of Q (the loop's
    splines, :class:`_Interp`).  It holds no splines of its own (the base class's are not built)."""

    def __init__(self, sv: _Solver, b: int, V0: float, at0: tuple[np.ndarray, np.ndarray]):
        # not the base's constructor: it would build the loop's splines
        self.sv = sv
        self.rows = np.array([b])
        self.n = sv.n
        self.c = sv.c
        self.w_tiny = float(sv.w_tiny[b])
        self.V0, self.at0 = V0, at0  # K_eff, B_eff at (V0, k = 0), computed for the whole stack at once
        self.last: tuple = ()  # (V, k, p, X) of the last eigensolution: a real root's first step repeats it

    def _matrices(self, V: float, k: float) -> tuple[np.ndarray, np.ndarray]:
        if V == self.V0 and k == 0.0:
            return self.at0
        Keff, Beff = self.sv.matrices(self.rows, np.array([V]), np.array([k]))
        return Keff[0], Beff[0]

    def keff0(self, V: float) -> np.ndarray:
        return self._matrices(V, 0.0)[0]

    def eig(self, V: float, k: float) -> tuple[np.ndarray, np.ndarray]:
        if self.last and self.last[:2] == (V, k):
            return self.last[2], self.last[3]
        Keff, Beff = self._matrices(V, k)
        n = self.n
        A = np.zeros((2 * n, 2 * n), dtype=complex)
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Keff
        A[n:, n:] = -Beff
        # QZ (LAPACK zggev, what sweep.flutter.pk's scipy.linalg.eig(A, I) calls; geev's balancing spoils
        # these eigenvectors), without the wrapper's checks and per-column normalisation
        alpha, beta, _, vr, _, info = zggev(A, np.eye(2 * n, dtype=complex), compute_vl=0, compute_vr=1)
        if info != 0:
            raise ModelError(f"flutter: the QZ eigensolution of a rigid start failed (LAPACK zggev info {info})")
        self.sv.eigensolutions += 1
        with np.errstate(divide="ignore", invalid="ignore"):
            p = alpha / beta
        keep = (p.imag >= -self.w_tiny) | is_real(p, self.w_tiny)
        p, X = p[keep], vr[:n, keep]
        X = X / np.maximum(np.linalg.norm(X, axis=0), 1e-300)
        self.last = (V, k, p, X)
        return p, X


#: a reduced-problem rigid root within this of a decision's threshold (share 0.5, OSCILLATORY, NEUTRAL_G,
#: or a tie in the loop's order) is decided by the loop's own eigensolution instead (:func:`_rigid_starts`)
AMBIGUOUS = 0.05


def _rigid_starts(sv: _Solver, omega: np.ndarray, V0: float, tol: float, start) -> None:
    """The roots of every problem's rigid-body modes (in-vacuo frequency 0) at the lowest speed V0,
    written into the flat starting states ``start`` = (p, x (unit), k) (problem-major, one row per
    root): the roots the per-loading loop starts them on, by its own rule
    (:func:`sweep.flutter.pk._rigid_start`: the neutral roots on the null space of K_eff(0), held
    at p = 0; the others on the oscillatory rigid roots, most rigid first, else the most unstable
    real ones, a divergence), made k-consistent at V0 by Newton's method.  The
    in-vacuo vectors of a multiple root p = 0 are any basis of the rigid subspace: started from
    them, a rigid root that the air makes real (pitch with a negative static margin) had
    eigenvectors of MAC below 1e-3 with every candidate, so the nearest eigenvalue, the neutral
    p = 0, was taken and held at every speed.

    The loop finds the candidates among all 2n eigenvalues of the companion matrix at k = 0 (QZ).
    Here every problem of the stack at once (:func:`_reduced_rigid_roots`): the 2r roots of the
    rigid family (r rigid modes) from the rigid block of T(p) = p^2 I + B_eff p + K_eff at k = 0
    with the elastic block condensed to second order in p (a Schur complement), each polished by
    Newton's method on the whole T(p) at k = 0 (:func:`sweep.flutter.newton.newton_roots` with
    c_ref = 0, which holds k at 0), then the loop's rule on them: the kept roots (Im p >= -w_tiny, or real)
    whose eigenvector has at least half its norm in the rigid subspace and |g| > NEUTRAL_G,
    oscillatory (|Im p| > OSCILLATORY |p|) ones first by that share, then the real ones by Re p, and
    the one-to-one MAC assignment to the rigid modes.  A problem where a decision of that rule lies
    within :data:`AMBIGUOUS` (relative) of its threshold, where a root did not converge or two met,
    or with fewer candidates than roots to start, is started by the loop's own function on the
    companion matrix's QZ eigensolution (:class:`_OneProblem`), as before."""
    p0, x0, k0 = start
    n = sv.n
    rig = omega <= RIGID_W * np.maximum(omega.max(axis=1, keepdims=True), 1.0)
    has = np.nonzero(rig.any(axis=1))[0]
    if has.size == 0:
        return
    patterns, which = np.unique(rig[has], axis=0, return_inverse=True)
    for g_, pattern in enumerate(patterns):
        bs = has[np.asarray(which).reshape(-1) == g_]
        rigid = np.nonzero(pattern)[0]
        ps, Xs, ks, slow = _reduced_rigid_roots(sv, bs, rigid, V0, tol)
        fast = np.nonzero(~slow)[0]
        rows = (bs[fast][:, None] * n + rigid[None, :]).reshape(-1)
        p0[rows] = ps[fast].reshape(-1)
        x0[rows] = Xs[fast].transpose(0, 2, 1).reshape(-1, n)
        k0[rows] = ks[fast].reshape(-1)
        slow_b = bs[slow]
        if slow_b.size == 0:
            continue
        K0, B0 = sv.matrices(slow_b, np.full(slow_b.size, V0), np.zeros(slow_b.size))
        for j, b in enumerate(slow_b.tolist()):
            one = _OneProblem(sv, b, V0, (K0[j], B0[j]))
            ps1, Xs1, kr, _, _ = _rigid_start(one, V0, np.eye(n)[:, rigid], tol, RIGID_START_ITER)
            rows1 = b * n + rigid
            p0[rows1], x0[rows1], k0[rows1] = ps1, Xs1.T, kr


def _condensed(K0: np.ndarray, B0: np.ndarray, R: np.ndarray, E: np.ndarray):
    """The coefficients S0, S1, S2 (N, r, r) of S(p) = S0 + S1 p + S2 p^2 + O(p^3), the Schur
    complement T_RR - T_RE T_EE^-1 T_ER of T(p) = p^2 I + B0 p + K0 on the rigid coordinates R,
    T_EE^-1 = Z0 + Z1 p + Z2 p^2 + ... (Z0 = K_EE^-1, Z1 = -Z0 B_EE Z0, Z2 = Z0 B_EE Z0 B_EE Z0
    - Z0 Z0: the Neumann series of (K_EE + p B_EE + p^2 I)^-1), and Z0, Z1, Z2 themselves."""
    K_ee, B_ee = K0[:, E][:, :, E], B0[:, E][:, :, E]
    K_re, B_re = K0[:, R][:, :, E], B0[:, R][:, :, E]
    K_er, B_er = K0[:, E][:, :, R], B0[:, E][:, :, R]
    Z0 = np.linalg.inv(K_ee)
    Z0B = Z0 @ B_ee
    Z1 = -Z0B @ Z0
    Z2 = Z0B @ Z0B @ Z0 - Z0 @ Z0
    S0 = K0[:, R][:, :, R] - K_re @ Z0 @ K_er
    S1 = B0[:, R][:, :, R] - B_re @ Z0 @ K_er - K_re @ Z0 @ B_er - K_re @ Z1 @ K_er
    S2 = np.eye(R.size) - B_re @ Z0 @ B_er - B_re @ Z1 @ K_er - K_re @ Z1 @ B_er - K_re @ Z2 @ K_er
    return S0, S1, S2, (Z0, Z1, Z2), (K_er, B_er)


def _reduced_rigid_roots(sv: _Solver, bs: np.ndarray, rigid: np.ndarray, V0: float, tol: float):
    """The loop's rigid start (:func:`sweep.flutter.pk._rigid_start`) of the problems ``bs``, whose
    rigid modes are ``rigid``, from the condensed rigid family (:func:`_rigid_starts`).  Returns
    p (N, r), X (N, n, r) unit, k (N, r), and which problems are left to the loop's function
    (``slow``, N bools; their p, X and k are not to be used)."""
    n, r, N = sv.n, rigid.size, bs.size
    E = np.setdiff1d(np.arange(n), rigid)
    Vs = np.full(N, V0)
    K0, B0 = sv.matrices(bs, Vs, np.zeros(N))
    K0 = K0.astype(complex)
    basis = np.linalg.qr(np.eye(n)[:, rigid].astype(complex))[0]  # as the loop takes it
    # the neutral roots: the null space of K_eff(0) in the rigid subspace (the loop's SVD, problem by problem)
    _, sval, Wh = np.linalg.svd(K0 @ basis)
    null = sval <= NULL_RTOL * np.maximum(np.abs(K0).max(axis=(1, 2)), 1.0)[:, None]
    need = r - null.sum(axis=1)
    slow = np.zeros(N, dtype=bool)
    # the rigid family: 2r roots of S(p) = 0, each polished on the whole T(p) at k = 0
    with np.errstate(all="ignore"):
        S0, S1, S2, (Z0, Z1, Z2), (K_er, B_er) = _condensed(K0, B0.astype(complex), rigid, E)
        A = np.zeros((N, 2 * r, 2 * r), dtype=complex)
        A[:, :r, r:] = np.eye(r)
        S2i = np.linalg.inv(S2)
        A[:, r:, :r] = -S2i @ S0
        A[:, r:, r:] = -S2i @ S1
        finite = np.isfinite(A).all(axis=(1, 2))
        A[~finite] = 0.0
        seeds, Y = np.linalg.eig(A)  # (N, 2r), (N, 2r, 2r)
    slow |= ~finite
    yr = Y[:, :r, :]  # rigid parts of the seeds' vectors, (N, r, 2r)
    s_ = seeds[:, None, :]
    ze = -(Z0[:, :, :, None] + Z1[:, :, :, None] * s_[:, :, None] + Z2[:, :, :, None] * s_[:, :, None] ** 2)
    ker = np.einsum("nej,njs->nes", K_er, yr) + s_ * np.einsum("nej,njs->nes", B_er, yr)
    xe = np.einsum("nfes,nes->nfs", ze, ker)  # the elastic parts, (N, e, 2r)
    xs = np.zeros((N, n, 2 * r), dtype=complex)
    xs[:, rigid] = yr
    xs[:, E] = xe
    xs = xs / np.maximum(np.linalg.norm(xs, axis=1, keepdims=True), 1e-300)
    bb = np.repeat(bs, 2 * r)
    pn, xn, okn = _newton_k0(sv, bb, V0, seeds.reshape(-1), xs.transpose(0, 2, 1).reshape(-1, n))
    pn, okn = pn.reshape(N, 2 * r), okn.reshape(N, 2 * r)
    xn = xn.reshape(N, 2 * r, n).transpose(0, 2, 1)  # (N, n, 2r) unit
    # a seed that is a root already (without elastic modes the condensation is exact) can leave Newton an
    # exactly singular T: taken as it is where T(p) x = (p^2 I + p B_eff + K_eff) x = 0 to round-off
    with np.errstate(all="ignore"):
        Tx = np.einsum("nij,njs->nis", K0 + 0j, xs) + seeds[:, None, :] * np.einsum("nij,njs->nis", B0 + 0j, xs)
        Tx += seeds[:, None, :] ** 2 * xs
        size = np.abs(K0).max(axis=(1, 2))[:, None] + np.abs(seeds) * np.abs(B0).max(axis=(1, 2))[:, None]
        exact = np.linalg.norm(Tx, axis=1) <= NULL_RTOL * (size + np.abs(seeds) ** 2 + 1.0)
    exact &= ~okn & np.isfinite(seeds)
    pn, xn, okn = np.where(exact, seeds, pn), np.where(exact[:, None, :], xs, xn), okn | exact
    # the neutral roots' copies: p = 0 is a multiple root, which round-off splits (by up to 1e-7 here for
    # eight-fold), and the loop's tracking step does not take a root whose vector lies in the neutral
    # roots' span (share above 1 - HELD_SHARE, sweep.flutter.pk._pick), so neither is one a candidate here
    hb = np.einsum("ij,nkj->nik", basis, Wh.conj()) * null[:, None, :]  # (N, n, r): the null vectors (0: none)
    held = np.sum(np.abs(np.einsum("nik,nis->nks", hb.conj(), np.where(okn[:, None, :], xn, xs))) ** 2, axis=1)
    in_held = held >= 1.0 - HELD_SHARE
    slow |= (~okn & ~in_held).any(axis=1)  # a root not found
    g = sv.damping(bb, pn.reshape(-1), np.full(bb.size, V0)).reshape(N, 2 * r)
    live = okn & ~in_held & (np.abs(g) > NEUTRAL_G)
    share = np.sum(np.abs(xn[:, rigid]) ** 2, axis=1)  # x unit, basis the rigid unit vectors
    real = is_real(pn, sv.w_tiny[bs][:, None])
    kept = (pn.imag >= -sv.w_tiny[bs][:, None]) | real
    ratio = np.abs(pn.imag) / np.maximum(np.abs(pn), 1e-300)
    osc = ~real
    # the decisions of the loop's rule, each away from its threshold, or the loop decides
    near = okn & ~in_held & (np.abs(np.abs(g) / NEUTRAL_G - 1.0) <= AMBIGUOUS)
    near |= okn & (np.abs(np.log10(np.maximum(1.0 - held, 1e-300) / HELD_SHARE)) <= 1.0)
    near |= live & (np.abs(share - 0.5) <= AMBIGUOUS * 0.5)
    near |= live & (np.abs(ratio / OSCILLATORY - 1.0) <= AMBIGUOUS)
    near |= live & ~real & (np.abs(pn.imag + sv.w_tiny[bs][:, None]) <= AMBIGUOUS * sv.w_tiny[bs][:, None])
    slow |= near.any(axis=1)
    scale = np.abs(np.where(okn, pn, 0)).max(axis=1) + 1.0
    same = np.abs(pn[:, :, None] - pn[:, None, :]) <= DUPLICATE_P * scale[:, None, None]
    same &= live[:, :, None] & live[:, None, :]
    same[:, np.arange(2 * r), np.arange(2 * r)] = False
    slow |= same.any(axis=(1, 2))
    cand = live & kept & (share >= 0.5)
    # the loop's order: oscillatory by share (largest first), then real by Re p (largest first)
    primary = np.where(cand, np.where(osc, 0.0, 1.0), 2.0)
    secondary = np.where(osc, -share, -pn.real)
    idx = np.lexsort((secondary, primary), axis=-1)  # (N, 2r), the candidates first, in the loop's order
    slow |= cand.sum(axis=1) < need
    # a near tie between the last root taken and the next (the loop would take the first in its QZ order)
    ar = np.arange(N)
    last = np.clip(need, 1, 2 * r - 1) - 1
    sec, prim = secondary[ar[:, None], idx], primary[ar[:, None], idx]
    a_sec, b_sec, a_pr, b_pr = sec[ar, last], sec[ar, last + 1], prim[ar, last], prim[ar, last + 1]
    width = np.where(a_pr == 0, AMBIGUOUS * 0.5, AMBIGUOUS * (np.abs(a_sec) + np.abs(b_sec)))
    slow |= (need > 0) & (a_pr == b_pr) & (a_pr < 2) & (np.abs(a_sec - b_sec) <= width)
    # the starts, in the loop's order: the neutral ones (p = 0 on the null vectors: the singular values
    # descend, so the null ones are the last r - need rows of Wh), then the chosen ones
    j = np.arange(r)[None, :]
    neutral = j < (r - need)[:, None]  # (N, r): found column j is a neutral root
    row = np.clip(need[:, None] + j, 0, r - 1)
    nv = np.einsum("ij,nkj->nik", basis, Wh[ar[:, None], row].conj())  # (N, n, r): basis @ w^H of each
    nv = nv / np.maximum(np.linalg.norm(nv, axis=1, keepdims=True), 1e-300)
    pick = idx[ar[:, None], np.clip(j - (r - need)[:, None], 0, 2 * r - 1)]  # (N, r)
    F = np.where(neutral[:, None, :], nv, xn[ar[:, None], :, pick].transpose(0, 2, 1))
    Fp = np.where(neutral, 0.0, pn[ar[:, None], pick])
    Fk = np.zeros((N, r))
    # the chosen roots made k-consistent at V0 (the loop tracks them there before it assigns them)
    ib, jc = np.nonzero(~neutral & ~slow[:, None])
    if ib.size:
        pk_, xk, kk, okk = sv.newton(bs[ib], np.full(ib.size, V0), Fp[ib, jc], F[ib, :, jc], tol)
        stay = np.abs(np.sum(np.conj(F[ib, :, jc]) * xk, axis=1)) ** 2 >= MIN_STEP_MAC
        Fp[ib, jc], F[ib, :, jc], Fk[ib, jc] = pk_, xk, kk
        slow[ib[~(okk & stay)]] = True
    # assigned to the rigid modes one to one by MAC (the loop's linear_sum_assignment(-MAC))
    mac = np.abs(F[:, rigid, :]) ** 2 / (np.sum(np.abs(F) ** 2, axis=1)[:, None, :] + 1e-300)  # (N, mode, found)
    cols, tie = _assign(mac, neutral)
    slow |= tie
    ps = np.take_along_axis(Fp, cols, axis=1)
    Xs = np.take_along_axis(F, cols[:, None, :], axis=2)
    return ps, Xs, np.take_along_axis(Fk, cols, axis=1), slow


#: an assignment of the rigid roots to the rigid modes within this total MAC of the best is a tie, left to the
#: loop's own function: both assign k-consistent eigenvectors at the lowest speed, converged to 1e-7 in k (here by
#: Newton, there by substitution), so their MACs agree to about that; a real margin can be small (a real pitch
#: root mostly plunge, MAC 0.9997 with plunge, beside the plunge null vector: 6e-4, tests/test_flutter_rigid_roots.py)
ASSIGN_MARGIN = 1e-5
#: rigid-mode counts up to this are assigned by trying every permutation, for the whole stack at once
PERMUTED = 6


def _assign(mac: np.ndarray, neutral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The one-to-one assignment of found roots to modes of largest total MAC for each problem of a
    stack (``mac`` (N, mode, found)): columns (N, r), and where another assignment that gives a
    non-``neutral`` found root (N, found) another mode is within :data:`ASSIGN_MARGIN` of it in total MAC
    (there the loop's own function decides; which neutral root goes to which mode does not matter,
    all are held at p = 0).  Up to :data:`PERMUTED` modes every permutation is tried at once; above,
    scipy's linear_sum_assignment problem by problem, as the loop does (sweep.flutter.pk._rigid_start)."""
    N, r, _ = mac.shape
    if r > PERMUTED:
        cols = np.stack([linear_sum_assignment(-m)[1] for m in mac]) if N else np.zeros((0, r), dtype=np.int64)
        return cols, np.zeros(N, dtype=bool)
    perms = np.array(list(permutations(range(r))), dtype=np.int64)  # (r!, r): mode a takes found perms[., a]
    total = mac[:, np.arange(r)[None, :], perms].sum(axis=2)  # (N, r!)
    best = np.argmax(total, axis=1)
    ar = np.arange(N)
    inverse = np.argsort(perms, axis=1)  # found j goes to mode inverse[., j]
    moved = (inverse[None, :, :] != inverse[best][:, None, :]) & ~neutral[:, None, :]  # (N, r!, found)
    close = total >= total[ar, best][:, None] - ASSIGN_MARGIN
    tie = (close & moved.any(axis=2)).any(axis=1)
    return perms[best], tie


def _newton_k0(sv: _Solver, b: np.ndarray, V0: float, p0: np.ndarray, x0: np.ndarray):
    """Newton's method (:func:`sweep.flutter.newton.newton_roots`) on T(p) at k = 0 held
    (c_ref = 0 in k = |Im p| c / 2V; the aerodynamic damping keeps the real chord), speed V0:
    the eigenvalues of the companion matrix at k = 0 near p0.  Returns p, x (unit), converged."""
    if b.size == 0:
        return np.zeros(0, complex), np.zeros((0, sv.n), complex), np.zeros(0, bool)
    V = np.full(b.size, V0)
    rho = sv.rho[b]
    x0 = np.ascontiguousarray(x0, dtype=complex)
    with np.errstate(all="ignore"):
        x0 = x0 / np.maximum(np.linalg.norm(x0, axis=1, keepdims=True), 1e-300)
    p, x, _, ok, steps = newton_roots(
        sv.interp.coef,
        sv.interp.x,
        np.ascontiguousarray(b, dtype=np.int64),
        sv.interp.weights(b, V),
        V,
        0.5 * rho * V * V,
        rho * sv.c * V / 4.0,
        np.ascontiguousarray(sv.K[b]),
        np.ascontiguousarray(sv.w_tiny[b]),
        OSCILLATORY,
        0.0,
        0.0,
        P_TOL,
        NEWTON_ITER,
        False,
        np.ascontiguousarray(p0, dtype=complex),
        x0,
    )
    sv.newton_steps += int(steps.sum())
    good = ok & np.isfinite(p) & np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(x0), axis=1)
    x = np.where(good[:, None], x, 0.0)
    x = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)
    return p, x, good


def _crossings(sv: _Solver, V, G, F, KK, P, XV, tol, max_iter, refine) -> tuple:
    """sweep.flutter.pk._crossings for every problem; the refinements all together."""
    B, nv, n = G.shape
    Gs = np.where(np.abs(G) <= NEUTRAL_G, 0.0, G)
    found: list[list] = [[] for _ in range(B)]
    todo = []  # (b, r, i, fallback speed, frequency, k, kind, return speed)
    for b, r in zip(*np.nonzero(Gs[:, 0] > 0)):
        g = Gs[b, :, r]
        back = np.nonzero(g < 0)[0]
        found[b].append(
            Crossing(
                float(V[0]),
                float(F[b, 0, r]),
                float(KK[b, 0, r]),
                int(r),
                "initial",
                float(V[back[0]]) if back.size else None,
                XV[b, 0, :, r],
            )
        )
    # the roots stable somewhere and unstable later: their crossings by sweep.flutter.pk's rule
    cand = np.nonzero((Gs < 0).any(axis=1) & (Gs > 0).any(axis=1))  # (b, r) pairs
    ups = [(int(b), int(i), int(m), int(r)) for b, r in zip(*cand) for i, m in upward_crossings(G[b, :, r])]
    for b, i, m, r in sorted(ups):
        g = Gs[b, :, r]
        later = np.nonzero(g[m:] < 0)[0]
        ret = None
        if later.size:
            j = m + int(later[0])
            ret = float(V[j - 1] + (V[j] - V[j - 1]) * g[j - 1] / (g[j - 1] - g[j]))
        gr = G[b, :, r]  # the zero between points i and i + 1 (gr[i] < 0 <= gr[i + 1])
        t = gr[i] / (gr[i] - gr[i + 1])
        lin = (
            float(V[i] + t * (V[i + 1] - V[i])),
            float(F[b, i, r] + t * (F[b, i + 1, r] - F[b, i, r])),
            float(KK[b, i, r] + t * (KK[b, i + 1, r] - KK[b, i, r])),
            XV[b, i + 1, :, r],
        )
        todo.append((int(b), int(r), int(i), lin, "hump" if ret is not None else "hard", ret))
    if todo:
        refined = _refine(sv, V, P, XV, KK, todo, tol, max_iter) if refine else [t[3] for t in todo]
        for (b, r, i, _lin, kind, ret), (vs, fs, kc, xc) in zip(todo, refined):
            if F[b, i, r] == 0.0 and F[b, i + 1, r] == 0.0:  # real on both sides: a divergence (sweep.flutter.pk)
                fs, kc = 0.0, 0.0
            found[b].append(Crossing(vs, fs, kc, r, kind, ret, xc))
    return tuple(tuple(sorted(c, key=lambda x: x.speed_m_s)) for c in found)


def _follow(sv: _Solver, b, v, v0, p0, x0, k0, tol, max_iter):
    """The root that is (p0, x0, k0) at speed v0, at speeds v: Newton from it, the
    eigensolution (sweep.flutter.pk._track from the same state) where Newton fails."""
    p, x, k, ok = sv.newton(b, v, p0, x0, tol)
    mac = np.abs(np.sum(np.conj(x0 / np.linalg.norm(x0, axis=1, keepdims=True)) * x, axis=1)) ** 2
    bad = np.nonzero(~ok | (mac < MIN_STEP_MAC))[0]
    if bad.size:
        pe, xe, ke, _ = sv.eig_track(b[bad], v[bad], k0[bad] * v0[bad] / v[bad], x0[bad], p0[bad], tol, max_iter)
        p[bad], k[bad], x[bad] = pe, ke, xe
    return p, k, x


def _refine(sv: _Solver, V, P, XV, KK, todo, tol, max_iter) -> list[tuple[float, float, float, np.ndarray]]:
    """Illinois regula falsi on the damping of each crossing's root between its bracketing
    speeds, all crossings together; where the bracket does not hold, the linear estimate
    (as sweep.flutter.pk._refine falls back)."""
    b = np.array([t[0] for t in todo])
    r = np.array([t[1] for t in todo])
    i = np.array([t[2] for t in todo])
    lin = [t[3] for t in todo]
    v0, v1 = V[i], V[i + 1]
    p0, x0, k0 = P[b, i, r], XV[b, i, :, r], KK[b, i, r]

    def g_at(sel, v):
        p, k, x = _follow(sv, b[sel], v, v0[sel], p0[sel], x0[sel], k0[sel], tol, max_iter)
        return sv.damping(b[sel], p, v), p, k, x

    all_ = np.arange(b.size)
    ga, _, _, _ = g_at(all_, v0.copy())
    gb, _, _, _ = g_at(all_, v1.copy())
    valid = (ga < 0) & (gb >= 0)
    lo, hi, glo, ghi = v0.copy(), v1.copy(), ga.copy(), gb.copy()
    side = np.zeros(b.size, dtype=np.int8)
    live = np.nonzero(valid)[0]
    xtol = 1e-9 * v1
    vs = np.where(valid, 0.5 * (lo + hi), np.nan)
    for _ in range(100):
        if live.size == 0:
            break
        t = glo[live] / (glo[live] - ghi[live])
        vm = lo[live] + np.clip(t, 0.0, 1.0) * (hi[live] - lo[live])
        gm, _, _, _ = g_at(live, vm)
        vs[live] = vm
        neg = gm < 0
        li = live[neg]
        lo[li], glo[li] = vm[neg], gm[neg]
        ghi[li] = np.where(side[li] == -1, 0.5 * ghi[li], ghi[li])
        side[li] = -1
        hi_ = live[~neg]
        hi[hi_], ghi[hi_] = vm[~neg], gm[~neg]
        glo[hi_] = np.where(side[hi_] == 1, 0.5 * glo[hi_], glo[hi_])
        side[hi_] = 1
        live = live[((hi[live] - lo[live]) > xtol[live]) & (gm != 0)]
    out = []
    sel = np.nonzero(valid)[0]
    if sel.size:
        _, p, k, x = g_at(sel, vs[sel])
        f = np.where(sv.real(b[sel], p), 0.0, np.abs(p.imag) / (2 * np.pi))
        fin = dict(zip(sel.tolist(), zip(vs[sel].tolist(), f.tolist(), k.tolist(), list(x))))
    else:
        fin = {}
    for j in range(b.size):
        vj, fj, kj, xj = fin[j] if j in fin else lin[j]
        out.append((float(vj), float(fj), float(kj), xj))
    return out


def compile_kernels() -> None:
    """Compile the fast path's Newton kernels (:mod:`sweep.flutter.newton`) in this process,
    or load them from numba's disk cache (about 0.5 s once cached).

    ``sweep run`` calls it before its workers start, so that they find the kernels cached:
    a worker that compiles them itself spends about 12 s of CPU and several hundred MB in
    LLVM, which joblib's loky takes for a memory leak and answers by restarting the worker
    (the warning "A worker stopped while some jobs were given to the executor").  The
    problem solved is a made-up two-mode section (one rigid, one elastic mode; a
    quasi-steady Q(k) = A + i k D), at a fixed Mach number and matched in Mach, so that
    both of the run's argument layouts are compiled."""
    two_pi = 2.0 * np.pi
    omega = np.array([[0.0, two_pi * 4.0]])
    ks = np.array([0.0, 0.1, 0.2, 0.4])
    A = np.array([[-0.5, -1.0], [0.1, -0.3]])
    D = np.array([[-0.8, 0.2], [0.1, -0.4]])
    Q = np.stack([A + 1j * k * D for k in ks])[None]  # (1, n_k, 2, 2)
    speeds = np.linspace(20.0, 120.0, 6)
    solve_pk_batch(omega, ks, Q, 1.0, 1.225, speeds, 0.02)
    Qm = np.stack([Q[0], 1.1 * Q[0]])[None]  # (1, n_mach, n_k, 2, 2)
    solve_pk_batch(omega, ks, Qm, 1.0, 1.225, speeds, 0.02, machs=np.array([0.1, 0.4]), speed_of_sound=340.0)
