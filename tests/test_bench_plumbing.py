"""The plumbing of `make bench` (sweep/bench/): which parts run, where their sections go,
the config copy of the end-to-end flutter run.  No timing is measured or asserted here."""

from __future__ import annotations

import tomllib
from collections import defaultdict
from types import SimpleNamespace

import numpy as np
import pytest

from sweep.bench import profile as bench_profile
from sweep.bench import suite as bench
from sweep.modes import coupling

OTHER = (
    "# Benchmarks\n\nintro\n\n## Coupling engine (one process)\n\ncoupling text\n"
    "## Sweep end to end (2 worker processes)\n\nsweep text\n"
)


def test_with_keys_sets_top_level_keys_that_toml_reads_back():
    text = 'name = "x"\ndatabase = "databases/a.toml"\n\n[flutter]\nmodes = 10\nreports = "not-top-level"\n'
    out = bench._with_keys(text, tomllib.loads(text), {"reports": "/tmp/r \\ q", "database": "/abs/a.toml"})
    data = tomllib.loads(out)  # the TOML reader, not the code under test, says what the copy holds
    assert data["reports"] == "/tmp/r \\ q"
    assert data["database"] == "/abs/a.toml"
    assert data["flutter"] == {"modes": 10, "reports": "not-top-level"}  # a table's key of the same name untouched
    assert data["name"] == "x"


def test_flutter_section_replaced_and_other_sections_kept(tmp_path):
    path = tmp_path / "B.md"
    path.write_text(OTHER)
    bench._replace_section(path, "## Flutter\n", "## Flutter\n\nfirst\n\n### sub\n\nmore\n")
    assert path.read_text().startswith(OTHER)  # appended after the existing sections, which stay as they were
    bench._replace_section(path, "## Flutter\n", "## Flutter\n\nsecond\n")
    text = path.read_text()
    assert text.startswith(OTHER)
    assert "first" not in text and "### sub" not in text  # the subsections belong to the replaced section
    assert text.count("## Flutter") == 1 and "second" in text
    # a section replaced in the middle of the file keeps a blank line before the next heading
    path.write_text("# B\n\n## Sweep\n\nold\n\n## Flutter\n\nkept\n")
    bench._replace_section(path, "## Sweep\n", "## Sweep\n\nnew\n")
    assert path.read_text() == "# B\n\n## Sweep\n\nnew\n\n## Flutter\n\nkept\n"


def _canned() -> dict:
    """A flutter result with every key the Markdown reads (arbitrary values)."""
    return dict(
        config="configs/example-fighter.toml",
        case="symmetric",
        condition="M0.8 sea level",
        mach=0.8,
        density_kg_m3=1.225,
        speeds=(100.0, 600.0, 21),
        modes=10,
        coupling_modes=15,
        aircraft_modes=100,
        model_dofs=6495,
        ks=10,
        loadings=4,
        problems=4,
        repeats=1,
        coupling_s=0.003,
        fast_s=0.008,
        loop_s=0.4,
        loop_over_fast=50.0,
        loop_over_fast_cpu=55.0,
        eigensolutions_per_problem=1.0,
        loop_diff_percent=1e-7,
        loop_compared=4,
        loop_one_only=0,
        direct_sample=1,
        direct_solved=1,
        direct_notes=[],
        direct_s=3.0,
        direct_modes_s=0.1,
        direct_gaf_pk_s=2.9,
        fast_total_s=0.011,
        direct_over_fast=270.0,
        direct_diff_percent=0.001,
        direct_compared=1,
        direct_one_only=0,
    )


def test_only_flutter_runs_the_flutter_part_alone(tmp_path, monkeypatch):
    calls = []

    def refuse(*a, **k):
        raise AssertionError("a part not asked for was run")

    def fake(config, loadings, direct_sample, repeats):
        calls.append((config, loadings, direct_sample, repeats))
        return _canned()

    monkeypatch.setattr(bench, "coupling_benchmark", refuse)
    monkeypatch.setattr(bench, "sweep_benchmark", refuse)
    monkeypatch.setattr(bench, "flutter_sweep_benchmark", refuse)
    monkeypatch.setattr(bench, "flutter_benchmark", fake)
    path = tmp_path / "B.md"
    path.write_text(OTHER)
    argv = ["--only", "flutter", "--flutter-loadings", "4", "--flutter-direct", "1", "--flutter-e2e", "no"]
    assert bench.main(argv + ["--flutter-repeats", "1", "--write", str(path)]) == 0
    assert calls == [("configs/example-fighter.toml", 4, 1, 1)]
    text = path.read_text()
    assert text.startswith(OTHER)
    flutter = text[text.index("## Flutter") :]
    assert "python -m sweep.bench --only flutter" in flutter  # the command that measured it
    assert "### End to end" not in flutter  # --flutter-e2e no


def test_unknown_part_is_refused():
    with pytest.raises(SystemExit):
        bench.main(["--only", "everything"])


def test_speed_difference_counts_one_sided_crossings():
    c = SimpleNamespace
    worst, compared, one_only = bench._speed_difference(
        [c(speed_m_s=101.0), None, c(speed_m_s=200.0), c(speed_m_s=300.0)],
        [c(speed_m_s=100.0), None, None, c(speed_m_s=300.0)],
    )
    assert worst == pytest.approx(1.0, rel=1e-12)  # 101 / 100 - 1 = 1 %
    assert (compared, one_only) == (2, 1)


def test_profile_wrappers_clock_each_part_and_leave_the_coupling_as_it_was(sym_coupler):
    codes = bench._random_codes(sym_coupler, 48, seed=3)
    before = sym_coupler.solve_batch(codes, 15)
    originals = (coupling.Coupler._compact, coupling.Coupler._postprocess, coupling._condensed_eigh)
    totals: dict[str, float] = {"assembly": 0.0, "eigensolution": 0.0, "post": 0.0, "labels": 0.0}
    with bench_profile._timed(totals):
        during = sym_coupler.solve_batch(codes, 15)
    assert all(v > 0.0 for v in totals.values())  # every wrapped part was called and clocked
    assert totals["labels"] < totals["post"]  # the label assignment runs inside the recovery
    assert (coupling.Coupler._compact, coupling.Coupler._postprocess, coupling._condensed_eigh) == originals
    np.testing.assert_array_equal(during.frequency_hz, before.frequency_hz)
    np.testing.assert_array_equal(during.label, before.label)


def test_profile_section_reads_every_part():
    per = {k: 1e-5 * (i + 1) for i, (k, _) in enumerate(bench_profile.PROFILE_PARTS)}
    res = dict(
        config="configs/bench-1e4.toml",
        case="symmetric",
        configurations=2048,
        batch_size=1024,
        repeats=1,
        modes=15,
        per_configuration_s=per,
        worker_s=sum(per.values()),
        dsygvd_s=3e-4,
        sweep=dict(
            jobs=2,
            solved=9823,
            sweep_solve_rate=2500.0,
            raw_rate=5000.0,
            ratio=0.5,
            worker_busy_s=6.0,
            solve_s=4.0,
            repeats=3,
        ),
    )
    text = bench_profile.profile_markdown(res, "make bench", "abc1234", "vm")
    assert text.startswith("## Where a configuration's time goes")
    for _, what in bench_profile.PROFILE_PARTS:
        assert what in text
    assert "| of which outside the tasks" in text and "**0.50**" in text


class _Space:
    """A loading space of n loadings of one station, option i for loading i."""

    def __init__(self, n):
        self.n = n

    def count(self):
        return self.n

    def iter_batches(self, size):
        for i in range(0, self.n, size):
            yield np.arange(i, min(i + size, self.n)).reshape(-1, 1)

    def config_ids(self, batch):
        return [f"id{int(i)}" for i in batch[:, 0]]


@pytest.mark.parametrize("n, count", [(200_000, 4000), (9823, 4000), (50, 4000)])
def test_space_sample_spreads_over_the_whole_space(n, count):
    prep = SimpleNamespace(space=_Space(n), encode=lambda b: b * 10)
    ids, codes = bench.space_sample(prep, count)
    idx = codes[:, 0] // 10
    stride = max(1, n // count)
    np.testing.assert_array_equal(idx, np.arange(0, n, stride))  # every k-th, across batch boundaries
    assert ids == [f"id{i}" for i in idx]
    assert min(n, count) <= len(ids) < 2 * count and idx[-1] >= n - 2 * stride  # reaches the end of the space


def test_flutter_profile_wrappers_clock_the_parts_and_leave_the_solver_as_it_was():
    """The flutter profile's exclusive timers on the typical section's p-k (tests/test_flutter_theodorsen):
    the same crossings with and without them, every wrapped function put back, and exclusive
    parts that add up to no more than the wall time of the call."""
    import time

    from sweep.bench import flutter_profile
    from sweep.flutter import batch
    from sweep.flutter.aero import gaf

    from .test_flutter_batch import mass_normalised
    from .test_flutter_theodorsen import RHO, SIGMA, W_ALPHA, B, section_problem

    prob = section_problem(SIGMA)
    omega, Q = mass_normalised(prob)
    V = np.linspace(0.5, 1.5, 21) * 2.2 * B * W_ALPHA
    before = batch.solve_pk_batch(omega[None], prob.ks, Q[None], prob.c_ref, RHO, V)
    parts = lambda: (batch.newton_roots, batch._Solver.newton, batch._Solver.eig, gaf.transform_stack, batch._crossings)
    originals = parts()
    totals: dict[str, float] = defaultdict(float)
    with flutter_profile._exclusive(totals):
        t0 = time.perf_counter()
        during = batch.solve_pk_batch(omega[None], prob.ks, Q[None], prob.c_ref, RHO, V)
        wall = time.perf_counter() - t0
    assert parts() == originals
    assert totals["newton"] > 0 and totals["newton_call"] > 0
    assert sum(totals.values()) <= wall
    assert during.crossings[0][0].speed_m_s == before.crossings[0][0].speed_m_s
