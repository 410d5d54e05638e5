"""Flutter by the p-k method, NASTRAN PK style, and the ISA atmosphere.

For modal coordinates q with mass, damping and stiffness M, B, K and the
generalized aerodynamic forces Q(k) = Q_R + i Q_I (aerodynamic generalized
force q_dyn Q q, :mod:`sweep.flutter.aero.gaf`), the p-k equation (NASTRAN Aeroelastic
Analysis User's Guide, Sec. 2.6; Rodden and Johnson 1994, Eq. 2-2) is

    [ M p^2 + (B - (rho c V / 4k) Q_I(k)) p + ((1 + i g) K - q_dyn Q_R(k)) ] q = 0

with p = omega (gamma + i), k = omega c / (2V) (c the reference chord),
q_dyn = rho V^2 / 2 and the structural damping g applied as (1 + i g) K (so only
roots with omega >= 0 are physical; the lower half-plane is discarded).  At each
speed every root is iterated until the k at which Q is evaluated equals the k of
its own frequency.

Interpolation of Q in k: Q_R(k) and Q_I(k) / k, each entry by a cubic spline
(scipy CubicSpline, not-a-knot) through the tabulated k (Q_I / k through the
k > 0 ones); the aerodynamic damping term is written -(rho c V / 4) (Q_I / k), so k
= 0 (a real root, a rigid-body mode at rest) needs no division.  Outside the
table, k is clamped to its ends (Q_I / k of Theodorsen-like aerodynamics grows
only like log k as k -> 0).

Damping g = 2 gamma = 2 Re(p) / Im(p) for an oscillatory root.  A root is real
(aperiodic: a rigid-body mode, a subsidence, a divergence) when |Im p| <=
:data:`OSCILLATORY` |p| (a damping ratio above 0.99995; or |Im p| below a round-off
floor, 1e-9 of the largest in-vacuo frequency, which covers p = 0).  A real root is
reported with frequency 0, k = 0 (Q is evaluated at k = 0 for it) and
g = Re(p) c / V (twice its decay rate per reduced time unit V / b), which keeps the
sign, so a divergence also crosses zero; it is a root whatever the sign of its Im p.
With structural damping (1 + i g) K no root is exactly real: a divergent rigid root
of the fighter takes Im p of about 2e-4 rad/s (of either sign) from its coupling with
the damped elastic modes, and the ratio 2 Re(p) / Im(p), about 870 there, measures
nothing, while the lower half-plane (Im p < 0, the mirror images of oscillatory roots)
dropped the ones below the axis.  A crossing of a root real at both bracketing
speeds is a divergence: frequency 0 and k = 0 there.

Rigid-body modes (in-vacuo frequency 0, K = 0 rows: a free aircraft has six,
a half model three per case) all start at the multiple root p = 0, where the
in-vacuo eigenvectors are any basis of their subspace and the k-matching is
ill-posed (k = Im(p) c / 2V ~ 0), so they are not started from their in-vacuo
vectors.  At the lowest speed their roots are taken as (:func:`_rigid_start`):

- the neutral roots: the rigid displacements x the steady air does not resist,
  K_eff(0) x = ((1 + i g) K - q_dyn Q_R(0)) x = 0 (fore-aft and lateral
  translation, plunge, roll).  p = 0 is then an exact root at every speed with
  that eigenvector; it is held there (g = 0 exactly, never a crossing) while the
  vector stays a null vector of K_eff(0);
- the others (a rotation with aerodynamic stiffness: pitch, yaw) follow the
  rigid roots the air makes oscillatory (short period, weathercock / Dutch
  roll: with a small spring on the mode they are the continuation of its
  i omega root); where the air makes a direction's roots real (static
  instability) the most unstable real one, a divergence.  Real roots of the
  rigid family with |g| <= NEUTRAL_G (the near-zero cluster) are not taken.
  Velocity-subsidence roots (the neutral displacements' partners: heave, roll
  and side-slip damping, spiral) are not tracked, as no mode starts there;

assigned to the rigid modes one to one by MAC (linear_sum_assignment).

The eigenvalues and eigenvectors of the companion matrix are computed by the QZ
algorithm (LAPACK ggev, which permutes but does not scale), not by the standard
solver (geev), whose balancing of a matrix with the exact zero rows of rigid
modes gave eigenvectors with residuals |A y - p y| / |y| up to 2e2 (against
3e-11 by QZ) on the whole aircraft of tests/test_whole_flutter.py: the
MAC-based tracking then followed arbitrary roots.  (Balancing can ruin
eigenvectors: James, Langou and Lowery, "On matrix balancing and eigenvector
computation", arXiv:1401.5766, 2014.)

Roots are tracked across speeds by continuity of their eigenvectors (MAC with
the previous speed's), not by sorting frequencies; flutter is a zero crossing of
g from below, interpolated in speed and then refined by root finding; a
crossing is "hard" if the root stays unstable up to the end of the range, "hump"
if it comes back (g < 0) within it, "initial" if the root is already unstable
at the lowest speed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sl
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq, linear_sum_assignment

from sweep.errors import ModelError

__all__ = [
    "Crossing",
    "FlutterCurves",
    "FlutterPoint",
    "FlutterProblem",
    "equivalent_airspeed",
    "flutter_summary",
    "isa_density",
    "isa_speed_of_sound",
    "isa_temperature",
    "is_real",
    "mach_weights",
    "modal_problem",
    "solve_pk",
]

#: |g| below this counts as neutral in crossing detection (rigid-body roots at p = 0)
NEUTRAL_G = 1e-6
#: two tracked roots closer than this (relative to the largest |p| + 1) sit on one eigenvalue: they
#: are assigned the eigenvalues at that k by MAC.  The roots are converged to 1e-7 in k, so two
#: roots that followed one branch can differ by 1e-7 relative; 1e-6 catches them (distinct roots
#: come that close only at an exact coalescence).
DUPLICATE_P = 1e-6
#: a rigid displacement x (unit) is neutral when |K_eff(0) x| <= this x the largest |K_eff(0)| entry (or 1): the
#: residual of a null vector is round-off (1e-20 relative measured on the whole aircraft), an aerodynamic stiffness
#: at the lowest speed of interest is 1e-7 relative or more (pitch at 10 m/s against elastic modes to 1,000 rad/s)
NULL_RTOL = 1e-10
#: an eigenvector whose share in the held neutral roots' subspace exceeds 1 - this is one of theirs: the
#: eigenvector of a defective p = 0 (the neutral root and its partner) is accurate to about sqrt(eps) = 1.5e-8
HELD_SHARE = 1e-6
#: a root is oscillatory when |Im p| > this |p| (damping ratio below 0.99995), else real (aperiodic: module
#: docstring; :func:`is_real`), in the rigid start and everywhere a root's frequency, k and g are taken: with
#: structural damping g = 0.03 the real rigid roots of the half fighter (tests/test_flutter_batch.py's 12
#: loadings, both cases, 100 m/s) take |Im p| up to 9e-4 |p|; its short-period and weathercock roots, and the whole
#: aircraft's (tests/test_whole_flutter.py), have |Im p| of 0.9 |p| or more
OSCILLATORY = 1e-2
#: an in-vacuo mode is a rigid-body mode when its frequency is below this x the largest (rad/s) or 1 rad/s
RIGID_W = 1e-6


def is_real(p, w_tiny):
    """Whether the roots ``p`` (complex, any shape) are real (aperiodic): |Im p| <= OSCILLATORY |p|
    or |Im p| <= ``w_tiny`` (rad/s, a round-off floor: p = 0 is real).  A real root has frequency 0,
    k = 0 and g = Re(p) c / V (module docstring)."""
    w = np.abs(np.imag(p))
    return (w <= w_tiny) | (w <= OSCILLATORY * np.abs(p))


@dataclass(frozen=True)
class FlutterProblem:
    """Everything the p-k solution needs.

    Attributes
    ----------
    M, B, K : (n, n) real modal mass, viscous damping, stiffness
    ks : (n_k,) reduced frequencies k = omega c_ref / (2V), ascending, >= 0
    Q : (n_k, n, n) complex GAF at ``ks`` (aerodynamic force q_dyn Q q)
    c_ref : reference chord, m
    structural_damping : g, applied as (1 + i g) K
    labels : names of the modes (default "1".."n")
    machs : () for a fixed Mach number (Q of shape (n_k, n, n)); else the ascending Mach
        numbers of a matched-point problem, Q of shape (n_mach, n_k, n, n), interpolated in
        Mach at M = V / ``speed_of_sound_m_s`` for every speed V (:func:`mach_weights`)
    speed_of_sound_m_s : a(h) of a matched-point problem, m/s
    """

    M: np.ndarray
    B: np.ndarray
    K: np.ndarray
    ks: np.ndarray
    Q: np.ndarray
    c_ref: float
    structural_damping: float = 0.0
    labels: tuple = ()
    machs: tuple = ()
    speed_of_sound_m_s: float | None = None

    def __post_init__(self):
        n = np.asarray(self.M).shape[0]
        for name in ("M", "B", "K"):
            a = np.asarray(getattr(self, name))
            if a.shape != (n, n) or not np.all(np.isfinite(a)):
                raise ModelError(f"flutter problem: {name} must be a finite {n} x {n} matrix, got shape {a.shape}")
        ks = np.asarray(self.ks, dtype=float)
        Q = np.asarray(self.Q)
        if ks.ndim != 1 or ks.size < 2 or np.any(np.diff(ks) <= 0) or ks[0] < 0 or not np.all(np.isfinite(ks)):
            raise ModelError(f"flutter problem: reduced frequencies must be >= 0, ascending, at least 2: {ks.tolist()}")
        if ks[ks > 0].size < 2:
            raise ModelError("flutter problem: at least two reduced frequencies above 0 are needed")
        lead: tuple = (len(self.machs),) if self.machs else ()
        if Q.shape != lead + (ks.size, n, n) or not np.all(np.isfinite(Q)):
            raise ModelError(f"flutter problem: Q must be finite, shape {lead + (ks.size, n, n)}, got {Q.shape}")
        if self.machs:
            if np.any(np.diff(np.asarray(self.machs, dtype=float)) <= 0):
                raise ModelError(f"flutter problem: Mach numbers must be ascending, got {list(self.machs)}")
            sound = self.speed_of_sound_m_s
            if sound is None or not (np.isfinite(sound) and sound > 0):
                raise ModelError("flutter problem: a matched-point problem needs a positive speed of sound")
        if not (np.isfinite(self.c_ref) and self.c_ref > 0):
            raise ModelError(f"flutter problem: reference chord {self.c_ref} must be positive")
        if not np.isfinite(self.structural_damping):
            raise ModelError("flutter problem: structural damping must be finite")
        try:
            np.linalg.cholesky(0.5 * (np.asarray(self.M) + np.asarray(self.M).T))
        except np.linalg.LinAlgError:
            raise ModelError("flutter problem: the modal mass matrix is not positive definite") from None

    @property
    def n(self) -> int:
        return int(np.asarray(self.M).shape[0])


def modal_problem(
    omega, ks, Q, c_ref: float, structural_damping: float = 0.0, labels=(), machs=(), speed_of_sound_m_s=None
) -> FlutterProblem:
    """The problem of mass-normalised modes: M = I, B = 0, K = diag(omega^2)
    (exact zeros for rigid-body modes); with ``machs`` a matched-point problem
    (:class:`FlutterProblem`)."""
    omega = np.asarray(omega, dtype=float)
    n = omega.size
    return FlutterProblem(
        M=np.eye(n),
        B=np.zeros((n, n)),
        K=np.diag(omega**2),
        ks=np.asarray(ks, dtype=float),
        Q=np.asarray(Q),
        c_ref=float(c_ref),
        structural_damping=float(structural_damping),
        labels=tuple(labels),
        machs=tuple(float(m) for m in machs),
        speed_of_sound_m_s=None if speed_of_sound_m_s is None else float(speed_of_sound_m_s),
    )


def mach_weights(machs, mach) -> np.ndarray:
    """Weights w_j(M) of the tabulated Mach numbers ``machs`` (ascending) such that
    Q(M) = sum_j w_j(M) Q(M_j): the cubic spline in M through the table (scipy
    CubicSpline, not-a-knot; through three Mach numbers it is the parabola, through two the
    straight line, one gives 1), applied to every (k, i, j) entry, as Q is interpolated in k.
    M is clamped to the table (no extrapolation).  ``mach`` scalar or (N,): returns (N, n_mach).
    The spline is linear in its data, so the weights are the spline of the identity."""
    xs = np.asarray(machs, dtype=float)
    M = np.atleast_1d(np.asarray(mach, dtype=float))
    if xs.size == 1:
        return np.ones((M.size, 1))
    Mc = np.clip(M, xs[0], xs[-1])
    return np.asarray(CubicSpline(xs, np.eye(xs.size), axis=0)(Mc)).reshape(M.size, xs.size)


@dataclass(frozen=True)
class Crossing:
    """A zero crossing of a root's damping from below.

    speed_m_s, frequency_hz, k : at the crossing
    root : index of the tracked root (it starts at mode ``root`` at the lowest speed)
    kind : "hard", "hump" (comes back within the range) or "initial" (unstable at the lowest speed)
    return_speed_m_s : where a hump becomes stable again, else None
    vector : the root's eigenvector at the crossing (n,) complex, unit norm, in the
        problem's modal coordinates (the flutter mode shape; None when not kept)
    """

    speed_m_s: float
    frequency_hz: float
    k: float
    root: int
    kind: str
    return_speed_m_s: float | None = None
    vector: np.ndarray | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class FlutterCurves:
    """V-g-f curves of every tracked root and the flutter crossings.

    Attributes
    ----------
    speeds : (n_V,) true airspeed, m/s; density : kg/m^3
    damping : (n_V, n) g = 2 gamma (module docstring for real roots)
    frequency_hz : (n_V, n); k : (n_V, n) reduced frequency of each root
    eigenvalues : (n_V, n) complex p, 1/s
    vectors : (n_V, n, n) complex eigenvector of each root (columns), unit norm
    converged : (n_V, n) bool, the p-k iteration met its tolerance
    crossings : all crossings, lowest speed first
    labels : mode names
    """

    speeds: np.ndarray
    density: float
    damping: np.ndarray
    frequency_hz: np.ndarray
    k: np.ndarray
    eigenvalues: np.ndarray
    vectors: np.ndarray
    converged: np.ndarray
    crossings: tuple = field(default_factory=tuple)
    labels: tuple = ()

    @property
    def flutter(self) -> Crossing | None:
        """The lowest-speed crossing, or None when no root goes unstable in the range."""
        return self.crossings[0] if self.crossings else None


class _Interp:
    """Q_R(k) and Q_I(k)/k by cubic splines, k clamped to the table."""

    def __init__(self, ks: np.ndarray, Q: np.ndarray):
        ks = np.asarray(ks, dtype=float)
        Q = np.asarray(Q)
        self.kmin, self.kmax = float(ks[0]), float(ks[-1])
        pos = ks > 0
        self.kmin_pos = float(ks[pos][0])
        self.real = CubicSpline(ks, Q.real, axis=0) if ks.size >= 3 else None
        self.real_lin = (ks, Q.real)
        kp = ks[pos]
        qi = Q.imag[pos] / kp[:, None, None]
        self.imag = CubicSpline(kp, qi, axis=0) if kp.size >= 3 else None
        self.imag_lin = (kp, qi)

    @staticmethod
    def _lin(x, table):
        xs, ys = table
        i = int(np.clip(np.searchsorted(xs, x) - 1, 0, xs.size - 2))
        t = (x - xs[i]) / (xs[i + 1] - xs[i])
        return (1 - t) * ys[i] + t * ys[i + 1]

    def __call__(self, k: float) -> tuple[np.ndarray, np.ndarray]:
        kr = min(max(k, self.kmin), self.kmax)
        ki = min(max(k, self.kmin_pos), self.kmax)
        QR = self.real(kr) if self.real is not None else self._lin(kr, self.real_lin)
        QIk = self.imag(ki) if self.imag is not None else self._lin(ki, self.imag_lin)
        return np.asarray(QR), np.asarray(QIk)


class _PK:
    """One speed's p-k eigenproblems."""

    def __init__(self, prob: FlutterProblem, density: float):
        self.prob = prob
        self.rho = float(density)
        Q = np.asarray(prob.Q)
        self.machs = np.asarray(prob.machs, dtype=float)
        self.a = prob.speed_of_sound_m_s
        self.interps = [_Interp(prob.ks, Q[j]) for j in range(self.machs.size)] if prob.machs else []
        self.interp = _Interp(prob.ks, Q) if not prob.machs else self.interps[0]
        self.Minv = np.linalg.inv(np.asarray(prob.M, dtype=float))
        self.K = (1.0 + 1j * prob.structural_damping) * np.asarray(prob.K, dtype=float)
        self.B = np.asarray(prob.B, dtype=float)
        self.n = prob.n
        self.c = float(prob.c_ref)
        scale = np.sqrt(max(np.abs(np.diag(prob.K) / np.diag(prob.M)).max(), 1.0))
        self.w_tiny = 1e-9 * scale  # rad/s: below this a root is real

    def q(self, V: float, k: float) -> tuple[np.ndarray, np.ndarray]:
        """Q_R(k) and Q_I(k) / k at speed V: at the fixed Mach number, or for a matched-point
        problem at M = V / a, by :func:`mach_weights` over the per-Mach splines in k."""
        if not self.interps:
            return self.interp(k)
        assert self.a is not None
        w = mach_weights(self.machs, V / self.a)[0]
        parts = [f(k) for f in self.interps]
        QR = sum(wj * p[0] for wj, p in zip(w, parts))
        QIk = sum(wj * p[1] for wj, p in zip(w, parts))
        return np.asarray(QR), np.asarray(QIk)

    def eig(self, V: float, k: float) -> tuple[np.ndarray, np.ndarray]:
        QR, QIk = self.q(V, k)
        q = 0.5 * self.rho * V * V
        Keff = self.K - q * QR
        Beff = self.B - (self.rho * self.c * V / 4.0) * QIk
        n = self.n
        A = np.zeros((2 * n, 2 * n), dtype=complex)
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -self.Minv @ Keff
        A[n:, n:] = -self.Minv @ Beff
        p, X = sl.eig(A, np.eye(2 * n))  # QZ: no balancing (module docstring)
        keep = (p.imag >= -self.w_tiny) | is_real(p, self.w_tiny)
        p, X = p[keep], X[:n, keep]
        X = X / np.maximum(np.linalg.norm(X, axis=0), 1e-300)
        return p, X

    def keff0(self, V: float) -> np.ndarray:
        """K_eff(0) = (1 + i g) K - q_dyn Q_R(0): the p-k matrix T(p = 0) at speed V."""
        return self.K - 0.5 * self.rho * V * V * self.q(V, 0.0)[0]

    def neutral(self, V: float, x: np.ndarray) -> bool:
        """p = 0 is a root with eigenvector x at speed V: K_eff(0) x = 0 to round-off (:data:`NULL_RTOL`)."""
        T0 = self.keff0(V)
        res = float(np.linalg.norm(T0 @ x)) / max(float(np.linalg.norm(x)), 1e-300)
        return bool(res <= NULL_RTOL * max(float(np.abs(T0).max()), 1.0))

    def k_of(self, p: complex, V: float) -> float:
        return 0.0 if is_real(p, self.w_tiny) else abs(p.imag) * self.c / (2.0 * V)

    def damping(self, p: complex, V: float) -> float:
        if is_real(p, self.w_tiny):
            return float(p.real * self.c / V)
        return float(2.0 * p.real / abs(p.imag))


def _mac(ref: np.ndarray, X: np.ndarray) -> np.ndarray:
    num = np.abs(np.conj(ref) @ X) ** 2
    return num / (np.real(np.conj(ref) @ ref) * np.real(np.einsum("ij,ij->j", np.conj(X), X)) + 1e-300)


def _pick(p: np.ndarray, X: np.ndarray, ref: np.ndarray, p_prev: complex, held=None) -> int:
    """Candidate best matching the reference eigenvector; among near-equal MACs
    (within 0.02) the eigenvalue nearest the previous one.  ``held``: an orthonormal
    basis of the held neutral roots' vectors; a candidate whose eigenvector lies in it
    (share above 1 - :data:`HELD_SHARE`) is one of those roots (p = 0, or its defective
    partner split off by round-off) and is not taken."""
    mac = _mac(ref, X)
    if held is not None and held.shape[1]:
        share = np.linalg.norm(held.conj().T @ X, axis=0) ** 2 / np.real(np.einsum("ij,ij->j", np.conj(X), X))
        taken = share >= 1.0 - HELD_SHARE
        if not taken.all():
            mac[taken] = -1.0
    good = np.nonzero(mac >= mac.max() - 0.02)[0]
    return int(good[np.argmin(np.abs(p[good] - p_prev))])


def _track(
    pk: _PK, V: float, ref: np.ndarray, p_prev: complex, k0: float, tol: float, max_iter: int, held=None
) -> tuple[complex, np.ndarray, float, bool]:
    """Iterate one root at speed V from reduced frequency k0 until k is consistent (``held``: :func:`_pick`)."""
    k = k0
    for _ in range(max_iter):
        p, X = pk.eig(V, k)
        j = _pick(p, X, ref, p_prev, held)
        k_new = pk.k_of(p[j], V)
        if abs(k_new - k) <= tol * max(k, 1e-3):
            return p[j], X[:, j], k_new, True
        k = k_new
    return p[j], X[:, j], k_new, False


def _held_basis(X: np.ndarray, held: np.ndarray) -> np.ndarray | None:
    """An orthonormal basis of the columns ``held`` of X, None when there are none."""
    return np.linalg.qr(X[:, held])[0] if held.any() else None


def _speed_step(pk: _PK, V: float, refs, p_prev, k_prev, tol, max_iter, held=None):
    """Every root at speed V from its previous state; a ``held`` root (a neutral rigid root at p = 0)
    stays there while its vector is a null vector of K_eff(0).  Returns p, X, k, converged, held."""
    n = len(refs)
    out_p = np.zeros(n, dtype=complex)
    out_X = np.zeros((pk.n, n), dtype=complex)
    out_k = np.zeros(n)
    ok = np.zeros(n, dtype=bool)
    hold = np.zeros(n, dtype=bool)
    for r in range(n):
        if held is not None and held[r] and pk.neutral(V, refs[r]):
            out_X[:, r], ok[r], hold[r] = refs[r], True, True
    basis = _held_basis(out_X, hold)
    for r in np.nonzero(~hold)[0].tolist():
        k0 = k_prev[r]
        out_p[r], out_X[:, r], out_k[r], ok[r] = _track(pk, V, refs[r], p_prev[r], k0, tol, max_iter, basis)
    # two roots on the same eigenvalue: assign the shared eigenproblem's roots by MAC (held roots keep p = 0)
    scale = np.abs(out_p).max() + 1.0
    for r in range(n):
        if hold[r]:
            continue
        dup = [s for s in range(n) if not hold[s] and abs(out_p[s] - out_p[r]) <= DUPLICATE_P * scale]
        if len(dup) < 2:
            continue
        k_eig = out_k[r]  # the eigenvalues below are those at this k: a root is consistent if its own k is it
        p, X = pk.eig(V, k_eig)
        cost = -np.array([_mac(refs[s], X) for s in dup])
        rows, cols = linear_sum_assignment(cost)
        for i_, j_ in zip(rows, cols):
            s = dup[i_]
            out_p[s], out_X[:, s] = p[j_], X[:, j_]
            out_k[s] = pk.k_of(p[j_], V)
            ok[s] = abs(out_k[s] - k_eig) <= tol * max(k_eig, 1e-3)
    return out_p, out_X, out_k, ok, hold


def _rigid_start(pk: _PK, V: float, phi_r: np.ndarray, tol: float, max_iter: int):
    """The roots of the rigid-body modes ``phi_r`` (n x r, in-vacuo frequency 0) at the lowest speed V
    (module docstring): the neutral roots p = 0 on the null space of K_eff(0) in span(phi_r), the
    others on the oscillatory rigid roots (else the most unstable real ones), each iterated to
    k-consistency, assigned to the columns of ``phi_r`` one to one by MAC.

    Returns p (r,), X (n, r) unit, k (r,), converged (r,), held (r,): the neutral ones."""
    n, r = phi_r.shape
    T0 = pk.keff0(V)
    basis = np.linalg.qr(phi_r.astype(complex))[0]  # orthonormal basis of the rigid subspace
    _, sv, Wh = np.linalg.svd(T0 @ basis)
    null = sv <= NULL_RTOL * max(np.abs(T0).max(), 1.0)
    starts = [basis @ w.conj() for w in Wh[null]]
    found = [(0j, x / np.linalg.norm(x), 0.0, True, True) for x in starts]
    need = r - len(found)
    hb = np.linalg.qr(np.stack(starts, axis=1))[0] if starts else None
    if need > 0:
        p, X = pk.eig(V, 0.0)
        share = np.linalg.norm(basis.conj().T @ X, axis=0) ** 2  # X unit: the share of each root in the rigid subspace
        g = np.array([pk.damping(pj, V) for pj in p])
        cand = np.nonzero((share >= 0.5) & (np.abs(g) > NEUTRAL_G))[0]
        # oscillatory first (the most rigid first), then the real ones, the most unstable first; with
        # structural damping (1 + i g) K a real root of the rigid family takes a small Im p from its
        # coupling with the elastic modes: oscillatory means |Im p| > OSCILLATORY |p|
        osc = ~is_real(p, pk.w_tiny)
        order = sorted(cand, key=lambda j: (0, -share[j]) if osc[j] else (1, -p[j].real))
        for j in order[:need]:
            pj, xj, kj, okj = _track(pk, V, X[:, j], p[j], pk.k_of(p[j], V), tol, max_iter, hb)
            found.append((pj, xj, kj, okj, False))
        for w in Wh[~null][: r - len(found)]:  # too few such roots: the rest of the subspace, as any mode
            pj, xj, kj, okj = _track(pk, V, basis @ w.conj(), 0j, 0.0, tol, max_iter, hb)
            found.append((pj, xj, kj, okj, False))
    cost = -np.array([_mac(phi_r[:, a].astype(complex), np.stack([f[1] for f in found], axis=1)) for a in range(r)])
    _, cols = linear_sum_assignment(cost)
    pick = [found[c] for c in cols]
    return (
        np.array([f[0] for f in pick], dtype=complex),
        np.stack([f[1] for f in pick], axis=1),
        np.array([f[2] for f in pick], dtype=float),
        np.array([f[3] for f in pick], dtype=bool),
        np.array([f[4] for f in pick], dtype=bool),
    )


def solve_pk(
    prob: FlutterProblem, density: float, speeds, *, tol: float = 1e-7, max_iter: int = 60, refine: bool = True
) -> FlutterCurves:
    """V-g-f curves of every root over ``speeds`` (m/s, ascending) at ``density`` (kg/m^3).

    The roots start at the undamped modes of (K, M) at the lowest speed (the
    rigid-body modes, frequency 0, on the neutral and the oscillatory rigid roots:
    :func:`_rigid_start`) and are followed speed by speed (module docstring).  With ``refine`` each crossing's
    speed is refined by Brent's method on the tracked root's damping between
    the two bracketing speeds (else linear interpolation).
    """
    V = np.asarray(speeds, dtype=float)
    if V.ndim != 1 or V.size < 2 or np.any(V <= 0) or np.any(np.diff(V) <= 0) or not np.all(np.isfinite(V)):
        raise ModelError(f"flutter: speeds must be positive and ascending, at least 2, got {V.tolist()[:6]}")
    if not (np.isfinite(density) and density > 0):
        raise ModelError(f"flutter: density {density} must be positive")
    pk = _PK(prob, density)
    n = prob.n
    M = np.asarray(prob.M, dtype=float)
    Kr = np.asarray(prob.K, dtype=float)
    w2, phi = sl.eigh(0.5 * (Kr + Kr.T), 0.5 * (M + M.T))
    w0 = np.sqrt(np.clip(w2, 0.0, None))
    refs = [phi[:, r].astype(complex) for r in range(n)]
    p_prev = 1j * w0
    k_prev = w0 * prob.c_ref / (2.0 * V[0])
    held = np.zeros(n, dtype=bool)
    rigid = np.nonzero(w0 <= RIGID_W * max(float(w0.max()), 1.0))[0]
    if rigid.size:  # the multiple root p = 0: not started from the in-vacuo vectors (module docstring)
        ps, Xs, kr, _, hr = _rigid_start(pk, float(V[0]), phi[:, rigid], tol, max_iter)
        for a, r in enumerate(rigid):
            refs[r], p_prev[r], k_prev[r], held[r] = Xs[:, a], ps[a], kr[a], hr[a]
    nv = V.size
    P = np.zeros((nv, n), dtype=complex)
    VEC = np.zeros((nv, n, n), dtype=complex)
    KK = np.zeros((nv, n))
    OK = np.zeros((nv, n), dtype=bool)
    HELD = np.zeros((nv, n), dtype=bool)
    for i, v in enumerate(V):
        if i > 0:
            k_prev = np.array([pk.k_of(P[i - 1, r], V[i - 1]) * V[i - 1] / v for r in range(n)])
        p, X, kk, ok, held = _speed_step(pk, v, refs, p_prev, k_prev, tol, max_iter, held)
        P[i], VEC[i], KK[i], OK[i], HELD[i] = p, X, kk, ok, held
        refs = [X[:, r] for r in range(n)]
        p_prev = p
    G = np.array([[pk.damping(P[i, r], V[i]) for r in range(n)] for i in range(nv)])
    F = np.abs(P.imag) / (2 * np.pi)
    F[is_real(P, pk.w_tiny)] = 0.0
    crossings = _crossings(pk, V, G, F, KK, P, VEC, HELD, tol, max_iter, refine)
    labels = prob.labels if prob.labels else tuple(str(r + 1) for r in range(n))
    return FlutterCurves(
        speeds=V,
        density=float(density),
        damping=G,
        frequency_hz=F,
        k=KK,
        eigenvalues=P,
        vectors=VEC,
        converged=OK,
        crossings=crossings,
        labels=labels,
    )


def upward_crossings(g: np.ndarray) -> list[tuple[int, int]]:
    """The upward zero crossings of one root's damping ``g`` over the speed points, as
    (i, m): the root is stable (g < -NEUTRAL_G) at some point, unstable (g > NEUTRAL_G) at
    point m, and neutral (|g| <= NEUTRAL_G) in between; i is the last point before m with
    g < 0, so the zero lies between points i and i + 1.  A root that rises into the neutral
    band and falls back has not crossed (it never went unstable)."""
    out = []
    was_stable = False
    for m, gm in enumerate(g):
        if gm < -NEUTRAL_G:
            was_stable = True
        elif gm > NEUTRAL_G:
            if was_stable:
                i = int(np.nonzero(g[:m] < 0)[0][-1])
                out.append((i, m))
            was_stable = False
    return out


def _crossings(pk, V, G, F, KK, P, VEC, HELD, tol, max_iter, refine) -> tuple:
    Gs = np.where(np.abs(G) <= NEUTRAL_G, 0.0, G)
    out = []
    for r in range(G.shape[1]):
        g = Gs[:, r]
        if g[0] > 0:
            back = np.nonzero(g < 0)[0]
            out.append(
                Crossing(
                    float(V[0]),
                    float(F[0, r]),
                    float(KK[0, r]),
                    r,
                    "initial",
                    float(V[back[0]]) if back.size else None,
                    VEC[0, :, r],
                )
            )
        for i, m in upward_crossings(G[:, r]):
            later = np.nonzero(g[m:] < 0)[0]
            ret = None
            if later.size:
                j = m + int(later[0])
                ret = float(V[j - 1] + (V[j] - V[j - 1]) * g[j - 1] / (g[j - 1] - g[j]))
            gr = G[:, r]  # the zero between points i and i + 1 (gr[i] < 0 <= gr[i + 1])
            t = gr[i] / (gr[i] - gr[i + 1])
            vs = float(V[i] + t * (V[i + 1] - V[i]))
            fs = float(F[i, r] + t * (F[i + 1, r] - F[i, r]))
            ks = float(KK[i, r] + t * (KK[i + 1, r] - KK[i, r]))
            xs = VEC[i + 1, :, r]
            if refine:
                held = _held_basis(VEC[i], HELD[i])
                vs, fs, ks, xs = _refine(
                    pk, V[i], V[i + 1], P[i, r], VEC[i, :, r], KK[i, r], tol, max_iter, (vs, fs, ks, xs), held
                )
            if F[i, r] == 0.0 and F[i + 1, r] == 0.0:  # real on both sides: a divergence (module docstring)
                fs, ks = 0.0, 0.0
            out.append(Crossing(vs, fs, ks, r, "hump" if ret is not None else "hard", ret, xs))
    out.sort(key=lambda c: c.speed_m_s)
    return tuple(out)


def _refine(pk, v0, v1, p0, x0, k0, tol, max_iter, fallback, held=None):
    """Brent's method on the damping of the root followed from speed v0 (``held``: :func:`_pick`)."""

    def state(v):
        p, x, k, _ = _track(pk, v, x0, p0, k0 * v0 / v, tol, max_iter, held)
        return p, k, x

    def g(v):
        return pk.damping(state(v)[0], v)

    try:
        ga, gb = g(v0), g(v1)
        if not (ga < 0 <= gb):
            return fallback
        vs = brentq(g, v0, v1, xtol=1e-9 * v1, rtol=1e-12, maxiter=100)
    except (ValueError, RuntimeError):
        return fallback
    p, k, x = state(vs)
    f = 0.0 if is_real(p, pk.w_tiny) else abs(p.imag) / (2 * np.pi)
    return float(vs), float(f), float(k), x


@dataclass(frozen=True)
class FlutterPoint:
    """The flutter of one loading at one condition, its fields named as flutter.parquet's
    columns: the lowest crossing's true airspeed (m/s; None: no crossing in the range),
    its frequency (Hz) and reduced frequency omega c_ref / (2 V), the 1-based mode the
    unstable root starts from at the lowest speed, that mode's label, and the crossing's
    kind ("hard" | "hump" | "initial")."""

    flutter_speed_m_s: float | None = None
    flutter_frequency_hz: float | None = None
    flutter_k: float | None = None
    mode: int | None = None
    label: str | None = None
    crossing: str | None = None


def flutter_summary(curves: FlutterCurves) -> FlutterPoint:
    """The lowest crossing of ``curves`` as a :class:`FlutterPoint` (all None without one)."""
    c = curves.flutter
    if c is None:
        return FlutterPoint()
    return FlutterPoint(
        flutter_speed_m_s=c.speed_m_s,
        flutter_frequency_hz=c.frequency_hz,
        flutter_k=c.k,
        mode=int(c.root) + 1,
        label=curves.labels[c.root] if curves.labels else str(c.root + 1),
        crossing=c.kind,
    )


# ----------------------------------------------------------------- atmosphere
_G0 = 9.80665  # m/s^2
_R = 287.05287  # J/(kg K), dry air
_T0, _P0, _L0 = 288.15, 101325.0, -0.0065  # sea level K, Pa; lapse rate K/m
_H1 = 11000.0  # tropopause, geopotential m
_T1 = _T0 + _L0 * _H1  # 216.65 K
_P1 = _P0 * (_T1 / _T0) ** (-_G0 / (_R * _L0))
_H2 = 20000.0  # top of the isothermal layer


def _isa(altitude_m: float) -> tuple[float, float]:
    """(T K, p Pa) of the ISA at a geopotential altitude (see :func:`isa_density`)."""
    h = float(altitude_m)
    if not (np.isfinite(h) and -1000.0 <= h <= _H2):
        raise ModelError(f"ISA: altitude {altitude_m} m outside -1,000..20,000 m")
    if h <= _H1:
        T = _T0 + _L0 * h
        return T, _P0 * (T / _T0) ** (-_G0 / (_R * _L0))
    return _T1, _P1 * np.exp(-_G0 * (h - _H1) / (_R * _T1))


#: ratio of specific heats of air (ISO 2533)
GAMMA_AIR = 1.4
#: sea-level ISA density, kg/m^3: equivalent airspeed EAS = TAS sqrt(rho / RHO0)
RHO0 = 1.225


def isa_temperature(altitude_m: float) -> float:
    """ISA temperature, K: 288.15 - 0.0065 h up to 11 km geopotential, 216.65 K to 20 km (ISO 2533)."""
    return float(_isa(altitude_m)[0])


def isa_speed_of_sound(altitude_m: float) -> float:
    """ISA speed of sound a = sqrt(gamma R T), m/s, gamma = 1.4, R = 287.05287 J/(kg K):
    340.29 m/s at sea level, 295.07 m/s from 11 km (ISO 2533)."""
    return float(np.sqrt(GAMMA_AIR * _R * isa_temperature(altitude_m)))


def equivalent_airspeed(tas_m_s, density_kg_m3):
    """EAS = TAS sqrt(rho / rho_0), rho_0 = 1.225 kg/m^3 (m/s)."""
    return np.asarray(tas_m_s, dtype=float) * np.sqrt(np.asarray(density_kg_m3, dtype=float) / RHO0)


def isa_density(altitude_m: float) -> float:
    """Air density of the International Standard Atmosphere (ISO 2533:1975;
    ICAO Doc 7488), kg/m^3, at geopotential altitude 0-20 km: troposphere with
    T = 288.15 K - 0.0065 K/m h, then the isothermal layer at 216.65 K;
    p from the hydrostatic equation, rho = p / (R T), R = 287.05287 J/(kg K).
    1.2250 kg/m^3 at sea level, 0.36392 at 11 km."""
    h = float(altitude_m)
    if not (np.isfinite(h) and -1000.0 <= h <= _H2):
        raise ModelError(f"ISA: altitude {altitude_m} m outside -1,000..20,000 m")
    if h <= _H1:
        T = _T0 + _L0 * h
        p = _P0 * (T / _T0) ** (-_G0 / (_R * _L0))
    else:
        T = _T1
        p = _P1 * np.exp(-_G0 * (h - _H1) / (_R * _T1))
    return float(p / (_R * T))
