"""The Dask client's and scheduler's memory over many tasks that each carry a batch as large
as cluster-1e7's (8,192 loadings: int64 store codes and 16-character config IDs, about
0.45 MB a message), submitted through joblib's dask backend as sweep's DaskBackend.map does:
first with distributed's default message logs (1,000 messages per stream), then as sweep
connects (sweep.runner.cluster.connect and the ShortMessageLogs scheduler plugin).  Each set-up
gets a fresh `dask scheduler` and `dask worker --nworkers 2 --nthreads 1` on loopback; the tasks
only sleep 10 ms, so what is measured is what the two processes keep (docs/cluster.md, "The
client's memory").

    python scripts/cluster_message_log.py [--tasks 600] [--port 8833]

prints the client's and the scheduler's RSS (MB) every 150 tasks.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True)
class Batch:
    codes: np.ndarray
    config_ids: tuple[str, ...]


def work(batch: Batch, probe: str, nonce: str) -> int:
    time.sleep(0.01)
    return len(batch.config_ids)


def rss_mb(dask_scheduler=None) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS"):
            return int(line.split()[1]) // 1024
    return -1


def measure(address: str, mode: str, tasks: int, size: int) -> None:
    from joblib import Parallel, delayed, parallel_config

    if mode == "sweep":
        from sweep.runner.cluster import ShortMessageLogs, connect

        client = connect(address, {"option": "--scheduler"}).client
        client.register_plugin(ShortMessageLogs(), name=ShortMessageLogs.name)
    else:
        from distributed import Client

        client = Client(address)

    def batches():
        for i in range(tasks):
            codes = np.arange(size * 4, dtype=np.int64).reshape(size, 4) + i
            yield Batch(codes, tuple(f"{i * size + j:016x}" for j in range(size)))

    print(f"{mode:8s} tasks {0:4d}: client {rss_mb():4d} MB, scheduler {client.run_on_scheduler(rss_mb):4d} MB")
    with parallel_config(backend="dask", client=client):
        with Parallel(n_jobs=2, return_as="generator_unordered", pre_dispatch="2*n_jobs", batch_size=1) as par:
            for done, _ in enumerate(par(delayed(work)(b, "p", "n") for b in batches()), 1):
                if done % 150 == 0:
                    gc.collect()
                    sched = client.run_on_scheduler(rss_mb)
                    print(f"{mode:8s} tasks {done:4d}: client {rss_mb():4d} MB, scheduler {sched:4d} MB", flush=True)
    client.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", type=int, default=600)
    ap.add_argument("--size", type=int, default=8192, help="loadings per batch")
    ap.add_argument("--port", type=int, default=8833)
    args = ap.parse_args()
    bin_ = Path(sys.executable).parent
    address = f"tcp://127.0.0.1:{args.port}"
    for mode in ("default", "sweep"):
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        sched = subprocess.Popen(
            [bin_ / "dask", "scheduler", "--host", "127.0.0.1", "--port", str(args.port), "--no-dashboard"], **quiet
        )
        workers = subprocess.Popen(
            [bin_ / "dask", "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"], **quiet
        )
        try:
            time.sleep(8)
            measure(address, mode, args.tasks, args.size)
        finally:
            for p in (workers, sched):
                p.terminate()
                p.wait(30)


if __name__ == "__main__":
    main()
