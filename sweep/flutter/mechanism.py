"""What flutters, in words, and how damped the roots are below the limit speed.

**Mechanism.** A loading's p-k problem is written in its mass-normalised coupled modes
(X^T M_c X = I, :mod:`sweep.flutter.coupled`), so the flutter eigenvector q (complex, in
those coordinates) splits the motion's kinetic energy exactly by mode:

    x^H M_c x = q^H X^T M_c X q = sum_i |q_i|^2,   share_i = |q_i|^2 / sum_j |q_j|^2.

Each coupled mode is named as frequencies.parquet names it (:class:`ModeIdentity`: its
label, else its candidate reference, a clean aircraft mode or a store's clamped mode, with
the candidate's MAC, :meth:`sweep.modes.coupling.Coupler.solve_batch`).  The flutter motion's
store kinetic-energy share is taken as sum_i share_i e_i, e_i the store share of mode i's
own kinetic energy (the cross terms between modes in the stores' part of M_c are
neglected); its dominant station is that of the participating mode with the largest
share_i e_i, and the store is the one the loading carries there.

**Damping below V_L.** For an envelope altitude (matched solution) the roots' damping up
to the limit speed V_L: the least-damped elastic root the air loads (rigid-body roots, and
modes whose damping stays within 1e-6 of the still-air value, excluded) and the
*critical* roots, those whose damping falls by more than ``critical_rise_g`` between the
lowest speed solved and some speed up to V_L (the air drives them toward instability), or
that cross zero in the range.  With structural damping g_s applied as (1 + i g_s) K an
elastic root in still air has p = i omega sqrt(1 + i g_s), so g = 2 Re(p) / Im(p) =
-2 tan(arctan(g_s) / 2) (about -g_s): a mode the air does not load keeps that value.
Damping values are given as the damping coefficient, -g of the V-g curves (positive: damped),
as MIL-A-8870C states its requirement (g >= 0.03).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sweep.flutter.pk import NEUTRAL_G, RIGID_W, FlutterCurves

__all__ = ["DampingSummary", "ModeIdentity", "damping_below", "mechanism", "still_air_g"]

#: a mode takes part in a mechanism when its share of the flutter eigenvector is at least this
MIN_SHARE = 0.05
#: ... and the named participants stop once they hold this much of it
NAMED_SHARE = 0.9
#: two participants of at least this share each make a coalescence (else a single-mode instability)
COALESCENCE_SHARE = 0.10


@dataclass(frozen=True)
class ModeIdentity:
    """What each coupled mode of one loading resembles (per mode, as in frequencies.parquet).

    label : its label (None: not identified)
    candidate : the reference it resembles most (None: none), e.g. "midwing gbu31 pitch"
    candidate_mac : that reference's MAC (NaN: none)
    store_energy : share of the mode's kinetic energy in the stores, 0..1
    station : the station whose store holds most of it (None: no store)
    store : the store the loading carries there (None: no store)
    """

    label: tuple
    candidate: tuple
    candidate_mac: tuple
    store_energy: tuple
    station: tuple
    store: tuple


def _name(ident: ModeIdentity | None, i: int) -> tuple[str, float | None]:
    """(text, MAC) naming mode i: its label, else "mode N ~ <candidate>" with the candidate's MAC."""
    if ident is None:
        return f"mode {i + 1}", None
    mac = ident.candidate_mac[i]
    mac = None if mac is None or not math.isfinite(mac) else float(mac)
    if ident.label[i] is not None:
        return str(ident.label[i]), mac
    if ident.candidate[i] is not None:
        return f"mode {i + 1} ~ {ident.candidate[i]}", mac
    return f"mode {i + 1}", None


def numpy_sum(values: list[float]) -> float:
    """sum(values) in NumPy's order for a float64 array (``np.add.reduce``'s pairwise
    summation: below 8 terms one after another from 0.0; up to 128, eight running sums
    combined pairwise, then the remainder; above, the two halves, split at a multiple of
    8, each so summed), so that it equals ``float(np.sum(np.array(values)))`` bit for bit
    without the cost of a NumPy call on a few numbers (tests/test_flutter_mechanism.py)."""
    n = len(values)
    if n < 8:
        r = 0.0
        for x in values:
            r += x
        return r
    if n > 128:
        h = n // 2
        h -= h % 8
        return numpy_sum(values[:h]) + numpy_sum(values[h:])
    acc = list(values[:8])
    i, stop = 8, n - n % 8
    while i < stop:
        for j in range(8):
            acc[j] += values[i + j]
        i += 8
    r = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    while i < n:
        r += values[i]
        i += 1
    return r


def mechanism(vector, ident: ModeIdentity | None, frequency_hz: float | None, what: str = "coalescence") -> dict:
    """The mechanism columns of one flutter eigenvector ``vector`` (n,) in the loading's
    coupled modes (module docstring): ``mechanism`` (text), ``mechanism_modes`` (1-based),
    ``mechanism_shares`` (% of the eigenvector), ``mechanism_resembles`` (their names),
    ``mechanism_macs`` (the candidates' MAC; NaN: none), ``store_energy_percent``,
    ``dominant_station``, ``dominant_store``.  ``what``: the word for a multi-mode
    mechanism ("coalescence" at a crossing; "least damped" for a root at V_L).

    Called once per loading and condition, on a handful of modes: after the one NumPy
    step |q|^2 the shares are Python floats, and their sums :func:`numpy_sum`, NumPy's own
    summation order, so the columns are bit for bit those of NumPy's reductions."""
    q = np.asarray(vector, dtype=complex)
    if q.size == 0:
        return empty_mechanism()
    e = (np.abs(q) ** 2).tolist()
    tot = numpy_sum(e)
    if not math.isfinite(tot) or tot <= 0:
        return empty_mechanism()
    share = [x / tot for x in e]
    order = sorted(range(len(share)), key=lambda i: -share[i])  # stable, largest share first
    picked: list[int] = []
    cum = 0.0
    for i in order:
        if share[i] < MIN_SHARE or (picked and cum >= NAMED_SHARE):
            break
        picked.append(i)
        cum += share[i]
    if not picked:
        picked = [order[0]]
    names = [_name(ident, i) for i in picked]
    if ident is not None:
        se = [float(x) if x is not None and math.isfinite(x) else 0.0 for x in ident.store_energy]
        store_share = numpy_sum([a * b for a, b in zip(share, se)])
        weight = [share[i] * se[i] for i in picked]
        top = max(weight)
        j = picked[weight.index(top)]  # the first largest, as np.argmax
        station = ident.station[j] if top > 0 else None
        store = ident.store[j] if station is not None else None
    else:
        store_share, station, store = float("nan"), None, None
    parts = " + ".join(f"{n} ({100 * share[i]:.0f} %)" for (n, _), i in zip(names, picked))
    bits = []
    if math.isfinite(store_share) and store_share >= 0.005:
        bits.append(f"{100 * store_share:.0f} % store energy" + (f" in {station} {store}" if station else ""))
    text = parts + (f" [{', '.join(bits)}]" if bits else "")
    many = sum(1 for i in picked if share[i] >= COALESCENCE_SHARE) >= 2
    if frequency_hz is not None and math.isfinite(frequency_hz):
        if frequency_hz == 0.0 and what == "coalescence":
            text += ", divergence (0 Hz)"
        elif what == "coalescence":
            text += f", {'coalescence' if many else 'single-mode flutter'} at {frequency_hz:.2f} Hz"
        else:
            text += f", {what} at {frequency_hz:.2f} Hz"
    return {
        "mechanism": text,
        "mechanism_modes": [i + 1 for i in picked],
        "mechanism_shares": [100 * share[i] for i in picked],
        "mechanism_resembles": [n for n, _ in names],
        "mechanism_macs": [float("nan") if m is None else m for _, m in names],
        "store_energy_percent": None if not math.isfinite(store_share) else 100 * store_share,
        "dominant_station": station,
        "dominant_store": store,
    }


def empty_mechanism() -> dict:
    return {
        "mechanism": None,
        "mechanism_modes": None,
        "mechanism_shares": None,
        "mechanism_resembles": None,
        "mechanism_macs": None,
        "store_energy_percent": None,
        "dominant_station": None,
        "dominant_store": None,
    }


def still_air_g(structural_damping: float) -> float:
    """g of an elastic root in still air with (1 + i g_s) K: -2 tan(arctan(g_s) / 2)."""
    return float(-2.0 * np.tan(np.arctan(structural_damping) / 2.0))


@dataclass(frozen=True)
class DampingSummary:
    """The roots' damping at speeds up to V_L (module docstring); damping = -g.

    min_damping, min_damping_root (0-based), min_damping_speed_m_s : the least-damped
        elastic root there; min_damping_vector : its eigenvector at the speed point nearest
        below (None without kept vectors); min_damping_frequency_hz
    critical_damping, critical_root : the least damping among the critical roots (None: none)
    """

    min_damping: float | None
    min_damping_root: int | None
    min_damping_speed_m_s: float | None
    min_damping_frequency_hz: float | None
    min_damping_vector: np.ndarray | None
    critical_damping: float | None
    critical_root: int | None


def damping_below(
    curves: FlutterCurves, omega: np.ndarray, v_limit: float, structural_damping: float, critical_rise_g: float
) -> DampingSummary:
    """The damping of ``curves``' roots at the speed points up to ``v_limit`` (m/s TAS) and at
    ``v_limit`` itself (g interpolated linearly between the speed points); ``omega`` the
    in-vacuo frequencies (rad/s; the rigid-body roots, omega = 0, are not looked at)."""
    V = np.asarray(curves.speeds, dtype=float)
    G = np.asarray(curves.damping, dtype=float)
    w = np.asarray(omega, dtype=float)
    elastic = np.nonzero(w > RIGID_W * max(float(w.max()) if w.size else 0.0, 1.0))[0]
    below = np.nonzero(V <= v_limit)[0]
    if elastic.size == 0 or below.size == 0:
        return DampingSummary(None, None, None, None, None, None, None)
    Gb = G[below][:, elastic]
    Vb = V[below]
    if below[-1] + 1 < V.size and Vb[-1] < v_limit:  # the limit speed itself
        i = int(below[-1])
        t = (v_limit - V[i]) / (V[i + 1] - V[i])
        Gb = np.vstack([Gb, (1 - t) * G[i, elastic] + t * G[i + 1, elastic]])
        Vb = np.append(Vb, v_limit)
    gmax = Gb.max(axis=0)  # per elastic root, its least damping up to V_L
    g0 = still_air_g(structural_damping)
    # the least-damped root among those the air loads (a mode it does not touch keeps g0 exactly)
    loaded = np.abs(Gb - g0).max(axis=0) > NEUTRAL_G
    if not loaded.any():
        return DampingSummary(None, None, None, None, None, None, None)
    j = int(np.argmax(np.where(loaded, gmax, -np.inf)))
    root = int(elastic[j])
    at = int(np.argmax(Gb[:, j]))
    pt = int(below[min(at, below.size - 1)])
    vec = curves.vectors[pt, :, root] if curves.vectors.shape[-1] else None
    crossing_roots = {c.root for c in curves.crossings}
    rise = gmax - G[0, elastic]  # how much damping each root loses between the lowest speed and V_L
    crit = [a for a, r in enumerate(elastic) if rise[a] > critical_rise_g or int(r) in crossing_roots]
    cd, cr = None, None
    if crit:
        a = max(crit, key=lambda a: gmax[a])
        cd, cr = float(-gmax[a]), int(elastic[a])
    return DampingSummary(
        float(-gmax[j]),
        root,
        float(Vb[at]),
        float(curves.frequency_hz[pt, root]),
        vec,
        cd,
        cr,
    )
