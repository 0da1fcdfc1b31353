"""The setup of a worker process of a sweep or of bench-scenes: a Dask preload module
(`dask_setup` runs in each worker, and again in a worker the nanny restarts, before its
first task).

A `LocalCluster` sets the worker's environment (`execute.WORKER_ENV`) only after the spawned
interpreter has imported the parent's main module, and with it amsip_pin and numba: numba
read its thread count (the cores) before `NUMBA_NUM_THREADS=1` was set. Left so, the first
multi-threaded kernel launches that many threads, and the next compilation in the process
(numba reloads its configuration from the environment then) raises ``RuntimeError: Cannot
set NUMBA_NUM_THREADS to a different value once the threads have been launched``: every
later run of that worker that compiles a kernel (the safety layer's, neo's) failed.
"""

from __future__ import annotations

from typing import Any


def prepare_worker() -> None:
    """Run only the serial kernels here (the parallelism is across runs), and make numba's
    configuration agree with the worker's environment while no thread has been launched."""
    from ...kinematics._compiled import HAVE_NUMBA, serial_process

    serial_process()
    if not HAVE_NUMBA:
        return
    from numba.core import config
    from numba.np.ufunc import parallel

    if not getattr(parallel, "_is_initialized", False):
        config.reload_config()


def dask_setup(worker: Any = None) -> None:
    """The Dask preload hook."""
    prepare_worker()
