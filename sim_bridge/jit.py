"""Compiled or plain Python: the one switch of every numba kernel in sim_bridge, autopilot and swarm.

Every kernel is written once, in the subset of Python that numba compiles, and decorated with
``jit.njit(...)`` (the options of ``numba.njit``: ``cache``, ``inline``, ``parallel``,
``fastmath``); a parallel loop is ``for i in jit.prange(n)``. When compiling is on, ``njit`` is
``numba.njit`` and ``prange`` is ``numba.prange``: the fast-time batch host and the world server,
which step thousands of frames a second, run machine code. When it is off, ``njit`` returns the
function itself and ``prange`` is ``range``: the same code runs as plain Python on numpy, and numba
is never imported. That is the live autopilot's way: it runs one airship at 10 Hz, where the plain
path takes about 0.4 ms a step (SMC and guidance), and without numba the process starts at once (no JIT,
no compile cache to warm, nothing to go stale) in a third of the memory (``import numba`` alone is
about 65 MiB resident). docs/installation.md has the figures.

Which way a process goes is decided once, the first time a kernel module asks (an ``njit`` or a
``prange``):

1. ``AIRSWARM_JIT`` in the environment, if set: ``1`` compiles, ``0`` runs plain Python (a user's
   override, in either direction, of what the entry point prefers);
2. else what the entry point asked for with ``prefer(compiled)`` before it imported any kernel
   (``python -m airswarm.live autopilot`` asks for plain Python);
3. else compiled.

Plain and compiled runs agree to rounding: no kernel uses ``fastmath``, so both do the same IEEE
operations in the same order (tests/unit/test_jit.py flies one closed-loop run both ways).
"""

from __future__ import annotations

import os

ENV_VAR = "AIRSWARM_JIT"
_OPTIONS = frozenset(
    ("cache", "inline", "parallel", "fastmath", "nogil", "boundscheck", "error_model")
)

_preferred: bool | None = None  # what the entry point asked for, if anything
_decided: bool | None = None  # the mode this process runs in, once a kernel asked


class JitModeError(ValueError):
    """``AIRSWARM_JIT`` holds something other than 0 or 1."""


def _from_env() -> bool | None:
    value = os.environ.get(ENV_VAR)
    if value is None or value.strip() == "":
        return None
    v = value.strip().lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off"):
        return False
    raise JitModeError(
        f"{ENV_VAR} must be 1 (compile the kernels) or 0 (plain Python), got {value!r}"
    )


def compiled() -> bool:
    """True if this process's kernels are numba-compiled; decides the mode if not yet decided."""
    global _decided
    if _decided is None:
        env = _from_env()
        _decided = env if env is not None else (_preferred if _preferred is not None else True)
    return _decided


def prefer(compiled_kernels: bool) -> None:
    """The entry point's choice, taken unless ``AIRSWARM_JIT`` says otherwise. It counts only if
    made before the first kernel module is imported: kernels already made stay as they are (a
    host that imported the world's modules and then runs an autopilot in-process keeps one mode)."""
    global _preferred
    _preferred = bool(compiled_kernels)


def njit(function=None, **options):
    """``numba.njit(**options)`` when compiling, else the function unchanged.

    Used bare (``@njit``) or with options (``@njit(cache=True, inline="always")``); a name that
    ``numba.njit`` would not take is refused either way, so a typo is caught on the plain path too.
    """
    unknown = set(options) - _OPTIONS
    if unknown:
        raise TypeError(f"njit got unknown options {sorted(unknown)}")
    if compiled():
        import numba

        decorator = numba.njit(**options)
    else:
        decorator = _plain
    return decorator if function is None else decorator(function)


def _plain(function):
    return function


def python_function(kernel):
    """The Python function behind a kernel (numba's ``py_func``), to make another kernel of it."""
    return getattr(kernel, "py_func", kernel)


def __getattr__(name: str):
    if name == "prange":  # resolved when a kernel module takes it, so that prefer() can come first
        if compiled():
            import numba

            return numba.prange
        return range
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
