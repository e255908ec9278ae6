"""Where the runs of a campaign (campaign.py) are run: in this process, on a local process
pool (`workers` processes) or on a Dask distributed cluster (`scheduler`, the address of its
scheduler). Each run is computed from its draw alone, so every way yields the same results;
they arrive in the order the runs finish, and campaign.py puts them in order.

The controller under test is the generated C (c-rti). The library is built here first (cached
by the hash of its sources, cbuild.py), so that the pool's processes and the Dask workers on
this machine only load it; a worker on another machine builds it once in its own cache. Each
process (and each thread of a Dask worker: a controller's workspace belongs to one caller)
keeps its controllers for all the runs it is given.
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from multiprocessing import get_context
from typing import Iterator

from attitude_nmpc.config import Config
from attitude_nmpc.simulation.campaign import RunDraw, run_one

SCHEDULER_TIMEOUT = 10.0  # s to reach a Dask scheduler before giving up


class SchedulerError(RuntimeError):
    """The Dask scheduler could not be used (Dask missing, bad or unreachable address)."""


@dataclass(frozen=True)
class WorkerSetup:
    """What every worker needs besides a draw: the controller to build and the run length."""

    config: Config
    precision: str
    build_root: object  # a path or None (cbuild's default cache)
    steps: int
    delay_compensation: bool
    controller: str = "c-rti"  # or "pid", the firmware's PID (the motor-level plant)
    motors: object = None  # the motor-level plant's MotorOptions; None: the body-torque plant

    def make_controller(self, delayed: bool):
        """The controller of the runs that drew the input delay (delayed) or not: with
        delay_compensation, one with input_delay_steps matching it; without, the
        configuration's own. The pid controller has no delay to compensate."""
        if self.controller == "pid":
            from attitude_nmpc.controllers.pid import PidController
            return PidController(self.config)
        from attitude_nmpc.controllers.c_rti import CRtiController  # cffi and the build
        config = (self.config.with_changes(input_delay_steps=int(delayed))
                  if self.delay_compensation else self.config)
        return CRtiController(config, precision=self.precision, build_root=self.build_root)

    def make_controllers(self) -> dict:
        """The controller of each kind of run (input_delay False/True), one object for both
        when they are the same controller (pid, or without delay_compensation)."""
        if self.controller == "pid" or not self.delay_compensation:
            one = self.make_controller(False)
            return {False: one, True: one}
        return {delayed: self.make_controller(delayed) for delayed in (False, True)}

    def flown(self, draw: RunDraw) -> RunDraw:
        """The draw as the controller flies it: the pid runs in the firmware's loop, with no
        sample of delay."""
        if self.controller == "pid":
            return replace(draw, plant=replace(draw.plant, input_delay=False))
        return draw

    def run(self, controllers: dict, draw: RunDraw) -> dict:
        draw = self.flown(draw)
        return run_one(self.config, controllers[draw.plant.input_delay], draw, self.steps,
                       self.motors)


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# -- the local process pool -----------------------------------------------------------------
_process: dict = {}


def _start_process(setup: WorkerSetup) -> None:
    """In each pool process: load the controllers once (the libraries are already built)."""
    _process.update(setup=setup, controllers=setup.make_controllers())


def _run_in_process(draw: RunDraw) -> dict:
    return _process["setup"].run(_process["controllers"], draw)


def _run_on_pool(setup: WorkerSetup, draws: list[RunDraw], workers: int,
                 controllers: dict) -> Iterator[dict]:
    if workers == 1:
        for draw in draws:
            yield setup.run(controllers, draw)
        return
    # spawn: fresh interpreters, whatever threads this process runs (tqdm's monitor)
    with ProcessPoolExecutor(max_workers=min(workers, len(draws)), mp_context=get_context(
            "spawn"), initializer=_start_process, initargs=(setup,)) as pool:
        for future in as_completed([pool.submit(_run_in_process, d) for d in draws]):
            yield future.result()


# -- a Dask cluster -------------------------------------------------------------------------
_threads = threading.local()  # per worker thread: {setup: controllers}


def run_on_dask_worker(setup: WorkerSetup, draw: RunDraw) -> dict:
    """A Dask task: run one draw with this thread's controllers, made at its first task."""
    cache = getattr(_threads, "controllers", None)
    if cache is None:
        cache = _threads.controllers = {}
    if setup not in cache:
        cache[setup] = setup.make_controllers()
    return setup.run(cache[setup], draw)


def connect(address: str, timeout: float = SCHEDULER_TIMEOUT):
    """A dask.distributed.Client of the scheduler at `address`, or SchedulerError."""
    try:
        from dask.distributed import Client
    except ImportError as exc:
        raise SchedulerError(f"--scheduler needs dask.distributed ({exc}); install it with "
                             "pip install 'dask[distributed]'") from exc
    try:
        return Client(address, timeout=timeout)
    except (ValueError, TypeError) as exc:
        raise SchedulerError(f"bad Dask scheduler address {address!r}: {exc}") from exc
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"cannot reach the Dask scheduler at {address!r} within "
                             f"{timeout:g} s: {exc}") from exc


def _run_on_dask(setup: WorkerSetup, draws: list[RunDraw], client) -> Iterator[dict]:
    from dask.distributed import as_completed as dask_completed
    shared = client.scatter(setup, broadcast=True)  # one copy per worker, not per task
    futures = [client.submit(run_on_dask_worker, shared, draw, pure=False) for draw in draws]
    for future in dask_completed(futures):
        yield future.result()


def run_draws(setup: WorkerSetup, draws: list[RunDraw], workers: int,
              scheduler: str | None = None) -> Iterator[dict]:
    """The results of the draws, as the runs finish: on the Dask cluster of `scheduler`, or
    on `workers` local processes (1: in this process)."""
    client = None if scheduler is None else connect(scheduler)  # before the build: fail early
    try:
        # Built here, once (cached by the hash of its sources): the workers only load it.
        controllers = setup.make_controllers()
        if client is not None:
            yield from _run_on_dask(setup, draws, client)
        else:
            yield from _run_on_pool(setup, draws, workers, controllers)
    finally:
        if client is not None:
            client.close()
