"""Where a loading's flutter time goes (``make bench``, part ``flutter-profile``).

The fast path of one flight condition (:func:`sweep.flutter.aero.gaf.transform_stack`, then
:func:`sweep.flutter.batch.solve_pk_batch`) on random admissible loadings of a config with
[flutter], in this process (BLAS pinned to one thread), each part timed by wrapping the
module's own functions (nothing is re-implemented).  A part's time is *exclusive*: the time
inside its function less the time of the wrapped functions it calls, so the parts add up to
the whole.  Beside it, in the same repeats, the same loadings' batched coupling with shapes
and labels (the modes that the flutter solution starts from), the figure the flutter is
compared with (issue 27: one condition's flutter no dearer than the modes).
"""

from __future__ import annotations

import statistics
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

__all__ = ["FLUTTER_PARTS", "flutter_profile", "flutter_profile_markdown"]

#: (key, module attribute path, what it is), in the order of the table
FLUTTER_PARTS = (
    ("gaf", "gaf.transform_stack", "Q_c = X_A^T Q_FM X_A for the stack, every k"),
    ("interp", "batch._Interp.values", "Q_R(k), Q_I(k)/k of every root from the k splines"),
    ("newton", "batch.newton_roots", "Newton steps, compiled (Q(k), T, the n x n complex solve, updates)"),
    ("newton_call", "batch._Solver.newton", "the rest of the Newton calls (arguments, results, lower half-plane)"),
    ("eig", "batch._Solver.eig", "companion-matrix eigensolutions (start, fallback, close roots)"),
    ("track", "batch._Solver.eig_track", "the rest of the eigensolution steps (MAC choice, k updates)"),
    ("speed_eig", "batch._speed_eig", "the rest of the per-speed eigensolution of clashing roots"),
    ("rigid", "batch._rigid_starts", "the rest of the rigid roots' start (condensed rigid family, the loop's rule)"),
    ("rigid_qz", "batch._OneProblem.eig", "QZ eigensolutions of the rigid starts left to the loop's own function"),
    ("crossings", "batch._crossings", "the rest of the crossings' search and refinement"),
    ("rest", "", "the rest of solve_pk_batch (prediction, clash checks, damping, curves)"),
)


@contextmanager
def _exclusive(totals: dict[str, float]) -> Iterator[None]:
    """Wrap every part's function so that each call adds its exclusive time to ``totals``."""
    from sweep.flutter import batch
    from sweep.flutter.aero import gaf

    roots = {"gaf": gaf, "batch": batch}
    stack: list[float] = []  # the child time of each open call
    saved: list[tuple[object, str, object]] = []

    def wrap(key: str, fn: Callable) -> Callable:
        def timed(*args, **kwargs):
            stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = time.perf_counter() - t0
                children = stack.pop()
                totals[key] += spent - children
                if stack:
                    stack[-1] += spent

        return timed

    for key, path, _ in FLUTTER_PARTS:
        if not path:
            continue
        head, *mid, name = path.split(".")
        owner: object = roots[head]
        for part in mid:
            owner = getattr(owner, part)
        original = owner.__dict__[name]
        saved.append((owner, name, original))
        fn = original.__func__ if isinstance(original, staticmethod) else original
        wrapped = wrap(key, fn)
        setattr(owner, name, staticmethod(wrapped) if isinstance(original, staticmethod) else wrapped)
    try:
        yield
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)


def flutter_profile(
    config: str, loadings: int = 240, repeats: int = 3, case: str = "symmetric", seed: int = 11
) -> dict:
    """Per-loading seconds of each part of one condition's fast path (exclusive, medians of
    ``repeats``), the whole fast path, and the same loadings' batched coupling, side by side."""
    from sweep.bench.suite import flutter_stack
    from sweep.flutter import batch
    from sweep.flutter.aero import gaf

    cfg, spec, db, table, cond, cp, codes, couple = flutter_stack(config, loadings, case, seed)
    m = int(spec.modes)

    modes = couple()
    assert modes.X is not None
    good = np.nonzero(modes.ok)[0]
    omega = 2.0 * np.pi * np.asarray(modes.frequency_hz[good, :m], dtype=float)
    XA = np.asarray(modes.X[good, : cp.n, :m], dtype=float)
    Q = table.at_mach(cond.mach)
    B = good.size

    def fast():
        Qc = gaf.transform_stack(Q, XA)
        return batch.solve_pk_batch(
            omega, table.ks, Qc, table.c_ref, cond.density_kg_m3, spec.speeds, spec.structural_damping
        )

    warm = fast()  # warm-up (and, in a process with a fresh disk cache, numba's compilation)
    per: dict[str, list[float]] = defaultdict(list)
    whole: list[float] = []
    coupling: list[float] = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        couple()
        coupling.append((time.perf_counter() - t0) / codes.shape[0])
        totals: dict[str, float] = defaultdict(float)
        with _exclusive(totals):
            t0 = time.perf_counter()
            fast()
            spent = time.perf_counter() - t0
        whole.append(spent / B)
        inside = sum(totals.values())
        totals["rest"] += spent - inside
        for key, _, _ in FLUTTER_PARTS:
            per[key].append(totals[key] / B)
    t_fast = statistics.median(whole)
    t_couple = statistics.median(coupling)
    return {
        "config": config,
        "case": case,
        "condition": cond.name,
        "loadings": B,
        "modes": m,
        "speeds": int(np.asarray(spec.speeds).size),
        "ks": int(table.ks.size),
        "repeats": repeats,
        "parts": {key: statistics.median(v) for key, v in per.items()},
        "fast_s": t_fast,
        "coupling_s": t_couple,
        "fast_over_coupling": statistics.median([f / c for f, c in zip(whole, coupling)]),
        "newton_steps": warm.newton_steps / B,
        "eigensolutions": warm.eigensolutions / B,
    }


def flutter_profile_markdown(res: dict, command: str, commit: str, host: str, load: tuple[float, float]) -> str:
    """The BENCHMARKS.md section of :func:`flutter_profile`'s figures."""
    lines = [
        "## Where a loading's flutter time goes",
        "",
        f"Command: `{command}` at commit {commit} on {host}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
        f"load average (1 min) {load[0]:.1f} before, {load[1]:.1f} after.",
        "",
        f"{res['config']}, case {res['case']}, condition {res['condition']}: {res['loadings']} random admissible "
        f"loadings, {res['modes']} flutter modes, {res['speeds']} speeds, {res['ks']} reduced frequencies; "
        "one process, "
        f"BLAS on one thread; each part's exclusive time per loading (its function less the parts it calls), "
        f"medians of {res['repeats']} repeats (sweep/bench/flutter_profile.py).",
        "",
        "| part | per loading | share |",
        "|---|---|---|",
    ]
    total = sum(res["parts"].values())
    for key, _, what in FLUTTER_PARTS:
        t = res["parts"][key]
        lines.append(f"| {what} | {t * 1e3:.3f} ms | {t / total * 100:.0f} % |")
    lines += [
        f"| **fast path, one condition** | **{res['fast_s'] * 1e3:.3f} ms** | |",
        "| batched coupling of the same loadings with shapes and labels, same repeats "
        f"| {res['coupling_s'] * 1e3:.3f} ms | |",
        "| **flutter of one condition / modes** (median of the repeats' ratios) "
        f"| **{res['fast_over_coupling']:.2f}** | |",
        "",
        f"Per loading: {res.get('newton_steps', float('nan')):.0f} Newton steps (n x n complex solves) and "
        f"{res.get('eigensolutions', float('nan')):.2f} companion-matrix eigensolutions.",
        "",
    ]
    return "\n".join(lines)
