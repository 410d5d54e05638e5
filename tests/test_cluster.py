"""The sweep on a Dask cluster (`--scheduler`, `[run] scheduler`): a
``distributed.LocalCluster`` on loopback with two worker processes runs the
small config of test_engine; its tables equal the local run's, the database
reaches each worker once (never the HDF5 file), a worker killed mid-run
costs nothing, a genuine failure keeps the finished parts for resume, and a
bad scheduler address is one line with exit status 2."""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")

import dask  # noqa: E402

from sweep.cli import main  # noqa: E402
from sweep.inputs.config import load_config  # noqa: E402
from sweep.runner.pipeline import run  # noqa: E402

from .test_engine import tables, write_config  # noqa: E402

BATCH = 4  # ~50 batches per case: enough tasks to kill a worker in the middle


def quiet(*_):
    pass


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as c:
        with distributed.Client(c) as client:
            client.wait_for_workers(2, timeout=60)
            yield c, client


@pytest.fixture(scope="module")
def local_cfg(tmp_path_factory):
    """The reference: the same config on two local (loky) worker processes."""
    cfg = load_config(write_config(tmp_path_factory.mktemp("local"), "small", jobs=2, batch=BATCH))
    run(cfg, progress=False, audit=0, announce=quiet)
    return cfg


@pytest.fixture(scope="module")
def local(local_cfg):
    return tables(local_cfg)


def n_parts(cfg) -> int:
    return len(list((cfg.out_dir / "parts").rglob("frequencies-*.parquet")))


def assert_same_tables(cfg, local):
    f, c = tables(cfg)
    assert not f.duplicated(["config_id", "case", "mode"]).any() and c.config_id.is_unique
    pd.testing.assert_frame_equal(f, local[0])
    pd.testing.assert_frame_equal(c, local[1])


def test_cluster_run_equals_the_local_run_and_ships_the_database_once_per_worker(cluster, local, local_cfg, tmp_path):
    lc, client = cluster

    def forbid_opening_the_file():  # runs on each worker: the cluster path must not read the .h5
        import sweep.io.database as d

        def refuse(cls, path):
            raise AssertionError(f"a cluster worker opened {path}")

        d.Database.open = classmethod(refuse)

    client.run(forbid_opening_the_file)
    cfg = load_config(write_config(tmp_path, "small", jobs=2, batch=BATCH))
    said = []
    s = run(cfg, progress=False, audit=0, announce=said.append, scheduler=lc.scheduler_address)
    assert_same_tables(cfg, local)

    def batch_files(out):  # the parts and their receipts (sizes and SHA-256 of the parts)
        return sorted(
            p.relative_to(out)
            for pattern in ("frequencies-*.parquet", "batch-*.json")
            for p in (out / "parts").rglob(pattern)
        )

    mine = batch_files(cfg.out_dir)
    assert mine == batch_files(local_cfg.out_dir) and len(mine) == 4 * -(-s.configurations // BATCH)
    for p in mine:  # the client writes the very part files (and receipts) a local worker writes
        assert (cfg.out_dir / p).read_bytes() == (local_cfg.out_dir / p).read_bytes(), p
    assert any("Dask cluster at " + lc.scheduler_address in m for m in said)
    tasks = 2 * -(-s.configurations // BATCH)
    info = json.loads((cfg.out_dir / "run.json").read_text())
    stats = info["cluster_workers"]
    assert len(stats) == 2 and sum(w["batches"] for w in stats.values()) == tasks
    for addr, w in stats.items():
        # once per worker, not per batch: one unpickled database, one coupler per case
        assert w["payload_loads"] == 1 and w["couplers"] <= 2 and w["batches"] > 2, (addr, w)
        # on one machine the workers see the client's parts folder and write their batches there
        assert w["written_here"] == w["batches"], (addr, w)
        # glibc's malloc set for the solve (the nanny's MALLOC_TRIM_THRESHOLD_ costs ~1.8x CPU, docs/cluster.md)
        assert w["malloc_set"] == 1, (addr, w)
    assert info["scheduler"] == lc.scheduler_address and info["cluster_threads"] == 2


def test_the_client_and_the_scheduler_do_not_keep_the_finished_batches(cluster, tmp_path):
    """distributed keeps the last 1,000 messages of each of its streams for debugging, and a
    message under 1 MB is kept whole: with that default, the client held every task it had
    submitted (up to ~440) and the scheduler, per worker, every task it had handed out (the
    10^7 run's client grew 0.45 MB a task to 682 MB).  This LocalCluster's scheduler runs in
    this process, beside the client, so the batches (sweep Tasks) still alive after a run of
    about 100 tasks are those either one keeps: without the short logs, every one of them."""
    import gc

    from sweep.runner.cluster import MESSAGE_LOG
    from sweep.runner.tasks import Task

    lc, _client = cluster
    cfg = load_config(write_config(tmp_path, "small", jobs=2, batch=BATCH))
    s = run(cfg, progress=False, audit=0, announce=quiet, scheduler=lc.scheduler_address)
    tasks = 2 * -(-s.configurations // BATCH)
    gc.collect()
    alive = sum(isinstance(o, Task) for o in gc.get_objects())
    # three streams (the client's to the scheduler, the scheduler's to each of 2 workers) keep
    # MESSAGE_LOG sends each; a send of one task's message is the rule (one task at a time per
    # worker), a send of two is rare
    assert tasks >= 80 and alive <= 3 * MESSAGE_LOG < tasks, (alive, tasks)


def test_workers_that_do_not_see_the_parts_folder_send_the_bytes_to_the_client(cluster, local, local_cfg, tmp_path):
    """As on machines without a shared file system: the client writes every file, and
    they are the local run's byte for byte."""
    lc, client = cluster

    def blind():
        import sweep.runner.cluster as c

        c.real_sees_folder, c.sees_folder = c.sees_folder, lambda probe, nonce: False

    def restore():
        import sweep.runner.cluster as c

        c.sees_folder = c.real_sees_folder

    client.run(blind)
    try:
        cfg = load_config(write_config(tmp_path, "small", jobs=2, batch=BATCH))
        run(cfg, progress=False, audit=0, announce=quiet, scheduler=lc.scheduler_address)
    finally:
        client.run(restore)
    assert_same_tables(cfg, local)
    stats = json.loads((cfg.out_dir / "run.json").read_text())["cluster_workers"]
    assert all("written_here" not in w for w in stats.values()), stats
    for p in (cfg.out_dir / "parts").rglob("*-*.*"):
        assert p.read_bytes() == (local_cfg.out_dir / p.relative_to(cfg.out_dir)).read_bytes(), p


def test_a_task_of_another_run_writes_nothing(tmp_path):
    """A batch still running for a killed client must not write into the folder of the
    run that replaced it: the probe holds the new run's nonce."""
    from sweep.runner.cluster import PROBE, sees_folder

    probe = tmp_path / PROBE
    assert not sees_folder(str(probe), "a")  # no probe: another machine
    probe.write_text("b")
    assert not sees_folder(str(probe), "a") and sees_folder(str(probe), "b")


def test_a_killed_worker_costs_nothing(cluster, local, tmp_path):
    lc, client = cluster
    path = write_config(tmp_path, "small", jobs=2, batch=BATCH)
    path.write_text(path.read_text() + f'scheduler = "{lc.scheduler_address}"\n')  # [run] is the last table
    cfg = load_config(path)
    pids = client.run(os.getpid)
    killed = {}

    def killer():
        t0 = time.time()
        while n_parts(cfg) < 6 and time.time() - t0 < 600:  # a wait, not a speed check
            time.sleep(0.05)  # each look lists the parts, in the process that runs the sweep
        killed["parts"] = n_parts(cfg)
        os.kill(next(iter(pids.values())), signal.SIGKILL)  # the nanny starts a new worker

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    s = run(cfg, progress=False, audit=0, announce=quiet)
    th.join(timeout=60)
    total = 2 * -(-s.configurations // BATCH)
    assert 6 <= killed["parts"] < total, "the worker was not killed in the middle of the run"
    assert n_parts(cfg) == total
    assert_same_tables(cfg, local)
    client.wait_for_workers(
        2, timeout=600
    )  # the nanny restarts the killed one: a wait, not a speed check (at load 20 it took > 60 s)


def test_a_genuine_failure_keeps_the_finished_parts_for_resume(cluster, local, tmp_path):
    lc, client = cluster

    def break_after_three_batches():
        import sweep.runner.cluster as c

        c._real_part_tables = c.part_tables
        solved = []

        def broken(*a, **k):
            if len(solved) >= 3:
                raise RuntimeError("boom in the worker")
            solved.append(1)
            return c._real_part_tables(*a, **k)

        c.part_tables = broken

    def repair():
        import sweep.runner.cluster as c

        c.part_tables = getattr(c, "_real_part_tables", c.part_tables)

    cfg = load_config(write_config(tmp_path, "small", jobs=2, batch=BATCH))
    client.run(break_after_three_batches)
    try:
        with pytest.raises(RuntimeError, match="boom in the worker"):
            run(cfg, progress=False, audit=0, announce=quiet, scheduler=lc.scheduler_address)
    finally:
        client.run(repair)
    kept = n_parts(cfg)
    assert kept >= 1 and not (cfg.out_dir / "frequencies.parquet").exists()
    said = []
    s = run(cfg, progress=False, audit=0, announce=said.append, scheduler=lc.scheduler_address)
    assert any(m.startswith("resuming") for m in said) and s.resumed >= kept
    assert s.solved_now < 2 * s.configurations
    assert_same_tables(cfg, local)


def test_a_worker_with_another_environment_is_refused(cluster, tmp_path):
    from sweep.errors import SweepError

    lc, client = cluster

    def pretend_another_numpy():
        import sweep.runner.cluster as c

        c._real_environment = c.environment
        c.environment = lambda: dict(c._real_environment(), numpy="0.0")

    def forget():
        import sweep.runner.cluster as c

        c.environment = getattr(c, "_real_environment", c.environment)

    client.run(pretend_another_numpy)
    try:
        with pytest.raises(
            SweepError,
            match=r"not the client's sweep environment \(numpy 0\.0 here, .* on the client\); install the same",
        ):
            run(
                load_config(write_config(tmp_path, "small", batch=BATCH)),
                progress=False,
                audit=0,
                announce=quiet,
                scheduler=lc.scheduler_address,
            )
    finally:
        client.run(forget)


def test_a_bad_scheduler_address_is_one_line_and_writes_nothing(tmp_path, capsys):
    p = write_config(tmp_path, "small", jobs=2, batch=BATCH)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = main(["run", str(p), "-q", "--scheduler", "tcp://127.0.0.1:1"])
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith("error: --scheduler: cannot connect to the Dask scheduler at tcp://127.0.0.1:1")
    p.write_text(p.read_text() + 'scheduler = "nonsense://x"\n')
    code = main(["run", str(p), "-q"])
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(
        f"error: {p}: run.scheduler: cannot connect to the Dask scheduler at nonsense://x: unknown address scheme"
    )
    assert not (tmp_path / "reports").exists()


def test_without_dask_one_line_names_the_cluster_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    monkeypatch.delitem(sys.modules, "sweep.runner.cluster", raising=False)  # as in a process that never imported it
    p = write_config(tmp_path, "small")
    code = main(["run", str(p), "-q", "--scheduler", "tcp://127.0.0.1:8786"])
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "`cluster` extra" in err and "pip install 'sweep[cluster]'" in err, (
        err
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_the_documented_commands(local, tmp_path):
    """docs/cluster.md as written: `dask scheduler`, `dask worker ADDRESS
    --nworkers 2 --nthreads 1` (started elsewhere: another folder), then
    `sweep run CONFIG --scheduler ADDRESS`."""
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.exists():
        pytest.skip("no dask command beside this Python")
    address = f"tcp://127.0.0.1:{_free_port()}"
    elsewhere = tmp_path / "worker-machine"
    elsewhere.mkdir()
    log = open(tmp_path / "dask.log", "wb")
    procs = [
        subprocess.Popen(
            [str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard"],
            stdout=log,
            stderr=log,
        )
    ]
    try:
        procs.append(
            subprocess.Popen(
                [
                    str(dask_cli),
                    "worker",
                    address,
                    "--nworkers",
                    "2",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                ],
                cwd=elsewhere,
                stdout=log,
                stderr=log,
            )
        )
        with distributed.Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        cfg_path = write_config(tmp_path, "small", jobs=2, batch=BATCH)
        r = subprocess.run(
            [sys.executable, "-m", "sweep.cli", "run", str(cfg_path), "-q", "--audit", "0", "--scheduler", address],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 0, r.stderr
        assert f"the Dask cluster at {address} (2 worker thread(s))" in r.stdout
        assert_same_tables(load_config(cfg_path), local)
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()
