"""Run planned runs somewhere and hand their outcomes back: the local process pool.

Dispatch knows nothing of algorithms or storage. Each run gets a process of its own (from a
forkserver that has imported the runner once), one torch thread, and a pipe for its result;
so a run that raises, or whose process dies (segfault, out of memory, killed), is reported as
failed with its error while the other runs go on. Results come back to the caller, which
writes the store.

Fault injection for tests and demos: ``UGVBENCH_FAULT="MODE:SEED"`` makes every run with that
seed fail inside its worker, by raising (``raise``), exiting without a result (``die``) or
being killed by SIGKILL (``kill``).
"""

from __future__ import annotations

import io
import multiprocessing as mp
import os
import signal
import socket
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from contextlib import nullcontext, suppress
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

import torch

from ugvbench.experiment.checkpoint import Checkpointing, stop_on_signals
from ugvbench.experiment.runner import RunConfig, RunResult, run
from ugvbench.experiment.spec import PlannedRun

__all__ = [
    "LOCAL_HEAD",
    "RAY_PROBE_S",
    "LocalPool",
    "Outcome",
    "RayPool",
    "check_ray_address",
    "run_portable",
]


@dataclass
class Outcome:
    """What became of one run."""

    run: PlannedRun
    result: RunResult | None
    error: str | None
    started: str

    @property
    def ok(self) -> bool:
        """Whether the run finished with a result."""
        return self.result is not None


#: ``on_progress(run, episodes done, episodes, batch return, last evaluation return)``
ProgressFn = Callable[[PlannedRun, int, int, float, float], None]
#: What a run does beside training, as :func:`run_portable`'s keyword arguments:
#: ``checkpoint`` (:class:`Checkpointing`'s arguments) and ``tensorboard`` (a folder).
ExtrasFn = Callable[[PlannedRun], dict[str, Any]]
#: Seconds a worker has, once asked to stop, to checkpoint before it is killed.
STOP_GRACE_S = 120.0


def _inject_fault(spec: str, seed: int) -> None:
    mode, _, target = spec.partition(":")
    if not spec or target != str(seed):
        return
    if mode == "raise":
        raise RuntimeError(f"injected fault (UGVBENCH_FAULT={spec})")
    if mode == "die":
        os._exit(3)
    if mode == "kill":
        os.kill(os.getpid(), signal.SIGKILL)


def run_portable(
    config: dict[str, Any],
    fault: str = "",
    progress: Callable[[int, int, float, float], None] | None = None,
    checkpoint: dict[str, Any] | None = None,
    tensorboard: str | None = None,
    algo_config: Any = None,
) -> tuple[RunResult, bytes]:
    """Run a config and return its result with the weights as ``torch.save`` bytes (to send).

    Torch's multiprocessing pickler would share tensors through file descriptors of the
    worker, which exits; bytes travel anywhere (a pipe, Ray's object store). ``checkpoint``:
    :class:`Checkpointing`'s arguments (the run's folder, its cadence, whether to resume); a
    SIGINT or SIGTERM then checkpoints at the next batch end and stops the run
    (:class:`Interrupted`). ``tensorboard``: a folder for the run's TensorBoard logs.
    ``algo_config``: the method's config made when the run was planned (its
    :attr:`RunConfig.method_config`), so that the worker does not make it again.
    """
    _inject_fault(fault, config["seed"])
    torch.set_num_threads(1)
    board = Path(tensorboard) if tensorboard else None
    saving = Checkpointing(**checkpoint) if checkpoint is not None else None
    main = threading.current_thread() is threading.main_thread()  # where signals can be caught
    with stop_on_signals(saving.stop) if saving is not None and main else nullcontext():
        cfg = RunConfig(**config, algo_config=algo_config)
        result = run(cfg, progress=progress, checkpoint=saving, tensorboard=board)
    buf = io.BytesIO()
    torch.save(result.policy, buf)
    result.policy = {}
    return result, buf.getvalue()


def _extras(r: PlannedRun, extras: ExtrasFn) -> dict[str, Any]:
    """:func:`run_portable`'s keyword arguments for ``r``: ``extras``' and its method config."""
    return {**extras(r), "algo_config": r.config.method_config}


def _restore(payload: tuple[RunResult, bytes]) -> RunResult:
    result, weights = payload
    result.policy = torch.load(io.BytesIO(weights), weights_only=True)
    return result


def _worker(
    config: dict[str, Any],
    conn: Connection,
    progress: Any,
    key: int,
    fault: str,
    extras: dict[str, Any],
) -> None:
    """Run one config in this process and send ("ok", RunResult) or ("error", traceback).
    A parent gone before the result is sent (the whole sweep's process group stopped by a
    signal: the run checkpointed first) is no second error: nothing is left to tell."""
    try:
        last = [0.0]

        def report(done: int, total: int, ret: float, evaluation: float) -> None:
            now = time.monotonic()
            if now - last[0] > 0.25 or done == total:
                last[0] = now
                progress.put((key, done, total, ret, evaluation))

        _send(conn, ("ok", run_portable(config, fault, report, **extras)))
    except BaseException:  # report everything, KeyboardInterrupt included
        _send(conn, ("error", traceback.format_exc()))
    finally:
        conn.close()


def _send(conn: Connection, message: tuple[str, Any]) -> None:
    """Send ``message`` to the sweep; nothing if the sweep has gone (its end of the pipe
    closed)."""
    with suppress(BrokenPipeError, ConnectionResetError):
        conn.send(message)


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else -code
        return f"worker died (signal {name})"
    return f"worker died without a result (exit code {code})"


class LocalPool:
    """Up to ``workers`` runs at a time, one process each."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self._ctx = mp.get_context("forkserver")
        self._ctx.set_forkserver_preload(["ugvbench.experiment.runner"])

    def execute(
        self,
        runs: list[PlannedRun],
        on_start: Callable[[PlannedRun], None],
        on_progress: ProgressFn,
        on_done: Callable[[Outcome], None],
        extras: ExtrasFn | None = None,
    ) -> None:
        """Run everything; call back as runs start, progress and end (in this process).
        ``extras(run)``: where each run checkpoints and logs (:data:`ExtrasFn`); interrupted,
        each running run is asked to stop (SIGTERM), checkpoints and ends within
        :data:`STOP_GRACE_S`."""
        pending = deque(enumerate(runs))
        more = extras or (lambda r: {})
        fault = os.environ.get("UGVBENCH_FAULT", "")  # read here: workers fork from a server
        progress = self._ctx.Queue()
        active: dict[int, tuple[Any, Connection, PlannedRun, str]] = {}
        try:
            while pending or active:
                while pending and len(active) < self.workers:
                    key, r = pending.popleft()
                    parent, child = self._ctx.Pipe(duplex=False)
                    proc = self._ctx.Process(
                        target=_worker,
                        args=(asdict(r.config), child, progress, key, fault, _extras(r, more)),
                        daemon=True,
                    )
                    proc.start()
                    child.close()
                    active[key] = (proc, parent, r, datetime.now(UTC).isoformat())
                    on_start(r)
                waitables = [c for _, c, _, _ in active.values()]
                waitables += [p.sentinel for p, _, _, _ in active.values()]
                wait(waitables, timeout=0.2)
                while not progress.empty():
                    key, *values = progress.get_nowait()
                    if key in active:
                        on_progress(active[key][2], *values)
                for key in list(active):
                    proc, conn, r, started = active[key]
                    outcome = self._collect(proc, conn, r, started)
                    if outcome is not None:
                        del active[key]
                        on_done(outcome)
        finally:
            for proc, _, _, _ in active.values():  # interrupted: checkpoint and stop
                proc.terminate()
            deadline = time.monotonic() + STOP_GRACE_S
            for proc, conn, _, _ in active.values():
                proc.join(timeout=max(0.0, deadline - time.monotonic()))
                if proc.is_alive():
                    proc.kill()
                    proc.join(timeout=5)
                conn.close()
            progress.close()

    @staticmethod
    def _collect(proc: Any, conn: Connection, r: PlannedRun, started: str) -> Outcome | None:
        """The outcome of a finished worker, or None while it still runs."""
        if conn.poll():
            try:
                kind, payload = conn.recv()
            except (EOFError, OSError):
                kind, payload = "error", None
            proc.join(timeout=30)
            conn.close()
            if kind == "ok":
                return Outcome(r, _restore(payload), None, started)
            return Outcome(r, None, payload or _exit_reason(proc.exitcode), started)
        if not proc.is_alive():
            proc.join()
            conn.close()
            return Outcome(r, None, _exit_reason(proc.exitcode), started)
        return None


#: ``ray.init``'s arguments for the local head started when no ``--ray-address`` is given: a
#: new head (not one found on the machine), on the loopback interface, without the dashboard.
LOCAL_HEAD: dict[str, Any] = {
    "address": "local",
    "_node_ip_address": "127.0.0.1",
    "include_dashboard": False,
}


#: Seconds a ``--ray-address`` has to accept a TCP connection before the sweep is refused.
RAY_PROBE_S = 5.0


def check_ray_address(address: str, timeout: float = RAY_PROBE_S) -> None:
    """Refuse, within ``timeout`` seconds, a Ray address where nothing answers: ``ray.init``
    would wait on it for minutes. ``HOST:PORT`` (``[::1]:PORT``) and ``ray://HOST:PORT`` are
    probed with one TCP connection; ``auto`` and ``local`` are Ray's to resolve. A
    :class:`RuntimeError` naming the address and what to do otherwise."""
    if address in ("auto", "local"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    host = host.removeprefix("[").removesuffix("]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65_536:
        raise RuntimeError(
            f"--ray-address {address!r}: not a Ray cluster's address; give HOST:PORT (e.g. "
            "127.0.0.1:6379), ray://HOST:PORT or auto"
        )
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as err:
        why = (
            f"nothing answered within {timeout:g} s"
            if isinstance(err, TimeoutError)
            else err.strerror or str(err)
        )
        raise RuntimeError(
            f"--ray-address {address}: no Ray cluster answers there ({why}); start its head "
            "(`ray start --head --port=PORT`) or leave --ray-address out to start a local Ray "
            "(nothing was run)"
        ) from None


class RayPool:
    """The same runs as Ray tasks (one CPU each, no retries); results come back to the driver,
    which writes the store, so no shared file system is needed. Progress is per run.

    ``address``: a running cluster (``HOST:PORT``, or ``auto``; a sweep first checks that it
    answers within :data:`RAY_PROBE_S` seconds, :func:`check_ray_address`); None starts a new
    local Ray head bound to 127.0.0.1 with its dashboard off (:data:`LOCAL_HEAD`), so nothing
    listens on the machine's network interfaces. Every node needs ugvbench installed. A Ray
    cluster runs whatever it is sent: keep it on a trusted network (Ray's token
    authentication, on by default in recent releases, is one layer).
    """

    def __init__(self, address: str | None = None) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:  # pragma: no cover - depends on the installation
            raise RuntimeError("--backend ray needs Ray: pip install 'ugvbench[ray]'") from None
        self.address = address

    def execute(
        self,
        runs: list[PlannedRun],
        on_start: Callable[[PlannedRun], None],
        on_progress: ProgressFn,
        on_done: Callable[[Outcome], None],
        extras: ExtrasFn | None = None,
    ) -> None:
        """Submit every run, then hand back outcomes as they finish; ``extras`` as for
        :meth:`LocalPool.execute` (its folders are paths on the node that runs the task: a
        run resumes from its checkpoint where the node shares the store's file system)."""
        import ray

        fault = os.environ.get("UGVBENCH_FAULT", "")
        where = {"address": self.address} if self.address else LOCAL_HEAD
        ray.init(**where, logging_level="ERROR", log_to_driver=False)
        refs: dict[Any, PlannedRun] = {}
        try:
            task = ray.remote(num_cpus=1, max_retries=0)(run_portable)
            started = datetime.now(UTC).isoformat()
            for r in runs:
                more = _extras(r, extras or (lambda r: {}))
                refs[task.remote(asdict(r.config), fault, None, **more)] = r
                on_start(r)
            while refs:
                ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.5)
                for ref in ready:
                    r = refs.pop(ref)
                    try:
                        outcome = Outcome(r, _restore(ray.get(ref)), None, started)
                    except Exception as err:  # a raised task, a dead worker, a lost node
                        outcome = Outcome(r, None, f"{type(err).__name__}: {err}", started)
                    nan = float("nan")
                    on_progress(r, r.config.episodes, r.config.episodes, nan, nan)
                    on_done(outcome)
        finally:
            for ref in refs:  # interrupted: cancel what has not come back
                ray.cancel(ref, force=True)
            ray.shutdown()
