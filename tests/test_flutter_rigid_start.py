"""The fast path's rigid start (sweep.flutter.batch._rigid_starts) against the per-loading loop
(sweep.flutter.pk.solve_pk, its own QZ eigensolution of the companion matrix at k = 0 and its
rule for the rigid-body roots, sweep.flutter.pk._rigid_start) on free bodies with elastic modes.

The fast path does not solve the companion matrix: it condenses the elastic coordinates out of
T(p) at k = 0 to second order in p, takes the 2r roots of the rigid family from that r x r
quadratic problem and polishes them by Newton's method on the whole T(p).  That can go wrong
where the elastic modes couple with the rigid ones (the condensation is then only a seed), so the
bodies here have elastic modes coupled to plunge and pitch through the air: a plunge-pitch body
(mass-normalised, K = 0 on the rigid coordinates; optionally a fore-aft coordinate the air does
not act on) under quasi-steady air Q(k) = A + i k D, and three elastic modes at 3, 5 and 8 Hz
coupled to it by seeded random terms.  Without the elastic modes its pitch roots are, with
s = rho c V / 4 and q = rho V^2 / 2 (tests/test_flutter_rigid_roots.py),

    p = (s d11 +/- sqrt(s^2 d11^2 + 4 q a11)) / 2:

for a11 > 0 one real and positive (a divergence), for a11 < 0 an oscillatory damped pair (a
short period).  The plunge displacement is neutral (A's plunge column is zero): p = 0, held.
"""

import numpy as np
import pytest

from sweep.flutter import batch
from sweep.flutter.batch import solve_pk_batch
from sweep.flutter.pk import modal_problem, solve_pk

RHO, CHORD = 1.225, 2.0
KS = np.array([0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.5])
SPEEDS = np.linspace(50.0, 150.0, 11)  # m/s
ELASTIC_HZ = (3.0, 5.0, 8.0)


def body(a11: float, seed: int, fore_aft: bool) -> tuple[np.ndarray, np.ndarray]:
    """(omega (n,), Q (n_k, n, n)) of the body: [fore-aft,] plunge, pitch, three elastic modes."""
    rng = np.random.default_rng(seed)
    nr, ne = (3 if fore_aft else 2), len(ELASTIC_HZ)
    n = nr + ne
    omega = np.concatenate([np.zeros(nr), 2.0 * np.pi * np.array(ELASTIC_HZ)])
    h, a = nr - 2, nr - 1  # plunge, pitch (a fore-aft coordinate, index 0, has no air at all)
    el = np.arange(nr, n)
    A = np.zeros((n, n))
    D = np.zeros((n, n))
    A[h, a], A[a, a] = -0.5, a11
    D[h, h], D[a, a] = -0.5, -0.1
    A[np.ix_(el, el)] = 0.01 * rng.normal(size=(ne, ne))
    A[np.ix_([h, a], el)] = 0.01 * rng.normal(size=(2, ne))
    A[np.ix_(el, [a])] = 0.01 * rng.normal(size=(ne, 1))  # the plunge column stays zero: plunge is neutral
    D[np.ix_(el, el)] = -0.2 * np.eye(ne) + 0.005 * rng.normal(size=(ne, ne))
    D[np.ix_([h, a], el)] = 0.005 * rng.normal(size=(2, ne))
    D[np.ix_(el, [h, a])] = 0.005 * rng.normal(size=(ne, 2))
    return omega, A[None] + 1j * KS[:, None, None] * D[None]


def companion_eigenvalues(omega, Q, V: float) -> np.ndarray:
    """Every eigenvalue of the p-k companion matrix at speed V (written out independently of sweep):
    Q is linear in k here, Q_R(k) = A and Q_I(k) / k = D at every k, so the p-k roots are those of
    one quadratic eigenproblem, whatever their own k."""
    n = omega.size
    A0, D = Q[0].real, (Q[1].imag - Q[0].imag) / (KS[1] - KS[0])
    T0 = np.diag(omega**2) - 0.5 * RHO * V * V * A0  # Q_R = A for every k
    B = -(RHO * CHORD * V / 4.0) * D  # Q_I(k) / k = D
    M = np.zeros((2 * n, 2 * n))
    M[:n, n:] = np.eye(n)
    M[n:, :n] = -T0
    M[n:, n:] = -B
    return np.linalg.eigvals(M)


@pytest.fixture
def loop_calls(monkeypatch):
    """How many problems the fast path left to the loop's own rigid start (its QZ eigensolution)."""
    calls = []
    original = batch._rigid_start

    def counting(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(batch, "_rigid_start", counting)
    return calls


@pytest.mark.parametrize("fore_aft", [False, True])
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("a11", [2e-3, -1e-2])
def test_condensed_rigid_start_is_the_loops_with_elastic_modes(a11, seed, fore_aft, loop_calls):
    omega, Q = body(a11, seed, fore_aft)
    fast = solve_pk_batch(omega[None], KS, Q[None], CHORD, RHO, SPEEDS)
    assert loop_calls == []  # the condensed rigid family decided: no QZ of the companion matrix
    loop = solve_pk(modal_problem(omega, KS, Q, CHORD), RHO, SPEEDS)
    P = fast.eigenvalues[0]
    nr = 3 if fore_aft else 2
    pitch = nr - 1
    # the neutral plunge (and fore-aft) held at p = 0 at every speed; the pitch root is not
    assert np.all(P[:, : nr - 1] == 0) and np.all(P[:, pitch] != 0)
    # the pitch root at the lowest speed is an eigenvalue of the companion matrix (Q is linear in k,
    # so the p-k root is the quadratic problem's), the one of the closed form's kind
    p0 = P[0, pitch]
    ev = companion_eigenvalues(omega, Q, SPEEDS[0])
    assert np.abs(ev - p0).min() <= 1e-8 * (abs(p0) + 1.0)
    if a11 > 0:  # the divergence: the unstable real root, an "initial" crossing at frequency 0
        assert abs(p0.imag) <= 1e-12 * abs(p0) and p0.real > 0
        assert fast.frequency_hz[0, 0, pitch] == 0.0
        assert [(c.root, c.kind, c.frequency_hz) for c in fast.crossings[0]][:1] == [(pitch, "initial", 0.0)]
    else:  # the short period, oscillatory and damped
        assert p0.imag > 0.1 * abs(p0) and p0.real < 0
    # and root by root the loop's curves and crossings
    scale = np.abs(loop.eigenvalues).max()
    np.testing.assert_allclose(P, loop.eigenvalues, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(fast.damping[0], loop.damping, rtol=0, atol=1e-8)
    mine = [(c.root, c.kind, c.speed_m_s) for c in fast.crossings[0]]
    theirs = [(c.root, c.kind, c.speed_m_s) for c in loop.crossings]
    assert [m[:2] for m in mine] == [t[:2] for t in theirs]
    for m, t in zip(mine, theirs):
        assert m[2] == pytest.approx(t[2], rel=1e-7)


def test_a_stack_of_condensed_and_loop_started_problems_is_the_loops(monkeypatch, loop_calls):
    """Where the condensed start leaves a problem to the loop's own function (a decision within its
    margin), that problem's start comes from the loop's function and the others' from the condensed
    family, each written to its own rows: every problem of the stack equals the loop's solution."""
    original = batch._assign

    def every_other_a_tie(mac, neutral):
        cols, tie = original(mac, neutral)
        return cols, tie | (np.arange(tie.size) % 2 == 1)

    monkeypatch.setattr(batch, "_assign", every_other_a_tie)
    for fa in (False, True):
        group = [body(a11, seed, fa) for a11 in (2e-3, -1e-2) for seed in (1, 2)]
        omega = np.stack([c[0] for c in group])
        Q = np.stack([c[1] for c in group])
        fast = solve_pk_batch(omega, KS, Q, CHORD, RHO, SPEEDS)
        for b in range(omega.shape[0]):
            loop = solve_pk(modal_problem(omega[b], KS, Q[b], CHORD), RHO, SPEEDS)
            scale = np.abs(loop.eigenvalues).max()
            np.testing.assert_allclose(fast.eigenvalues[b], loop.eigenvalues, rtol=0, atol=1e-9 * scale)
            assert [(c.root, c.kind) for c in fast.crossings[b]] == [(c.root, c.kind) for c in loop.crossings]
    assert len(loop_calls) == 4  # half of the eight problems went to the loop's function


# Real roots (sweep.flutter.pk.is_real: |Im p| <= OSCILLATORY |p|).  With structural damping (1 + i g) K no
# root is exactly real: the divergent pitch root of the body takes Im p of about 1e-3 |p| from its coupling
# with the damped elastic modes, below the axis for some seeds and above it for others.  Taken as an
# oscillatory root its g = 2 Re(p) / Im(p) came out in the thousands, and below the axis it was dropped as a
# mirror image, so that the start fell on another root and the divergence went unreported.
@pytest.mark.parametrize("fore_aft", [False, True])
def test_a_divergence_with_structural_damping_is_a_real_root_either_side_of_the_axis(fore_aft):
    g_s = 0.03
    nr = 3 if fore_aft else 2
    pitch = nr - 1
    signs = set()
    for seed in range(4):
        omega, Q = body(2e-3, seed, fore_aft)
        fast = solve_pk_batch(omega[None], KS, Q[None], CHORD, RHO, SPEEDS, g_s)
        loop = solve_pk(modal_problem(omega, KS, Q, CHORD, g_s), RHO, SPEEDS)
        for name, P, G, F, crossings in (
            ("fast", fast.eigenvalues[0], fast.damping[0], fast.frequency_hz[0], fast.crossings[0]),
            ("loop", loop.eigenvalues, loop.damping, loop.frequency_hz, loop.crossings),
        ):
            p0 = P[0, pitch]
            # the unstable real root of the pitch family, an eigenvalue of the companion matrix (with g_s: its
            # K is complex, so written out here with (1 + i g_s) K)
            assert p0.real > 0 and abs(p0.imag) <= 1e-2 * abs(p0), (name, seed, p0)
            n = omega.size
            M = np.zeros((2 * n, 2 * n), dtype=complex)
            M[:n, n:] = np.eye(n)
            M[n:, :n] = -((1 + 1j * g_s) * np.diag(omega**2) - 0.5 * RHO * SPEEDS[0] ** 2 * Q[0].real)
            M[n:, n:] = (RHO * CHORD * SPEEDS[0] / 4.0) * (Q[1].imag - Q[0].imag) / (KS[1] - KS[0])
            assert np.abs(np.linalg.eigvals(M) - p0).min() <= 1e-8 * abs(p0)
            # reported as a real root: frequency 0 and g = Re(p) c / V, not 2 Re(p) / Im(p)
            assert F[0, pitch] == 0.0
            assert G[0, pitch] == pytest.approx(p0.real * CHORD / SPEEDS[0], rel=1e-12)
            assert 0 < G[0, pitch] < 0.1
            # an "initial" crossing of that root at frequency 0 and k = 0: a divergence
            first = crossings[0]
            assert (first.root, first.kind, first.speed_m_s, first.frequency_hz, first.k) == (
                pitch,
                "initial",
                SPEEDS[0],
                0.0,
                0.0,
            )
            signs.add(bool(p0.imag < 0))
        np.testing.assert_allclose(
            fast.eigenvalues[0], loop.eigenvalues, rtol=0, atol=1e-9 * abs(loop.eigenvalues).max()
        )
        assert [(c.root, c.kind) for c in fast.crossings[0]] == [(c.root, c.kind) for c in loop.crossings]
    assert signs == {True, False}  # roots below the axis and above it


def test_an_aeroelastic_divergence_crossing_has_frequency_0_at_the_closed_form_speed():
    """One mode (omega = 10 rad/s) in air with a negative aerodynamic stiffness and strong damping,
    Q = a + i k d (a > 0, d < 0): T(p) = p^2 - (rho c V / 4) d p + omega^2 - (rho V^2 / 2) a, both
    roots real at every speed here, the one nearer 0 crossing it where the stiffness vanishes,
    V_D = sqrt(2 omega^2 / (rho a)) (the static divergence speed): a "hard" crossing of a root real
    on both sides, reported at frequency 0 and k = 0, in the loop and the fast path."""
    w, a, d = 10.0, 0.01, -2.0
    ks = np.array([0.0, 0.1, 0.3, 1.0])
    Q = (a + 1j * d * ks)[:, None, None]
    V = np.linspace(50.0, 200.0, 16)
    v_d = np.sqrt(2.0 * w * w / (RHO * a))
    fast = solve_pk_batch(np.array([[w]]), ks, Q[None], CHORD, RHO, V).crossings[0]
    loop = solve_pk(modal_problem([w], ks, Q, CHORD), RHO, V).crossings
    for crossings in (fast, loop):
        (c,) = crossings
        assert (c.root, c.kind, c.frequency_hz, c.k) == (0, "hard", 0.0, 0.0)
        assert c.speed_m_s == pytest.approx(v_d, rel=1e-9)
