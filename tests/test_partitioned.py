"""Partitioned result tables (issue 27): above ``[run] partition_above`` the per-
configuration tables are folders of Parquet files, one per (case, batch), with a manifest.

The reference is the same config's run into one merged file (the established path):
the folder must hold the same rows, read by pandas and by pyarrow.dataset alike; a file
deleted from it, another copied into it, or its manifest changed must be caught by the
verification before a reader trusts it (a copied file would otherwise be read twice);
and a resumed run must write byte for byte the folder of an uninterrupted one."""

import hashlib
import json
import shutil
from pathlib import Path

import pandas as pd
import pyarrow.dataset as ds
import pytest

from sweep.errors import DamagedTableError
from sweep.inputs.config import load_config
from sweep.io.dataset import MANIFEST, DatasetError, read_matching, read_schema, verify
from sweep.runner.pipeline import run

from .test_engine import canonical, write_config

BATCH = 16  # 13 batches per case


def quiet(*_):
    pass


def partitioned_config(folder: Path, name: str, above: int = 0):
    p = write_config(folder, name, jobs=1, batch=BATCH)
    p.write_text(p.read_text() + f"partition_above = {above}\n")
    return load_config(p)


def files(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative path -> SHA-256)."""
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(merged-file config, partitioned config), both run once uninterrupted."""
    one = load_config(write_config(tmp_path_factory.mktemp("merged"), "small", jobs=1, batch=BATCH))
    run(one, progress=False, announce=quiet)
    part = partitioned_config(tmp_path_factory.mktemp("partitioned"), "small")
    run(part, progress=False, announce=quiet)
    return one, part


def test_the_folder_holds_the_merged_files_rows_and_readers_read_it(runs):
    one, part = runs
    merged, folder = one.out_dir / "frequencies.parquet", part.out_dir / "frequencies.parquet"
    assert merged.is_file() and folder.is_dir()
    info = json.loads((part.out_dir / "run.json").read_text())
    n_conf = info["configurations"]
    batches = -(-n_conf // BATCH)
    data = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.parquet"))
    assert data == sorted(f"{c}/part-{b:06d}.parquet" for c in ("symmetric", "antisymmetric") for b in range(batches))
    # pandas on the folder: the merged file's rows, value for value (order aside: by case, then batch)
    pd.testing.assert_frame_equal(
        canonical(pd.read_parquet(folder)), canonical(pd.read_parquet(merged)), check_exact=True
    )
    # pyarrow.dataset: the same count, each (configuration, case, mode) once, against configurations.parquet
    t = ds.dataset(folder, format="parquet").to_table(columns=["config_id", "case", "mode"]).to_pandas()
    conf = pd.read_parquet(part.out_dir / "configurations.parquet")
    assert len(t) == info["frequency_rows"] == len(conf) * 2 * 12
    assert not t.astype(str).duplicated().any()
    assert set(t.config_id.astype(str)) == set(conf.config_id)
    # run.json: the files' bytes, their number and the manifest's SHA-256
    entry = info["tables"]["frequencies.parquet"]
    assert entry["files"] == 2 * batches
    assert entry["sha256"] == hashlib.sha256((folder / MANIFEST).read_bytes()).hexdigest()
    assert entry["bytes"] == sum(p.stat().st_size for p in folder.rglob("*.parquet"))
    assert info["tables"]["configurations.parquet"].get("files") is None  # one file: below any size


def test_the_folder_adopts_the_verified_parts_without_rewriting_them(runs):
    """Each file of the folder is its batch's part as the worker wrote it (the receipt's
    size and SHA-256), linked, not encoded again: the merge of a 10^7-loading run does no
    Parquet writing of its own."""
    _, part = runs
    folder, parts = part.out_dir / "frequencies.parquet", part.out_dir / "parts"
    entries = json.loads((folder / MANIFEST).read_text())["files"]
    assert entries
    for e in entries:
        receipt = json.loads((parts / e["case"] / f"batch-{e['batch']:06d}.json").read_text())
        src = parts / e["case"] / receipt["parts"]["frequencies"]["file"]
        dest = folder / e["file"]
        assert hashlib.sha256(dest.read_bytes()).hexdigest() == receipt["parts"]["frequencies"]["sha256"] == e["sha256"]
        assert dest.stat().st_ino == src.stat().st_ino  # the same file (a hard link), not a copy


def test_a_deleted_copied_or_changed_file_is_caught(runs, tmp_path):
    _, part = runs
    clean = part.out_dir / "frequencies.parquet"
    sha = json.loads((part.out_dir / "run.json").read_text())["tables"]["frequencies.parquet"]["sha256"]
    assert verify(clean, sha).files == len(list(clean.rglob("*.parquet")))

    def copy() -> Path:
        d = tmp_path / "t" / "frequencies.parquet"
        shutil.rmtree(d.parent, ignore_errors=True)
        shutil.copytree(clean, d)
        return d

    d = copy()  # a part deleted
    (d / "symmetric" / "part-000003.parquet").unlink()
    with pytest.raises(DatasetError, match=r"symmetric/part-000003\.parquet: missing"):
        verify(d, sha)

    d = copy()  # a part written twice: a dataset reader reads both copies
    shutil.copy(d / "antisymmetric" / "part-000002.parquet", d / "antisymmetric" / "part-000002 (copy).parquet")
    f = pd.read_parquet(d, columns=["config_id", "case", "mode"]).astype(str)
    assert f.duplicated().sum() == BATCH * 12  # what the check prevents
    with pytest.raises(DatasetError, match=r"part-000002 \(copy\)\.parquet: not in _manifest\.json"):
        verify(d, sha)

    d = copy()  # one part replaced by another batch's
    shutil.copy(d / "symmetric" / "part-000001.parquet", d / "symmetric" / "part-000004.parquet")
    with pytest.raises(DatasetError, match=r"part-000004\.parquet: not the file its manifest records"):
        verify(d, sha)

    d = copy()  # the part and its manifest entry both removed: the batch is missing
    m = json.loads((d / MANIFEST).read_text())
    m["files"] = [e for e in m["files"] if e["file"] != "symmetric/part-000005.parquet"]
    (d / "symmetric" / "part-000005.parquet").unlink()
    (d / MANIFEST).write_text(json.dumps(m))
    with pytest.raises(DatasetError, match="symmetric batch 5 is missing"):
        verify(d)
    with pytest.raises(DatasetError, match="run.json records"):  # and the manifest is not run.json's
        verify(d, sha)

    d = copy()  # the manifest lists a batch twice
    m = json.loads((d / MANIFEST).read_text())
    m["files"].append(dict(m["files"][0]))
    (d / MANIFEST).write_text(json.dumps(m))
    with pytest.raises(DatasetError, match="twice"):
        verify(d)


def test_a_part_that_is_not_parquet_is_named_by_the_reader(runs, tmp_path):
    """pyarrow's words for a bad footer do not say which file; the folder's reader does."""
    _, part = runs
    d = tmp_path / "frequencies.parquet"
    shutil.copytree(part.out_dir / "frequencies.parquet", d)
    first = json.loads((d / MANIFEST).read_text())["files"][0]["file"]
    assert read_schema(d).names[:1] == ["config_id"]
    (d / first).write_bytes(b"PAR1garbagePAR1")
    with pytest.raises(DamagedTableError, match=rf"{first}: a damaged Parquet table \(.*15 bytes"):
        read_schema(d)


def _as_text(f: pd.DataFrame) -> pd.DataFrame:
    """Rows in one order with every column as text (categories' order and string dtypes aside)."""
    f = f.astype(str)
    return f.sort_values(list(f.columns)).reset_index(drop=True)


def test_read_matching_gives_the_rows_pyarrows_filter_gives(runs):
    """read_matching (row group by row group) against pandas' read_parquet with pyarrow's
    ``filters``, on the merged file, on the folder and on configurations.parquet."""
    one, part = runs
    conf = pd.read_parquet(part.out_dir / "configurations.parquet")
    ids = set(conf.config_id.iloc[[0, 5, 77, len(conf) - 1]]) | {"not-an-id"}
    for path in (one.out_dir / "frequencies.parquet", part.out_dir / "frequencies.parquet"):
        cols = ["case", "mode", "frequency_hz"]  # without the key column: it is read, not returned
        got = read_matching(path, "config_id", ids, cols)
        ref = pd.read_parquet(path, columns=["config_id", *cols], filters=[("config_id", "in", sorted(ids))])
        assert list(got.columns) == cols and len(got) == 4 * 2 * 12
        pd.testing.assert_frame_equal(_as_text(got), _as_text(ref[cols]))
        # a dictionary-encoded key
        got = read_matching(path, "case", {"antisymmetric"}, ["config_id", "case", "mode"])
        ref = pd.read_parquet(path, columns=["config_id", "case", "mode"], filters=[("case", "==", "antisymmetric")])
        assert len(got) == len(conf) * 12
        pd.testing.assert_frame_equal(_as_text(got), _as_text(ref))
    path = part.out_dir / "configurations.parquet"
    got = read_matching(path, "config_id", ids)
    pd.testing.assert_frame_equal(_as_text(got), _as_text(conf[conf.config_id.isin(ids)]))
    none = read_matching(path, "config_id", set())
    assert none.empty and list(none.columns) == list(conf.columns)
    assert none.dtypes.astype(str).tolist() == conf.dtypes.astype(str).tolist()


def test_a_resumed_run_writes_the_uninterrupted_runs_folder_byte_for_byte(runs, tmp_path):
    _, part = runs
    cfg = partitioned_config(tmp_path, "small")
    run(cfg, progress=False, announce=quiet)
    parts = cfg.out_dir / "parts"
    # as a run killed before these batches finished (and its merged folder damaged meanwhile)
    for case, b in (("symmetric", 0), ("symmetric", 7), ("antisymmetric", 12)):
        (parts / case / f"batch-{b:06d}.json").unlink()
    folder = cfg.out_dir / "frequencies.parquet"
    (folder / "symmetric" / "part-000002.parquet").unlink()
    run(cfg, progress=False, announce=quiet)
    info = json.loads((cfg.out_dir / "run.json").read_text())
    assert info["resumed_batches"] == 2 * 13 - 3
    assert files(folder) == files(part.out_dir / "frequencies.parquet")
    verify(folder, info["tables"]["frequencies.parquet"]["sha256"])


def test_below_the_threshold_one_file_replaces_an_earlier_folder(runs, tmp_path):
    cfg = partitioned_config(tmp_path, "small")
    run(cfg, progress=False, announce=quiet)
    assert (cfg.out_dir / "frequencies.parquet").is_dir()
    big = partitioned_config(tmp_path, "small", above=10**6)
    run(big, progress=False, announce=quiet, fresh=True)
    out = big.out_dir / "frequencies.parquet"
    assert out.is_file()
    assert not [p for p in big.out_dir.iterdir() if p.name.startswith(".frequencies")]  # nothing left aside
    pd.testing.assert_frame_equal(
        canonical(pd.read_parquet(out)),
        canonical(pd.read_parquet(runs[0].out_dir / "frequencies.parquet")),
        check_exact=True,
    )
