"""Thread plumbing for the numba kernels: the threads of a rank, dynamic (work-stealing) chunk scheduling.

numba's ``prange`` splits an iteration range statically into one contiguous block per thread,
so a step takes as long as its slowest thread.  On a shared machine one of the threads often
shares its core with another process and runs at half speed: with static blocks 2 threads are
then no faster than 1.  Here each kernel runs
``prange(nthreads)`` and every thread repeatedly takes the next unprocessed chunk from a shared
counter (an atomic fetch-and-add), so a thread that gets less CPU simply processes fewer chunks.

Determinism: chunks are fixed by the data (never by the thread count or timing) and every
output element is written by exactly one chunk, computed from inputs only (per-particle
outputs, or per-chunk partial results reduced in chunk order afterwards).  Which thread ran a
chunk never changes a bit of the result.

Nothing here knows any physics.
"""
from __future__ import annotations

import functools
import os
import types as pytypes

import numba
import numpy as np
from numba import njit
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

CHUNK = 1024        # particles per chunk of the per-particle kernels


@intrinsic
def fetch_add(typingctx, arr, idx, val):
    """Atomic ``old = arr[idx]; arr[idx] += val; return old`` on an int64 array (seq_cst)."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64):
        return None
    sig = types.int64(arr, types.intp, types.int64)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]])
        return builder.atomic_rmw("add", ptr, args[2], "seq_cst")

    return sig, codegen


def nthreads() -> int:
    """Threads the next parallel kernel runs on (numba.get_num_threads(), outside jit code)."""
    return int(numba.get_num_threads())


def set_threads(k: int) -> None:
    """Threads of the parallel kernels called next from this Python thread."""
    numba.set_num_threads(int(k))


def set_rank_threads(threads: int, comm) -> int:
    """Sets the numba threads of this rank and returns their number: ``threads``, or for
    threads <= 0 the cores this process may run on shared among the node's ranks of ``comm``
    (an mpi4py communicator or None); at most NUMBA_NUM_THREADS, at least 1."""
    if threads <= 0:
        try:
            ncpu = len(os.sched_getaffinity(0))
        except AttributeError:
            ncpu = os.cpu_count() or 1
        local = 1
        if comm is not None and comm.Get_size() > 1:
            from mpi4py import MPI
            node = comm.Split_type(MPI.COMM_TYPE_SHARED)
            local = node.Get_size()
            node.Free()
        threads = max(1, ncpu // local)
    threads = max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(threads)
    return threads


def counter() -> np.ndarray:
    """A fresh shared chunk counter (pass one per kernel call)."""
    return np.zeros(1, np.int64)


def nchunks(n: int, chunk: int = CHUNK) -> int:
    return (int(n) + chunk - 1) // chunk


def _twin(fn, suffix):
    """A copy of a Python function under another qualified name (numba's on-disk cache is
    keyed on the qualified name, so the twin gets cache entries of its own)."""
    g = pytypes.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix, fn.__defaults__,
                             fn.__closure__)
    g.__qualname__ = fn.__qualname__ + suffix
    g.__module__ = fn.__module__
    g.__doc__ = fn.__doc__
    return g


def kernel(**flags):
    """Decorator for the threaded kernels (last two arguments: nthreads, counter): compiles the
    source twice, with ``parallel=True`` and as a plain loop (a twin with its own cache).
    The plain loop runs when an exact kernel is called for one thread.  Each parallel region needs every worker
    thread to be scheduled once, which under contention can take milliseconds; FluidSolver then
    runs whole steps on one thread
    (:class:`ThreadChoice`).

    Rule for bitwise reproducibility: with fastmath the two builds may round differently, so a fastmath kernel always runs its parallel build, whatever the number of
    threads.  Kernels without fastmath (exact: integers, copies, min/max, IEEE arithmetic)
    take the plain loop for nthreads == 1."""
    exact = not flags.get("fastmath", False)

    def deco(fn):
        par = njit(parallel=True, **flags)(fn)
        ser = njit(parallel=False, **flags)(_twin(fn, "_serial"))

        @functools.wraps(fn)
        def call(*args):
            if exact and args[-2] == 1:
                return ser(*args)
            return par(*args)
        call.par, call.ser = par, ser
        return call
    return deco


class ThreadChoice:
    """Whether to run a step on 1 thread or on all, chosen by measurement.

    A parallel region needs every worker thread to be scheduled.  On a quiet machine the step
    runs faster on 2 threads; when another process holds a core, the worker waits behind it
    and 2 threads are slower than 1 (the README's figures).  Neither fixed choice is right on a shared machine, so each
    step runs on the count whose exponentially averaged time per step (weight ``decay`` for
    the newest measurement) is lower, and every ``probe_every``-th step on the other count to
    keep its average current.  The choice changes timing only: every kernel is
    chunk-deterministic (this module's docstring) and the fastmath ones always run their
    parallel build, so results are bitwise the same.
    """
    def __init__(self, probe_every: int = 16, decay: float = 0.25):
        self.probe_every = int(probe_every)
        self.decay = float(decay)
        self.avg = {}
        self.calls = 0

    def pick(self, T: int) -> int:
        """Thread count for this step, out of 1 and T."""
        if T <= 1:
            return 1
        self.calls += 1
        for k in (1, T):                    # measure both before choosing
            if k not in self.avg:
                return k
        best = min((1, T), key=lambda k: self.avg[k])
        if self.calls % self.probe_every == 0:
            return T if best == 1 else 1
        return best

    def record(self, k: int, seconds: float) -> None:
        old = self.avg.get(k)
        self.avg[k] = seconds if old is None else old + self.decay * (seconds - old)
