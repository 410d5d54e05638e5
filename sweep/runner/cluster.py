"""The sweep on a Dask cluster: the backend that solves the tasks on the cluster's
workers through joblib's dask backend (docs/cluster.md).

The database's arrays reach every worker once, as a worker plugin
(:class:`ShipDatabase`, also installed on a worker that joins or restarts mid-run);
workers never read the HDF5 file.  Each task returns its part files' bytes and the
batch's receipt, and only the client writes files, so resume, verification,
exactly-once and the tables themselves are those of a local run.  Every worker must
run the client's sweep code and numerical packages (checked when the plugin is set
up: the tables would not be bit-for-bit the same otherwise).

This module imports dask.distributed, an optional extra: the runner imports it only
when a scheduler is given.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import os
import platform
import socket
import time
import uuid
from collections.abc import Iterable, Iterator
from concurrent.futures import CancelledError
from pathlib import Path

import numpy as np
import scipy
from distributed import Client, KilledWorker, get_worker
from distributed.comm import resolve_address
from distributed.diagnostics.plugin import SchedulerPlugin, WorkerPlugin

from sweep import __version__
from sweep.errors import InputError, SweepError
from sweep.fingerprint import code_fingerprint
from sweep.io.database import Database
from sweep.runner.integrity import batch_files, write_batch
from sweep.runner.products import CaseData
from sweep.runner.tasks import RUN_CODE, Task
from sweep.runner.worker import PartResult, case_data, part_tables, peak_rss_mb

__all__ = [
    "DaskBackend",
    "ShipDatabase",
    "ShortMessageLogs",
    "connect",
    "environment",
    "WORKER_WAIT_S",
    "CONNECT_TIMEOUT_S",
    "MESSAGE_LOG",
]

log = logging.getLogger("sweep.run")

#: how long a run waits for the first worker of a Dask scheduler
WORKER_WAIT_S = 60.0
#: how long a scheduler has to accept the connection and to say its first word (s); distributed's
#: own connect waits without a limit for the first word of a peer that accepted and is silent
CONNECT_TIMEOUT_S = 10.0
#: how many of its latest messages each of distributed's batched streams keeps for debugging
#: (``distributed.admin.low-level-log-length``, 1,000 by default).  A message under 1 MB is kept
#: whole, and a task's message carries its batch (store codes and config IDs, about 0.45 MB at
#: 8,192 loadings), so with the default the client keeps its last ~440 tasks' submissions and the
#: scheduler, per worker, its last ~500 hand-outs: measured, the client grew 0.45 MB a task up to
#: 682 MB and the scheduler to 715 MB (docs/cluster.md, "The client's memory")
MESSAGE_LOG = 8


def environment() -> dict:
    """What must be the same on the client and every worker for the tables to be
    bit-for-bit those of a local run."""
    return {
        "sweep": __version__,
        "code_sha256": code_fingerprint(RUN_CODE),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }


def plugin_name(database_sha256: str) -> str:
    return f"sweep-database-{database_sha256[:16]}"


#: glibc's mallopt parameters (malloc.h) and the values the solve needs: freed blocks up to
#: 256 MB stay in the heap, and blocks below 32 MB (glibc's largest threshold) come from it
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
TRIM_BYTES, MMAP_BYTES = 256 << 20, 32 << 20
#: glibc's defaults, for when the database leaves the worker
GLIBC_TRIM_BYTES = GLIBC_MMAP_BYTES = 128 << 10


def keep_freed_memory(solving: bool) -> bool:
    """Set glibc's malloc for a solve (``solving``) or back (False); False where there is no
    glibc (the setting is then the platform's).

    Dask's nanny starts every worker with ``MALLOC_TRIM_THRESHOLD_=65536``
    (``distributed.nanny.pre-spawn-environ``), to hand freed memory back to the system at
    once.  Setting it also switches off glibc's sliding mmap threshold, so every array of
    128 kB or more is a fresh mmap, zero-filled page by page, and unmapped when freed.  A
    batch makes many such temporaries: measured on this machine, the same 64-loading batch
    (modes and one condition's flutter) took 0.92-1.02 s of CPU in the solving thread with
    that setting, 0.35 s of it system time, against 0.50-0.58 s with these values or without
    the variable (scripts: docs/cluster.md, "Measurements")."""
    import ctypes
    import ctypes.util

    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    if solving:
        return bool(mallopt(M_TRIM_THRESHOLD, TRIM_BYTES)) and bool(mallopt(M_MMAP_THRESHOLD, MMAP_BYTES))
    trim = int(os.environ.get("MALLOC_TRIM_THRESHOLD_", GLIBC_TRIM_BYTES))
    return bool(mallopt(M_TRIM_THRESHOLD, trim)) and bool(mallopt(M_MMAP_THRESHOLD, GLIBC_MMAP_BYTES))


class ShipDatabase(WorkerPlugin):
    """The part of the database a worker needs, in memory: the aircraft modes of every
    case and the reduced store catalogue (the FE matrices, used only by the client's
    audit, stay behind).  Its couplers (case data) are built once per case on each worker.
    ``stats`` counts, per worker: the database's arrival, couplers built, batches."""

    def __init__(self, db: Database, database_sha256: str):
        self.database_sha256 = database_sha256
        self.name = plugin_name(database_sha256)
        self.client_environment = environment()
        self.db = db.without_fe()
        self.cases: dict[str, CaseData] = {}
        self.stats = {"payload_loads": 0, "couplers": 0, "batches": 0}
        self.stopped: list[str] = []
        self.malloc = False

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.stats = dict(self.stats, payload_loads=self.stats["payload_loads"] + 1)

    def setup(self, worker) -> None:
        self.cases = {}
        self.malloc = keep_freed_memory(True)
        self.stats["malloc_set"] = int(self.malloc)
        # distributed samples every worker thread's stack every 10 ms (its profiler) while a
        # task runs; the sweep's tasks gain nothing from it, and each sample takes the GIL from
        # the solving thread: stopped for as long as the workers hold this database
        for key in ("profile", "profile-cycle"):
            pc = getattr(worker, "periodic_callbacks", {}).get(key)
            if pc is not None:
                pc.stop()
                self.stopped.append(key)

    def teardown(self, worker) -> None:
        if getattr(self, "malloc", False):
            keep_freed_memory(False)
        for key in self.stopped:
            pc = getattr(worker, "periodic_callbacks", {}).get(key)
            if pc is not None:
                pc.start()
        self.stopped = []

    def case_data(self, case: str) -> CaseData:
        data = self.cases.get(case)
        if data is None:
            here = environment()
            diff = [
                f"{k} {here.get(k)} here, {v} on the client"
                for k, v in self.client_environment.items()
                if here.get(k) != v
            ]
            if diff:
                raise SweepError(
                    f"cluster worker {get_worker().address}: not the client's sweep environment ({'; '.join(diff)}); "
                    f"install the same sweep version and packages on every machine"
                )
            from sweep.blas import one_blas_thread

            with one_blas_thread():
                data = case_data(self.db, case)
            self.cases[case] = data
            self.stats["couplers"] += 1
        return data


def shorten_message_log(stream, length: int = MESSAGE_LOG) -> None:
    """Keep only the ``length`` latest messages in a distributed batched stream's debugging
    log (its ``recent_message_log``), the latest ones kept."""
    from collections import deque

    log_ = getattr(stream, "recent_message_log", None)
    if log_ is not None and log_.maxlen != length:
        stream.recent_message_log = deque(log_, maxlen=length)


class ShortMessageLogs(SchedulerPlugin):
    """On the scheduler: its streams to the workers keep only :data:`MESSAGE_LOG` messages in
    their debugging logs, those of workers that join later included, so the scheduler does
    not hold the batches of the last ~500 tasks it handed to each worker (its streams to the
    clients carry only small results; those open now are shortened too).  Needs sweep
    importable on the scheduler (docs/cluster.md)."""

    name = "sweep-short-message-logs"

    async def start(self, scheduler) -> None:
        for stream in [*scheduler.stream_comms.values(), *scheduler.client_comms.values()]:
            shorten_message_log(stream)

    def add_worker(self, scheduler, worker: str) -> None:
        stream = scheduler.stream_comms.get(worker)
        if stream is not None:
            shorten_message_log(stream)


#: the file a client writes into its parts folder to find out whether its workers see that
#: folder (a shared file system at the same path): it holds the run's nonce
PROBE = ".cluster-probe"


def sees_folder(probe: str | None, nonce: str | None) -> bool:
    """Whether this machine sees the client's parts folder: ``probe`` (an absolute path)
    exists here and holds this run's ``nonce``.  Checked before every write, so a task
    that outlives its run (its client killed, the folder started afresh by the next run,
    whose probe holds another nonce) writes nothing."""
    if probe is None or nonce is None:
        return False
    try:
        return Path(probe).read_text(encoding="utf-8") == nonce
    except (OSError, UnicodeDecodeError):
        return False


def write_shared(files: dict[str, bytes]) -> None:
    """A batch's files written by the worker into the shared parts folder, each under a
    temporary name unique to this machine, process and call, then renamed (the receipt
    last): two workers that run the same batch (a retry) write the same bytes, and the last
    rename wins."""
    tag = f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    for path, data in files.items():
        final = Path(path)
        tmp = final.with_name(f".{final.name}.tmp-{tag}")
        try:
            tmp.write_bytes(data)
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)


def solve_on_worker(task: Task, probe: str | None = None, nonce: str | None = None) -> PartResult:
    """On a cluster worker: solve one task with the database shipped to this worker.
    Encoding the Parquet and hashing it here keeps that work off the client.  When this
    worker sees the client's parts folder (:func:`sees_folder`), it writes the batch's
    files there itself and returns only the counts; otherwise it returns the files'
    bytes for the client to write."""
    t0, c0 = time.perf_counter(), time.thread_time()
    worker = get_worker()
    plugin = worker.plugins.get(plugin_name(task.settings.database_sha256))
    if not isinstance(plugin, ShipDatabase):
        raise SweepError(
            f"cluster worker {worker.address}: database {task.settings.database_sha256[:12]} was not shipped to it "
            f"(is it connected to another scheduler?)"
        )
    tables, nfail = part_tables(plugin.case_data(task.case), task)
    plugin.stats["batches"] += 1
    files: dict[str, bytes] | None = batch_files(task, tables)
    if files is not None and sees_folder(probe, nonce):
        write_shared(files)
        plugin.stats["written_here"] = plugin.stats.get("written_here", 0) + 1
        files = None
    return PartResult(
        task.parts,
        task.size,
        nfail,
        time.perf_counter() - t0,
        peak_rss_mb(),
        files,
        worker.address,
        dict(plugin.stats),
        time.thread_time() - c0,
    )


class DaskBackend:
    """The tasks on a Dask cluster's workers; the client writes every part file."""

    worker_death: tuple[type[BaseException], ...] = (KilledWorker, CancelledError)

    def __init__(self, address: str, client: Client, jobs: int = 1):
        self.address = address
        self.client = client
        #: the client's own processes for the audits' direct problems ([run] jobs)
        self.jobs = int(jobs)
        #: batches whose files a worker wrote into the shared parts folder itself
        self.written_by_workers = 0
        self.plugin: str | None = None
        self.threads: int | None = 0
        #: worker address -> its latest counters (database arrivals, couplers, batches)
        self.worker_stats: dict[str, dict] = {}
        #: the client's time writing the parts it received (s) and their bytes
        self.client_write_s = 0.0
        self.client_write_bytes = 0
        #: whether the scheduler runs :class:`ShortMessageLogs` for this run
        self.short_logs = False

    def start(self, db: Database, database_sha256: str, settings=None, cases: tuple[str, ...] = ()) -> None:
        """Send the database's arrays to every worker, now and on joining."""
        plugin = ShipDatabase(db, database_sha256)
        self.client.register_plugin(plugin, name=plugin.name)
        self.plugin = plugin.name
        try:
            self.client.register_plugin(ShortMessageLogs(), name=ShortMessageLogs.name)
            self.short_logs = True
        except Exception as exc:  # e.g. a scheduler without sweep: only its memory is at stake
            log.warning(
                "could not shorten the Dask scheduler's message logs (%s): it keeps its last 1,000 messages per "
                "worker, about 0.5 GB per worker at 8,192 loadings a batch (install sweep on the scheduler)",
                (str(exc).strip().splitlines() or [type(exc).__name__])[0],
            )
        nthreads = self.client.nthreads()
        self.threads = sum(nthreads.values())
        log.info("Dask scheduler %s: %d worker(s), %d thread(s)", self.address, len(nthreads), self.threads)
        if any(n > 1 for n in nthreads.values()):
            log.warning(
                "Dask workers with more than one thread (dask worker --nthreads 1 is the supported set-up: one BLAS "
                "thread per process)"
            )

    def describe(self) -> str:
        return f"the Dask cluster at {self.address} ({self.threads} worker thread(s))"

    def probe(self, parts_root: Path) -> tuple[str, str]:
        """Write this run's probe into the parts folder (:data:`PROBE`, a fresh nonce) and
        log how many workers see it: those write their batches' files themselves."""
        path = parts_root.resolve() / PROBE
        nonce = uuid.uuid4().hex
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(nonce, encoding="utf-8")
        try:
            seen = self.client.run(sees_folder, str(path), nonce)
            log.info(
                "parts folder %s: seen by %d of %d worker(s) (they write their parts there themselves)",
                path.parent,
                sum(bool(v) for v in seen.values()),
                len(seen),
            )
        except Exception as exc:  # only a log line: each task checks again
            log.info("could not ask the workers whether they see %s: %s", path.parent, exc)
        return str(path), nonce

    def map(self, tasks: Iterable[Task]) -> Iterator[PartResult]:
        """Each task carries its batch inline (joblib sends small arguments with the
        task instead of scattering them).  A worker that sees the parts folder writes
        the batch's files there; otherwise its result carries their bytes, written here."""
        from joblib import Parallel, delayed, parallel_config

        it = iter(tasks)
        first = next(it, None)
        if first is None:
            return
        probe, nonce = self.probe(Path(first.receipt).parent.parent)
        todo = itertools.chain([first], it)
        with parallel_config(backend="dask", client=self.client):
            # n_jobs at least 2: with one worker thread joblib would run the tasks here, in the client
            with Parallel(
                n_jobs=max(2, self.threads or 0), return_as="generator_unordered", pre_dispatch="2*n_jobs", batch_size=1
            ) as par:
                for res in par(delayed(solve_on_worker)(absolute(t), probe, nonce) for t in todo):
                    t0 = time.perf_counter()
                    if res.data is None:
                        self.written_by_workers += 1
                    else:
                        write_batch(res.data)  # the parts, then the receipt
                        self.client_write_s += time.perf_counter() - t0
                        self.client_write_bytes += sum(len(b) for b in res.data.values())
                    if res.worker is not None and res.worker_stats is not None:
                        self.worker_stats[res.worker] = res.worker_stats
                    yield dataclasses.replace(res, data=None, worker=None, worker_stats=None)

    def calls(self, fn, args) -> Iterator:
        """The audits' direct problems on the client, which holds the FE model (the
        workers have only the modes): shared out to ``jobs`` local processes as in a
        local run (``[run] jobs``, ``--jobs``), in this process with ``jobs = 1``."""
        from sweep.runner.backends import ProcessBackend, SerialBackend

        local = ProcessBackend(self.jobs) if self.jobs > 1 else SerialBackend()
        return local.calls(fn, args)

    def close(self) -> None:
        try:
            if self.plugin is not None:
                self.client.unregister_worker_plugin(self.plugin)  # the workers let go of the database
            if self.short_logs:
                self.client.unregister_scheduler_plugin(ShortMessageLogs.name)
        except Exception as exc:  # a scheduler gone by now: nothing left to free
            log.info("could not unregister %s: %s", self.plugin, exc)
        finally:
            self.client.close()


def absolute(task: Task) -> Task:
    """The task with its files' paths absolute (a worker that sees the parts folder writes
    them at the client's paths, whatever its own working directory)."""
    return dataclasses.replace(
        task,
        parts={k: str(Path(v).resolve()) for k, v in task.parts.items()},
        receipt=str(Path(task.receipt).resolve()),
    )


def connect(address: str, where: dict, jobs: int = 1) -> DaskBackend:
    """A backend on the Dask scheduler at ``address``; InputError (one line, naming
    ``where``: file/key or the option) when it cannot be reached or has no worker."""
    address = address.strip()
    if not address:
        raise InputError("must be a Dask scheduler address such as tcp://HOST:8786 (or 'local'), got ''", **where)
    try:
        resolved = resolve_address(address)  # a malformed address: before Client (a half-made one hangs at exit)
    except (OSError, ValueError, TypeError) as exc:
        msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(f"cannot connect to the Dask scheduler at {address}: {msg}", **where) from None
    why = probe(resolved, CONNECT_TIMEOUT_S)
    if why is not None:
        raise InputError(f"cannot connect to the Dask scheduler at {address}: {why}", **where)
    import dask

    try:
        # the client's stream to the scheduler is made here: its message log is short (MESSAGE_LOG)
        with dask.config.set({"distributed.admin.low-level-log-length": MESSAGE_LOG}):
            client = Client(address, set_as_default=False, timeout=CONNECT_TIMEOUT_S)
    except (OSError, ValueError, TypeError) as exc:
        msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(f"cannot connect to the Dask scheduler at {address}: {msg}", **where) from None
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except (TimeoutError, OSError):
        client.close()
        raise InputError(
            f"the Dask scheduler at {address} has no worker after {WORKER_WAIT_S:.0f} s; "
            f"start some with `dask worker {address} --nthreads 1`",
            **where,
        ) from None
    return DaskBackend(address, client, jobs)


def probe(address: str, timeout: float) -> str | None:
    """Why the scheduler at ``address`` (resolved, e.g. tcp://10.0.0.5:8786) cannot be
    used, found within ``timeout`` seconds, or None when it may be: it refuses the
    connection, does not accept it (an address that never answers), or, for tcp://,
    accepts it and then says nothing (a Dask scheduler sends its handshake as soon as it
    accepts a connection) or hangs up at once.  Other schemes (tls://, ...) are left to
    distributed."""
    import select
    import socket

    from distributed.comm import parse_address, parse_host_port

    scheme, loc = parse_address(address)
    if scheme != "tcp":
        return None
    host, port = parse_host_port(loc)
    t0 = time.monotonic()
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        return f"no answer within {timeout:g} s (is the address right, and is the scheduler's port open?)"
    except ConnectionRefusedError:
        return "the connection was refused (is a scheduler running there, on that port?)"
    except OSError as exc:
        return f"{exc.strerror or exc}"
    try:
        ready, _, _ = select.select([sock], [], [], max(0.0, timeout - (time.monotonic() - t0)))
        if not ready:
            return f"it accepted the connection but said nothing within {timeout:g} s (not a Dask scheduler?)"
        if not sock.recv(1):
            return "it closed the connection at once (not a Dask scheduler?)"
        return None
    except OSError as exc:
        return f"{exc.strerror or exc}"
    finally:
        sock.close()
