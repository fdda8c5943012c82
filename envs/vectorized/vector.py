"""A native vector env: N legged robots in one Gymnasium ``VectorEnv``, spread over processes.

``gym.make_vec(id, num_envs=N)`` on a so3loco id makes a :class:`LeggedVectorEnv` (the ids
register it as their ``vector_entry_point``): the N envs are split into ``workers`` shards
(by default one per core the process may run on, at most N),
one per process, and each shard steps its envs one after the other with the same code in
either case. The first shard runs in this process, while the ``workers - 1`` worker processes
step theirs (``workers=1``: no other process, no copying at all): the calling process is
itself a worker, so ``workers`` processes keep ``workers`` cores busy, with no idle driver
beside them taking a core's share for its sends, unpickling and joining. It behaves as Gymnasium's
``SyncVectorEnv`` of the same envs does:

* seeds: ``reset(seed=s)`` seeds env i with ``s + i``; a list gives one seed per env;
* autoreset: ``"next_step"`` (Gymnasium's default: the step after an episode ends resets that
  env, ignores its action and returns reward 0) or ``"same_step"`` (the env resets at once;
  ``info["final_obs"]`` and ``info["final_info"]`` hold the end of the episode);
* the time limit: ``max_episode_steps`` (the registered length by default) truncates;
* ``info``: Gymnasium's vector layout, each key an array over the envs with a ``_key`` mask
  (:func:`~.vector_infos.unpack_infos`); :meth:`LeggedVectorEnv.step_envs` gives each env's
  own info dict instead.

A process waiting for the others polls for up to ``spin_wait`` seconds before it sleeps
(:data:`SPIN_WAIT`). A worker that does not answer within ``timeout`` seconds (a stopped or
hung process; :data:`TIMEOUT` by default) is named, and the vector env closes. ``close()``
from another thread waits for the command in flight to finish, then closes; a later call
says the env is closed.

Env i of a vector env is the single env ``gym.make(id, **kwargs)`` reset with the same seed,
observation for observation (``tests/test_vector.py``).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..arguments import check_int, check_number
from .vector_infos import pack_infos, unpack_infos

__all__ = ["LeggedVectorEnv", "AUTORESET_MODES"]

AUTORESET_MODES = {
    "next_step": AutoresetMode.NEXT_STEP,
    "same_step": AutoresetMode.SAME_STEP,
}
"""The autoreset modes a :class:`LeggedVectorEnv` implements, by name; the
``gymnasium.vector.AutoresetMode`` members and their values ("NextStep") are taken too."""


SPIN_WAIT = 0.005
"""Seconds a process of a vector env waiting for the others polls before it sleeps (the
default where every process has a core of its own). On this project's 2-core machine a
process that sleeps between the lockstep steps computes its next step slower than one that
never waits; ``so3loco bench vec --spin-wait 0,0.005`` measures both."""


TIMEOUT = 60.0
"""Seconds the vector env waits for a worker's answer to one command before it names the
worker and closes (``timeout=``); far above any step (milliseconds) or reset."""


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _autoreset_mode(value) -> AutoresetMode:
    if isinstance(value, str) and value in AUTORESET_MODES:
        return AUTORESET_MODES[value]
    for mode in AUTORESET_MODES.values():
        if value is mode or value == mode.value:
            return mode
    raise ValueError(f"unknown autoreset_mode {value!r}; valid: {list(AUTORESET_MODES)}")


class _Shard:
    """Envs stepped one after the other in one process, with autoreset and the time limit.

    Returns batched arrays and the shard's infos packed for Gymnasium's vector layout
    (:func:`~.vector_infos.pack_infos`; or, with ``stacked=False``, as each env's own dict).
    """

    def __init__(
        self, n: int, env_kwargs: dict, max_episode_steps: int | None, mode: AutoresetMode
    ):
        from ..legged_env import LeggedEnv

        self.num_envs = n
        self.envs = [LeggedEnv(**env_kwargs) for _ in range(n)]
        self.mode = mode
        # per env, as Python lists: read and written once per env per step, where a numpy
        # scalar access costs more than the rest of the loop's bookkeeping
        self.elapsed = [0] * n
        self.ended = [False] * n  # next_step: reset on the next step
        self._limit = -1 if max_episode_steps is None else max_episode_steps  # -1: none

    def reset(self, seeds: list, options: dict | None):
        obs, infos = [], []
        for env, seed in zip(self.envs, seeds, strict=True):
            o, info = env.reset(seed=seed, options=options)
            obs.append(o)
            infos.append(info)
        self.elapsed = [0] * self.num_envs
        self.ended = [False] * self.num_envs
        return np.stack(obs), pack_infos(infos)

    def step(self, actions: np.ndarray, stacked: bool = True):
        """One step of every env; ``stacked=False`` returns the envs' own info dicts, a list."""
        n = self.num_envs
        obs = []
        rewards = [0.0] * n
        terminated = [False] * n
        truncated = [False] * n
        infos: list[dict[str, Any]] = []
        elapsed, ended, limit = self.elapsed, self.ended, self._limit
        same_step = self.mode is AutoresetMode.SAME_STEP
        for i, env in enumerate(self.envs):
            if ended[i]:  # next_step autoreset
                o, info = env.reset()
                elapsed[i] = 0
                ended[i] = False
            else:
                o, r, term, trunc, info = env.step(actions[i])
                elapsed[i] += 1
                trunc = bool(trunc) or elapsed[i] == limit
                rewards[i], terminated[i], truncated[i] = r, term, trunc
                if term or trunc:
                    if same_step:
                        final = {"final_obs": o, "final_info": info}
                        o, info = env.reset()
                        elapsed[i] = 0
                        info = {**final, **info}
                    else:
                        ended[i] = True
            obs.append(o)
            infos.append(info)
        return (
            np.array(obs),  # the envs' observations share one shape: one C-level call
            np.array(rewards, dtype=np.float64),
            np.array(terminated, dtype=bool),
            np.array(truncated, dtype=bool),
            (pack_infos(infos) if stacked else infos),
        )

    def call(self, name: str, args: tuple, kwargs: dict) -> list:
        out = []
        for env in self.envs:
            attr = getattr(env, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return out

    def set_attr(self, name: str, values: list) -> None:
        for env, value in zip(self.envs, values, strict=True):
            setattr(env, name, value)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _wait(conn, spin: float, timeout: float | None = None) -> bool:
    """Until ``conn`` has something to read: polling for up to ``spin`` seconds, then asleep
    (at most ``timeout`` seconds in all; None: no limit). False when the time ran out."""
    if spin > 0.0:
        deadline = time.perf_counter() + spin
        while time.perf_counter() < deadline:
            if conn.poll(0):
                return True
    return conn.poll(None if timeout is None else max(timeout - spin, 0.0))


def _die_with(parent_pid: int, inherited) -> None:
    """Make this worker end when its driver does, whatever kills the driver: on Linux the
    kernel sends SIGKILL when the thread that started the worker ends (``PR_SET_PDEATHSIG``;
    so a vector env made in a thread lives as long as that thread); everywhere, the driver's
    ends of the pipes that a forked worker inherited are closed here, so that a driver's
    death shows as the pipe's end (``EOFError``) in ``recv``."""
    for end in inherited:
        end.close()
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:  # the driver died before the signal was armed
        os._exit(1)


def _worker(
    conn, n, env_kwargs, max_episode_steps, mode, spin=0.0, parent_pid=None, inherited=()
) -> None:
    """A shard in its own process: runs the commands the vector env sends over ``conn``."""
    if parent_pid is not None:
        _die_with(parent_pid, inherited)
    import so3loco.envs  # noqa: F401  (a spawned process registers the ids; forked: a no-op)

    try:
        shard = _Shard(n, env_kwargs, max_episode_steps, mode)
        conn.send(("ok", None))
    except Exception:
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            _wait(conn, spin)
            command, payload = conn.recv()
        except (EOFError, OSError):  # the driver is gone
            shard.close()
            return
        if command == "close":
            shard.close()
            conn.send(("ok", None))
            return
        try:
            result = getattr(shard, command)(*payload)
        except Exception as exc:  # the caller's to see, as one process would raise it
            conn.send(("raised", _portable(exc)))
            continue
        conn.send(("ok", result))


def _portable(exc: Exception) -> Exception:
    """``exc`` if it pickles (so the driver raises the same type and message), else a
    ``RuntimeError`` with its type, message and traceback."""
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        text = "".join(traceback.format_exception(exc))
        return RuntimeError(f"{type(exc).__name__}: {exc}\n{text}")


class LeggedVectorEnv(VectorEnv):
    """N so3loco envs with the same kwargs, stepped in ``workers`` processes.

    Args:
        num_envs: N ≥ 1.
        max_episode_steps: the time limit per episode (None: none); ``gym.make_vec`` passes
            the registered one.
        autoreset_mode: one of :data:`AUTORESET_MODES`.
        workers: processes the envs are split over, this one included (1: this process
            alone); at most ``num_envs``. None (the default): one per core this process
            may run on (its CPU affinity), at most ``num_envs``.
        spin_wait: seconds a waiting process polls before it sleeps (:data:`SPIN_WAIT` where
            each process has a core of its own, else 0: sleep at once).
        timeout: seconds to wait for a worker's answer to one command (:data:`TIMEOUT`).
        **env_kwargs: what :class:`~so3loco.envs.LeggedEnv` takes, the same for every env.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"]}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        workers: int | None = None,
        spin_wait: float | None = None,
        timeout: float = TIMEOUT,
        **env_kwargs,
    ):
        import threading

        from ..legged_env import LeggedEnv

        self._timeout = check_number("timeout", timeout, minimum=0.0, exclusive_minimum=True)
        self._lock = threading.RLock()  # one command at a time; close() waits for it
        num_envs = check_int("num_envs", num_envs, 1)
        if workers is None:
            workers = min(_cores(), num_envs)
        workers = check_int("workers", workers, 1, num_envs)
        if spin_wait is None:  # spin only where every process has a core of its own
            spin_wait = SPIN_WAIT if 1 < workers <= _cores() else 0.0
        self._spin = check_number("spin_wait", spin_wait, minimum=0.0)
        if max_episode_steps is not None:
            max_episode_steps = check_int("max_episode_steps", max_episode_steps, 1)
        mode = _autoreset_mode(autoreset_mode)
        self.num_envs = num_envs
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = env_kwargs.get("render_mode")
        base, rest = divmod(num_envs, workers)
        self._sizes = [base + (i < rest) for i in range(workers)]
        self._local: _Shard | None = None
        self._conns: list = []
        self._procs: list = []
        self._closed = False
        # fork: a worker starts as a copy of this process, with no re-import of the user's
        # script (spawn would need its `if __name__ == "__main__"` guard); the workers start
        # before this process builds its own shard, so they do not copy its envs
        if workers > 1:
            LeggedEnv(**env_kwargs)  # checks the kwargs here, with a clear error
            methods = mp.get_all_start_methods()
            ctx = mp.get_context("fork" if "fork" in methods else "spawn")
            forked = ctx.get_start_method() == "fork"
            for size in self._sizes[1:]:
                parent, child = ctx.Pipe()
                inherited = (*self._conns, parent) if forked else ()
                proc = ctx.Process(
                    target=_worker,
                    args=(
                        child,
                        size,
                        env_kwargs,
                        max_episode_steps,
                        mode,
                        self._spin,
                        os.getpid(),
                        inherited,
                    ),
                    daemon=True,
                )
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
        try:
            self._local = _Shard(self._sizes[0], env_kwargs, max_episode_steps, mode)
        except BaseException:
            self.close()
            raise
        self._gather()  # the workers' "ok", or their errors (which close every process)
        probe = self._local.envs[0]
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.obs_layout = probe.obs_layout
        self._bounds = np.cumsum([0] + self._sizes)

    # -- running the shards -----------------------------------------------------------------
    @property
    def spin_wait(self) -> float:
        """Seconds a waiting process polls before it sleeps (the ``spin_wait`` it was made
        with, or the default that applied)."""
        return self._spin

    @property
    def shard_sizes(self) -> list[int]:
        """How many envs each process steps, this one's first."""
        return list(self._sizes)

    @property
    def worker_processes(self) -> list:
        """The worker processes (``multiprocessing.Process``), one per shard after this
        process's own."""
        return list(self._procs)

    def _gather(self, raised: BaseException | None = None) -> list:
        """Every worker's answer to the command in flight. An exception a worker's envs
        raised (or ``raised``, this process's own) is raised again here, the first one, after
        all have answered: the env stays usable, as one process would. A worker that died,
        or failed to start, or did not answer within the timeout (it is killed then), closes
        the vector env."""
        results, errors = [], []
        for i, conn in enumerate(self._conns):
            try:
                if not _wait(conn, self._spin, self._timeout):
                    proc = self._procs[i]
                    proc.kill()  # SIGKILL: it ends a stopped process too, at once
                    proc.join(timeout=1)
                    self._close_now()
                    raise RuntimeError(
                        f"so3loco vector env worker {i} (pid {proc.pid}) did not answer in "
                        f"{self._timeout:g} s (stopped or hung?); the vector env is closed"
                    )
                status, payload = conn.recv()
            except (EOFError, ConnectionResetError):
                code = self._procs[i].exitcode if i < len(self._procs) else None
                status, payload = "error", f"the process ended (exit code {code})"
            if status == "error":
                errors.append(f"worker {i}:\n{payload}")
            elif status == "raised" and raised is None:
                raised = payload
            results.append(payload)
        if errors:
            self._close_now()
            raise RuntimeError("a so3loco vector env worker failed:\n" + "\n".join(errors))
        if raised is not None:
            raise raised
        return results

    def _run(self, command: str, per_shard: list[tuple]) -> list:
        """``command`` on every shard: sent to the workers, run on this process's shard while
        they work, then their results gathered (after a local error too, so that the pipes
        stay in step)."""
        with self._lock:
            if self._closed:
                raise RuntimeError("the vector env is closed")
            return self._run_locked(command, per_shard)

    def _run_locked(self, command: str, per_shard: list[tuple]) -> list:
        for i, (conn, payload) in enumerate(zip(self._conns, per_shard[1:], strict=True)):
            try:
                conn.send((command, payload))
            except (BrokenPipeError, ConnectionResetError, EOFError):
                proc = self._procs[i]
                proc.join(timeout=1)
                self._close_now()
                raise RuntimeError(
                    f"so3loco vector env worker {i} (pid {proc.pid}) has died (exit code "
                    f"{proc.exitcode}); the vector env is closed"
                ) from None
        try:
            local = getattr(self._local, command)(*per_shard[0])
        except BaseException as exc:  # the workers' answers are read first: the pipes stay in step
            self._gather(raised=exc)
            raise
        return [local, *self._gather()]

    def _split(self, items) -> list:
        if not self._conns:
            return [items]
        b = self._bounds
        return [items[b[i] : b[i + 1]] for i in range(len(self._sizes))]

    # -- Gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset every env; the seeds and ``options`` are checked here, before any shard
        sees them, so that a bad one is a ``ValueError`` and the env stays usable."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, bool) or not isinstance(seed, (int, np.integer, list, tuple)):
            raise ValueError(
                f"seed must be a non-negative integer, a list of one per env, or None; "
                f"got {seed!r} ({type(seed).__name__})"
            )
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            if seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"seed as a list needs one seed per env ({self.num_envs}), got {len(seeds)}"
                )
            for s in seeds:
                if s is not None and not (
                    isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0
                ):
                    raise ValueError(f"each seed must be a non-negative integer or None, got {s!r}")
        self._local.envs[0].check_reset_options(options)
        if options is not None and "reset_mask" in options:
            raise ValueError(
                "options['reset_mask'] is for the 'disabled' autoreset mode, which "
                f"LeggedVectorEnv does not implement; valid modes: {list(AUTORESET_MODES)}"
            )
        results = self._run("reset", [(s, options) for s in self._split(seeds)])
        obs = np.concatenate([r[0] for r in results])
        return obs, unpack_infos([r[1] for r in results])

    def step(self, actions):
        obs, rewards, terminated, truncated, parts = self._step(actions, True)
        return obs, rewards, terminated, truncated, unpack_infos(parts)

    def step_envs(self, actions):
        """:meth:`step` with each env's own info dict, a list of N, in place of Gymnasium's
        vector layout (what SB3's ``VecEnv`` wants: no stacking here to undo there). An env
        whose episode ended in the ``"same_step"`` mode has ``"final_obs"`` and
        ``"final_info"`` in its dict beside its reset's info, as the layout would have them."""
        obs, rewards, terminated, truncated, parts = self._step(actions, False)
        return obs, rewards, terminated, truncated, [info for part in parts for info in part]

    def _step(self, actions, stacked: bool):
        actions = np.asarray(actions)
        if actions.shape != self.action_space.shape:
            raise ValueError(
                f"actions have shape {actions.shape}, expected {self.action_space.shape}"
            )
        if actions.dtype.kind not in "fiu":  # refused here, before any shard sees them
            raise ValueError(f"actions must be real numbers, got an array of dtype {actions.dtype}")
        if not np.isfinite(actions).all():
            bad = int(np.argmax(~np.isfinite(actions).all(axis=tuple(range(1, actions.ndim)))))
            raise ValueError(f"actions must be finite: env {bad} got {actions[bad].tolist()}")
        results = self._run("step", [(a, stacked) for a in self._split(actions)])
        if len(results) == 1:  # one process: its arrays are the env's, nothing to join
            obs, rewards, terminated, truncated, info = results[0]
            return obs, rewards, terminated, truncated, [info]
        obs = np.concatenate([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        terminated = np.concatenate([r[2] for r in results])
        truncated = np.concatenate([r[3] for r in results])
        return obs, rewards, terminated, truncated, [r[4] for r in results]

    def call(self, name: str, *args, **kwargs) -> tuple:
        """``name`` of every env: called with the arguments if it is a method, else read."""
        results = self._run("call", [(name, args, kwargs)] * len(self._sizes))
        return tuple(x for part in results for x in part)

    def get_attr(self, name: str) -> tuple:
        return self.call(name)

    def set_attr(self, name: str, values) -> None:
        """Set ``name`` on every env, as ``SyncVectorEnv`` does: ``values`` a list or tuple of
        one value per env, or one value for all."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(
                f"set_attr needs one value per env ({self.num_envs}), got {len(values)}"
            )
        self._run("set_attr", [(name, list(part)) for part in self._split(list(values))])

    def render(self):
        return self.call("render")

    def close_extras(self, **kwargs) -> None:
        """Close every env and end the workers; from another thread, after the command in
        flight (which finishes normally)."""
        lock = getattr(self, "_lock", None)
        if lock is None:
            return self._close_now()
        with lock:
            self._close_now()

    def _close_now(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._local is not None:
            self._local.close()
        for conn in self._conns:
            try:
                conn.send(("close", ()))
                if conn.poll(5.0):  # a stopped worker answers nothing: killed below
                    conn.recv()
            except (BrokenPipeError, EOFError, ConnectionResetError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()  # SIGKILL: it ends a stopped process too
                proc.join(timeout=5)
