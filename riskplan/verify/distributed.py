"""The Monte Carlo on a Dask cluster: the same chunks and random streams as on one machine
(see :mod:`riskplan.verify.montecarlo`), each chunk a Dask task, the counts merged in chunk
order, so the result depends only on (seed, N), never on the cluster.

``--scheduler local`` starts a local cluster of worker processes (one thread each) for the
run; ``--scheduler tcp://HOST:PORT`` connects to a running scheduler, whose workers need
riskplan installed. Dask is an optional extra: ``pip install 'riskplan[dask]'``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from riskplan.errors import InputError

INSTALL_HINT = "install the optional extra: pip install 'riskplan[dask]'"
#: seconds to wait for a remote scheduler before giving up
CONNECT_TIMEOUT = 20


def check_address(address: str) -> str:
    """``local`` or ``tcp://HOST:PORT`` (or tls://), else exit 2."""
    if address == "local":
        return address
    scheme, sep, rest = address.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or scheme not in ("tcp", "tls") or not colon or not host or not port.isdigit():
        raise InputError(f"--scheduler must be 'local' or tcp://HOST:PORT (got '{address}')")
    return address


class Scheduler:
    """An open Dask client (and the local cluster it started, if any), with the
    ``submit``/``result`` interface of a :class:`concurrent.futures.Executor`."""

    def __init__(self, client: Any, cluster: Any = None):
        self.client = client
        self.cluster = cluster

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def mapper(self, problem: Any, controls: Any) -> Any:
        """The pool and task :func:`riskplan.verify.montecarlo.simulate` runs its chunks on:
        the problem and controls are sent to the workers once, not with every chunk."""
        shared = self.client.scatter([problem, controls], broadcast=True, hash=False)
        return _Pool(self.client, shared), chunk

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


_TUNED = False


def _tune_allocator() -> None:
    """Dask starts its workers with MALLOC_TRIM_THRESHOLD_ set, which turns off glibc's
    adaptive mmap threshold: then every block array (256 KB) is mapped and unmapped, and a
    chunk took 4x as long as in a local process (0.25 s against 0.06 s for
    underwater_feasible). Heap allocation for arrays up to 64 MB and trimming above 256 MB
    restore it (0.065-0.08 s). Elsewhere than glibc this does nothing."""
    global _TUNED
    if _TUNED:
        return
    _TUNED = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 1 << 26)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 1 << 28)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


def chunk(problem: Any, controls: Any, size: int, stream: Any, keep: int, build: bool = False) -> Any:
    """One chunk of the Monte Carlo, as a Dask task (in the compiled kernel where the worker
    has it or, with ``build``, can build it)."""
    from riskplan.verify.montecarlo import _simulate_chunk

    _tune_allocator()
    return _simulate_chunk(problem, controls, size, stream, keep, build)


class _Pool:
    def __init__(self, client: Any, shared: list[Any]):
        self.client = client
        self.shared = shared

    def submit(self, task: Any, *args: Any) -> Any:
        return self.client.submit(task, *self.shared, *args, pure=False)

    def __enter__(self) -> _Pool:
        return self

    def __exit__(self, *exc: Any) -> None:
        return None


@contextlib.contextmanager
def open_scheduler(address: str, workers: int | None = None) -> Iterator[Scheduler]:
    """A Dask scheduler for the Monte Carlo; ``workers`` sizes a local cluster (default: the
    cores, at most 8)."""
    check_address(address)
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--scheduler needs Dask, which is not installed", hint=INSTALL_HINT) from None
    from riskplan.parallel import default_jobs

    cluster = None
    try:
        if address == "local":
            cluster = LocalCluster(n_workers=workers or default_jobs(), threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise InputError(f"could not reach the Dask scheduler at {address}: {exc}",
                         hint="check the address and that the scheduler is running") from None
    scheduler = Scheduler(client, cluster)
    try:
        yield scheduler
    finally:
        scheduler.close()
