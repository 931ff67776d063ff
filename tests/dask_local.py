"""A Dask scheduler and single-thread workers on 127.0.0.1, started and stopped here, for the batch
tests (tests/cli/test_batch.py) and the batch benchmark (bench/bench_batch.py --dask). Needs the
optional ``distributed`` package."""
from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def local_cluster(workers: int, logs: Path, env: dict, cwd: Path, timeout: float = 60,
                  scheduler_env: dict | None = None, procs: list[subprocess.Popen] | None = None) -> Iterator[str]:
    """A scheduler and ``workers`` Dask workers (``--nthreads 1``, no nanny) as processes of this
    Python, in ``cwd``, their output in ``logs``; yields the scheduler's address once every worker is
    in, and stops them all (workers first) on the way out. The scheduler gets ``scheduler_env``
    (default: ``env``, the workers'); ``procs``, when given, receives the processes (the scheduler
    first). RuntimeError with the logs' tails when the cluster is not up within ``timeout`` seconds."""
    import distributed
    address = f"tcp://127.0.0.1:{free_port()}"
    logs.mkdir(parents=True, exist_ok=True)
    procs = [] if procs is None else procs

    def start(name: str, run_env: dict, *cmd: str) -> None:
        log = open(logs / f"{name}.log", "w")
        procs.append(subprocess.Popen([sys.executable, "-m", *cmd], stdout=log, stderr=subprocess.STDOUT,
                                      env=run_env, cwd=cwd, start_new_session=True))
    try:
        start("scheduler", env if scheduler_env is None else scheduler_env, "distributed.cli.dask_scheduler",
              "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard")
        for i in range(workers):
            start(f"worker{i}", env, "distributed.cli.dask_worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                  "--no-dashboard", "--no-nanny")
        deadline = time.monotonic() + timeout
        while True:
            with contextlib.suppress(OSError, TimeoutError):
                with distributed.Client(address, timeout="2s", set_as_default=False) as client:
                    if len(client.scheduler_info()["workers"]) == workers:
                        break
            if time.monotonic() > deadline:
                raise RuntimeError("the Dask cluster did not start: " +
                                   " ".join(p.read_text()[-500:] for p in logs.iterdir()))
            time.sleep(0.5)
        yield address
    finally:
        for p in reversed(procs):           # workers first, then the scheduler
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait()
