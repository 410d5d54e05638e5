"""Benchmarks (``make bench``): ratios measured side by side in one run.

Coupling section (issue: coupling engine)
    - the batched coupling (Coupler.solve_batch: assembly, eigensolution,
      generalized masses, energies, mode labels) per configuration, on random
      admissible loadings of the built-in fighter;
    - raw LAPACK dsygvd (scipy.linalg.lapack.dsygvd) on exactly the same
      coupled matrices (K_c, M_c of Eq. 18), one call per configuration;
    - the direct full-size solution (assembly + sparse shift-invert for the
      same 15 modes) on a sample of the same configurations.
Medians of several repeats; BLAS pinned to one thread, as in the workers.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.linalg import lapack
from threadpoolctl import threadpool_info, threadpool_limits

__all__ = ["coupling_benchmark", "main"]


def _random_codes(coupler, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    codes = np.empty((count, coupler.S), dtype=np.int64)
    for si, st in enumerate(coupler.stations):
        codes[:, si] = rng.choice(np.array([-1] + coupler.fits[st]), count)
    return codes


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def coupling_benchmark(configs: int = 2000, repeats: int = 5, direct_sample: int = 10, seed: int = 7) -> dict:
    """Per-configuration costs (s) of the batched coupling, dsygvd on the same
    matrices and the direct solution, for the symmetric built-in case."""
    from .coupling import Coupler
    from .direct import assemble_direct, direct_modes
    from .examples.builtin import example_case

    ex = example_case("symmetric")
    cp = Coupler(ex.modes, list(ex.stores))
    codes = _random_codes(cp, configs, seed)
    cp.solve_batch(codes[:64], 15)  # warm-up
    t_coupling = _median_time(lambda: cp.solve_batch(codes, 15), repeats) / configs
    mats = [cp.assemble(c) for c in codes[: min(configs, 1000)]]
    sizes = np.array([M.shape[0] for M, _, _ in mats])
    diagK = [np.diag(K) for _, K, _ in mats]

    def raw():
        for (M, _, _), K in zip(mats, diagK):
            lapack.dsygvd(K, M)

    t_raw = _median_time(raw, repeats) / len(mats)
    names = cp.stations
    stores = cp.stores

    def loading(code):
        return {names[i]: ex.store_models[stores[b].name] for i, b in enumerate(code) if b >= 0}

    def direct():
        for code in codes[:direct_sample]:
            d = assemble_direct(ex.model, list(ex.stations), loading(code), ex.output_dofs)
            direct_modes(d, 15)

    t_direct = _median_time(direct, max(3, repeats // 2)) / direct_sample
    return {
        "configs": configs,
        "repeats": repeats,
        "aircraft_modes": ex.modes.n_modes,
        "model_dofs": ex.model.size,
        "coupled_size_median": int(np.median(sizes)),
        "coupled_size_range": (int(sizes.min()), int(sizes.max())),
        "coupling_s": t_coupling,
        "dsygvd_s": t_raw,
        "direct_s": t_direct,
        "coupling_over_dsygvd": t_coupling / t_raw,
        "direct_over_coupling": t_direct / t_coupling,
    }


def _blas() -> str:
    return ", ".join(f"{i['internal_api']} {i.get('version', '')} ({i['num_threads']} thread)" for i in threadpool_info())


def _markdown(res: dict, command: str) -> str:
    blas = res["blas"]
    return f"""## Coupling engine (one process, BLAS pinned to one thread)

Command: `{command}` on {platform.node()} ({platform.machine()}, Python {platform.python_version()}; {blas}),
{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.  Medians of {res['repeats']} repeats.

Built-in fighter, symmetric case: {res['model_dofs']} free DOFs, n = {res['aircraft_modes']} aircraft modes,
{res['configs']} random admissible loadings; coupled size (n + store modes) median {res['coupled_size_median']},
range {res['coupled_size_range'][0]}-{res['coupled_size_range'][1]}; 15 modes kept per configuration.

| measure | per configuration |
|---|---|
| batched coupling (assembly, eigensolution, generalized masses, energies, labels) | {res['coupling_s'] * 1e3:.3f} ms |
| raw LAPACK dsygvd on the same K_c, M_c | {res['dsygvd_s'] * 1e3:.3f} ms |
| direct full-size solution (assembly + shift-invert, 15 modes), sample of 10 | {res['direct_s'] * 1e3:.1f} ms |
| **coupling / dsygvd** | **{res['coupling_over_dsygvd']:.2f}** |
| **direct / coupling** | **{res['direct_over_coupling']:.0f}** |

The coupling solves Eq. 18 as a standard symmetric eigenproblem after condensing the
rigid-body coordinates (sweep/coupling.py), which is why it can beat the generalized
dsygvd on the same matrices.  The direct solution of this banded stick model is cheap
(sparse LU of a {res['model_dofs']}-DOF band); the ratio grows with the size of a real
aircraft model, while the coupling's cost depends only on n and the store modes.
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sweep.bench", description=__doc__.splitlines()[0])
    p.add_argument("--write", metavar="FILE", help="write the results (Markdown) into FILE, replacing its coupling section")
    p.add_argument("--configs", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args(argv)
    with threadpool_limits(limits=1):
        res = coupling_benchmark(configs=a.configs, repeats=a.repeats)
        res["blas"] = _blas()
    command = "make bench" if a.configs == 2000 and a.repeats == 5 else f"python -m sweep.bench --configs {a.configs} --repeats {a.repeats}"
    text = _markdown(res, command)
    print(text)
    if a.write:
        _replace_section(Path(a.write), "## Coupling engine", text)
    return 0


def _replace_section(path: Path, heading: str, text: str) -> None:
    """Replace the section starting at ``heading`` (up to the next '## ') or append it."""
    old = path.read_text() if path.exists() else "# Benchmarks\n\nMeasured with `make bench`; every figure is a ratio measured side by side in one run.\n\n"
    start = old.find(heading)
    if start < 0:
        new = old.rstrip("\n") + "\n\n" + text
    else:
        nxt = old.find("\n## ", start + len(heading))
        new = old[:start] + text + (old[nxt + 1 :] if nxt >= 0 else "")
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(new)
    tmp.replace(path)


if __name__ == "__main__":
    raise SystemExit(main())
