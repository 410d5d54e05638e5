"""A task as it travels to a worker (pickle, as loky and Dask send it): every field
comes back exactly, and a batch costs about what its information is (each store code in
one byte, each config ID in the 8 bytes of its 16 hex digits), not int64 codes and
Python strings.  The IDs are made by sweep.loadings.space.config_id, as the enumerator's
are; anything that is not such an ID travels as it is."""

import pickle

import numpy as np
import pytest

from sweep.loadings.space import config_id
from sweep.runner.tasks import SolveSettings, Task

STATIONS = ("tip", "outboard", "midwing", "inboard")
SETTINGS = SolveSettings("databases/x.h5", "0" * 64, 15, None, 0.9)


def task(codes: np.ndarray, ids: tuple, **kw) -> Task:
    return Task(SETTINGS, "symmetric", 7, codes, ids, {"frequencies": "/r/p.parquet"}, "/r/b.json", **kw)


def batch(n: int, choices: int = 57, seed: int = 0) -> tuple[np.ndarray, tuple[str, ...]]:
    codes = np.random.default_rng(seed).integers(0, choices, (n, len(STATIONS)))
    ids = tuple(config_id({s: f"store{c}" for s, c in zip(STATIONS, row, strict=True) if c}) for row in codes)
    return codes, ids


def same(a: Task, b: Task) -> None:
    assert a.codes.dtype == b.codes.dtype and a.codes.shape == b.codes.shape
    assert np.array_equal(a.codes, b.codes)
    for name in ("settings", "case", "batch", "config_ids", "parts", "receipt", "mirrored", "copies"):
        assert getattr(a, name) == getattr(b, name), name
        assert all(type(x) is str for x in a.config_ids)
    assert (a.solve is None) == (b.solve is None)
    if a.solve is not None:
        assert a.solve.dtype == b.solve.dtype and np.array_equal(a.solve, b.solve)


def test_a_batch_comes_back_exactly_and_costs_its_information():
    n = 8192  # cluster-1e7's batch
    codes, ids = batch(n)
    solve = np.ones(n, bool)
    solve[::5] = False
    t = task(codes, ids, solve=solve, mirrored=ids[::5], copies=tuple(zip(ids[1:40:2], ids[2:41:2], strict=True)))
    wire = pickle.dumps(t, protocol=5)
    same(pickle.loads(wire), t)
    # the information: 4 codes of one byte and an 8-byte ID per loading, the mirrored and
    # copied IDs at 8 bytes, the solve mask at one byte; 2 kB for the rest of the task
    info = n * (len(STATIONS) + 8) + len(t.mirrored) * 8 + len(t.copies) * 16 + n
    assert len(wire) <= info + 2048, (len(wire), info)
    # what the same fields cost as they are: int64 codes and a tuple of str
    plain = pickle.dumps((codes, ids, solve, t.mirrored, t.copies), protocol=5)
    assert len(plain) > 3.5 * len(wire)


@pytest.mark.parametrize(
    "ids",
    [
        ("a", "b"),  # not 16 digits
        ("0123456789ABCDEF", "0123456789abcdef"),  # upper case would come back lower case
        ("0123456789abcde ", "0123456789abcdef"),  # bytes.fromhex skips the space
        ("0123456789abcdeg", "0123456789abcdef"),  # not hex
        (),
    ],
)
def test_ids_that_are_not_config_ids_travel_as_they_are(ids):
    codes = np.zeros((len(ids), 4), dtype=np.int64)
    t = task(codes, ids, mirrored=ids[:1])
    same(pickle.loads(pickle.dumps(t)), t)


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.uint16, np.intp])
@pytest.mark.parametrize("top", [1, 255, 256, 70_000])
def test_codes_of_any_range_and_type_come_back_in_their_type(dtype, top):
    codes, ids = batch(50, seed=top)
    codes = codes.astype(dtype)
    codes[0, 0] = top if top <= np.iinfo(dtype).max else np.iinfo(dtype).max
    t = task(codes, ids)
    same(pickle.loads(pickle.dumps(t)), t)


def test_negative_codes_travel_as_they_are():
    codes, ids = batch(10)
    codes[3, 2] = -1
    t = task(codes, ids)
    same(pickle.loads(pickle.dumps(t)), t)
