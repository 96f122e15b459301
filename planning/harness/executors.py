"""Executors: run a module-level task function over chunks, here or on a Dask cluster.

`execute(fn, chunks, spec)` yields `fn(chunk)` for every chunk as it finishes:

- `local`, 1 worker: in this process, in order;
- `local`, N workers: a `ProcessPoolExecutor` of N spawned processes (each imports what
  the task needs once: Drake, the planners); Ctrl-C in the parent cancels what has not
  started, the workers ignore it;
- `dask`: `client.map(fn, chunks)` on a Dask distributed scheduler. Dask pickles the
  function by reference (module and name) and the chunks by value; the workers import the
  function from their own installation of this project, and the results come back to this
  process through the scheduler. The scheduler and workers run code they are sent:
  connect only to a scheduler you trust (docs/experiments.md, "Several machines").

Chunks are plain data (dicts of strings, numbers, lists, world-model JSON), never open
files or Drake objects, so that they travel to any worker.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from planning.errors import UsageError

EXECUTORS = ("local", "dask")


@dataclass(frozen=True)
class ExecutorSpec:
    kind: str = "local"            # "local" | "dask"
    workers: int = 1               # local processes (1: this process)
    scheduler: str | None = None   # dask: tcp://HOST:PORT
    connect_timeout_s: float = 10.0


def check_scheduler_address(address: str | None) -> str:
    if not address:
        raise UsageError("--executor dask needs --scheduler ADDRESS (e.g. tcp://10.0.0.5:8786)")
    from distributed.comm.addressing import parse_address

    try:
        parse_address(address)
    except ValueError as exc:
        raise UsageError(f"--scheduler: invalid address {address!r}: {exc}") from None
    return address


def executor_from_args(kind: str, workers: int | None, scheduler: str | None, *,
                       default_workers: int = 1, connect_timeout_s: float = 10.0) -> ExecutorSpec:
    """Validate --executor/--workers/--scheduler (UsageError, exit status 2)."""
    if kind not in EXECUTORS:
        raise UsageError(f"--executor: unknown executor {kind!r} (choose local or dask)")
    if kind == "dask":
        check_scheduler_address(scheduler)
    elif scheduler:
        raise UsageError("--scheduler is for --executor dask")
    workers = default_workers if workers is None else workers
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    return ExecutorSpec(kind, int(workers), scheduler, connect_timeout_s)


def connect_dask(address: str, timeout_s: float = 10.0):
    check_scheduler_address(address)
    from distributed import Client

    try:
        return Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--scheduler {address}: cannot connect to a Dask scheduler ({exc})") from None
    except ValueError as exc:
        raise UsageError(f"--scheduler: invalid address {address!r}: {exc}") from None


def check_reachable(spec: ExecutorSpec) -> None:
    """Fail before any work starts when the Dask scheduler cannot be reached."""
    if spec.kind == "dask":
        connect_dask(spec.scheduler, spec.connect_timeout_s).close()


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which cancels what has not started and keeps the CSV."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local(fn: Callable, chunks: list, workers: int) -> Iterator[Any]:
    if workers <= 1:
        for c in chunks:
            yield fn(c)
        return
    import multiprocessing

    pool = ProcessPoolExecutor(max_workers=min(workers, max(1, len(chunks))),
                               mp_context=multiprocessing.get_context("spawn"), initializer=_ignore_sigint)
    pending = set()
    try:
        pending = {pool.submit(fn, c) for c in chunks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    except BaseException:  # Ctrl-C / SIGTERM, an error, or the caller closing this generator
        running = sum(1 for fut in pending if fut.running())
        if running:  # shutdown() below waits for them: say so rather than hang silently
            import sys

            print(f"stopping: waiting for {running} running task{'s' if running > 1 else ''} to end "
                  "(at most one episode or trial each); what they do now is not kept", file=sys.stderr,
                  flush=True)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(fn: Callable, chunks: list, address: str, timeout_s: float) -> Iterator[Any]:
    from distributed import as_completed

    client = connect_dask(address, timeout_s)
    futures = []
    try:
        futures = client.map(fn, chunks, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        for fut in futures:
            fut.cancel()
        client.close()


def execute(fn: Callable, chunks: Iterable, spec: ExecutorSpec) -> Iterator[Any]:
    """`fn(chunk)` for every chunk, yielded as each finishes (order not guaranteed)."""
    chunks = list(chunks)
    if not chunks:
        return iter(())
    if spec.kind == "dask":
        return _dask(fn, chunks, spec.scheduler, spec.connect_timeout_s)
    return _local(fn, chunks, spec.workers)


def run_into(store, fn: Callable, chunks: Iterable, spec: ExecutorSpec, progress=None) -> int:
    """Execute the chunks and append each chunk's rows to the store as it finishes; returns
    the number of rows stored. `fn(chunk)` returns a list of rows."""
    n = 0
    for rows in execute(fn, chunks, spec):
        store.append(rows)
        n += len(rows)
        if progress is not None:
            progress.advance(len(rows))
    return n
