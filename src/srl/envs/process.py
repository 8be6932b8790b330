"""An environment in a process of its own, behind the same interface.

gymnasium's MuJoCo renderer makes its EGL context current only when it creates it, so MetaWorld and
Adroit environments sharing a process draw into whichever context was made current last, and mixing them
with dm_control corrupts both (measured: a mean pixel error of 80/255). One rendering
environment per process removes the problem for every combination of suites, whatever each library does
with its contexts. The child is a fresh interpreter (a forked one would inherit the parent's GL state and
torch threads; multiprocessing's ``spawn`` would re-run the user's main script), and every call is one
pickled message over a socket pair: observations are small (one 84x84 frame).
"""

import importlib
import os
import socket
import subprocess
import sys
import traceback
from multiprocessing.connection import Connection

from srl.errors import UserError

_CALLS = ("reset", "step", "render", "get_rng_state", "set_rng_state", "take_render_seconds", "true_state")


def serve(fd):
    """The child's side: build the env the first message names, then answer calls until ``close``."""
    conn = Connection(fd)
    module, class_name, kwargs = conn.recv()
    try:
        from srl.envs.base import time_renders

        env = time_renders(getattr(importlib.import_module(module), class_name)(**kwargs))
        conn.send((True, (env.observation_space, env.action_space)))
    except Exception as error:  # noqa: BLE001 - every failure goes back to the parent
        conn.send((False, _portable(error)))
        return
    while True:
        try:
            method, args, kwargs = conn.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if method == "close":
            env.close()
            try:
                conn.send((True, None))
            except OSError:  # the parent asked and left (it exited right after closing its envs): all done
                pass
            break
        try:
            conn.send((True, getattr(env, method)(*args, **kwargs)))
        except Exception as error:  # noqa: BLE001
            conn.send((False, _portable(error)))


def _portable(error):
    """The exception itself when it pickles (UserError, ValueError, ...), else a RuntimeError with its text."""
    import pickle

    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # noqa: BLE001
        return RuntimeError("".join(traceback.format_exception_only(type(error), error)).strip())


class ProcessEnv:
    """``ProcessEnv("srl.envs.metaworld", "MetaWorldEnv", name="pick-place", seed=1, ...)``."""

    def __init__(self, module, class_name, /, **kwargs):
        self.description = f"{module}.{class_name}({kwargs.get('name', '')!r})"
        mine, theirs = socket.socketpair()
        self._process = subprocess.Popen(
            [sys.executable, "-c", f"from srl.envs.process import serve; serve({theirs.fileno()})"],
            pass_fds=(theirs.fileno(),), env=os.environ.copy())
        theirs.close()
        self._conn = Connection(mine.detach())
        self._conn.send((module, class_name, kwargs))
        self.observation_space, self.action_space = self._receive()

    def __getattr__(self, method):
        if method in _CALLS:
            return lambda *args, **kwargs: self._call(method, *args, **kwargs)
        raise AttributeError(method)

    def _call(self, method, *args, **kwargs):
        self.send(method, *args, **kwargs)
        return self._receive()

    def send(self, method, *args, **kwargs):
        """Start a call without waiting for it (:meth:`receive` takes its answer): N environments step at once."""
        if self._conn is None:
            raise RuntimeError(f"{self.description} is closed")
        self._conn.send((method, args, kwargs))

    def receive(self):
        return self._receive()

    def _receive(self):
        try:
            ok, value = self._conn.recv()
        except (EOFError, ConnectionResetError):
            try:
                code = self._process.wait(5)
            except subprocess.TimeoutExpired:
                code = None
            raise UserError(f"the process of {self.description} died (exit code {code}); the last checkpoint is "
                            "intact: relaunch the same command to resume") from None
        if not ok:
            raise value
        return value

    def close(self):
        if self._conn is None:
            return
        try:
            self._call("close")
        except (UserError, BrokenPipeError, OSError):
            pass  # already gone: nothing left to release
        self._conn.close()
        self._conn = None
        try:
            self._process.wait(10)
        except subprocess.TimeoutExpired:
            self._process.kill()
