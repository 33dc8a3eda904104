"""MuJoCo's stage timers, paused while this package steps a model.

MuJoCo times each stage of ``mj_step`` (``mjData.timer``) through its global callback ``mjcb_time``, and its
Python bindings install a steady-clock callback for it (found set right after ``import mujoco``). Every physics
step therefore reads the clock at the start and the end of each of its stages: on this project's rig (10
segments + the loading system, 20 steps an exchange) an exchange of MuJoCo's C step took 97.9 us with the clock
and 80.2 us without it (one process, alternating blocks of 2000 exchanges). Nothing in the dynamics reads a timer
(the stages only add to ``timer[i].duration``), so with the callback cleared the state is bit-identical and only
``duration`` stays 0 (``number`` still counts): ``tests/test_mj_timers.py`` holds both. The bindings'
``mujoco.set_mjcb_time(None)`` does not clear it in 4.0.1 (the durations kept growing), hence the pointer itself.

``pause()`` clears the callback and returns what was installed; ``resume(saved)`` puts it back. The rig pauses
around each exchange's steps only, so a user's own MuJoCo work in the same process keeps its timers. The pointer
is reached through ctypes in the loaded ``libmujoco`` (the same library the bindings use: ``dlopen`` of a loaded
path returns that copy). Where the library or its symbol cannot be found, both calls do nothing and the steps are
as fast as before. Threads that step models at once may leave the timers paused; that changes no result.
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco

_LIBRARY_PATTERNS = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")


def library() -> ctypes.CDLL | None:
    """The MuJoCo library the bindings loaded (``dlopen`` of its path returns that copy), or None where no file of
    the known names is found in the mujoco package."""
    folder = os.path.dirname(os.path.abspath(mujoco.__file__))
    for pattern in _LIBRARY_PATTERNS:
        for path in sorted(glob.glob(os.path.join(folder, pattern))):
            try:
                return ctypes.CDLL(path)
            except OSError:
                continue
    return None


def _callback_slot() -> ctypes.c_void_p | None:
    """The ``mjcb_time`` global of the loaded MuJoCo library as a ctypes pointer, or None where it is not found."""
    lib = library()
    if lib is None:
        return None
    try:
        return ctypes.c_void_p.in_dll(lib, "mjcb_time")
    except ValueError:
        return None


_SLOT = _callback_slot()


def available() -> bool:
    """Whether the timers can be paused here (the library's ``mjcb_time`` was found)."""
    return _SLOT is not None


def pause() -> int | None:
    """Clear MuJoCo's timer callback; returns the one that was installed (for ``resume``)."""
    slot = _SLOT
    if slot is None:
        return None
    saved = slot.value
    slot.value = None
    return saved


def resume(saved: int | None) -> None:
    """Put back the callback ``pause`` returned."""
    if _SLOT is not None:
        _SLOT.value = saved
