"""Can a compiled loop step the rig? MuJoCo's C library called from a numba kernel through ctypes, against the rig's
own exchange (``PhysicalSubstructure.set_command`` + ``_physics``), on the LC2 test rig.

The feasibility probe behind issue 12's "the whole exchange in one compiled call": the kernel calls libmujoco's
``mj_step`` (one physics step a call, ``n_substeps`` of them) and ``mj_forward`` with the raw ``mjModel*`` /
``mjData*`` of the bindings (``_address``), writes the command into ``mjData.ctrl`` and reads the load cell from
``sensordata`` (numpy views of the same memory), and toggles ``mjModel.opt.disableflags`` as the rig does (the
sensors and the constraint stage off over the substeps) through a pointer to that field, whose offset in
``mjModel`` is found by changing the field through the bindings and comparing the bytes (no header is parsed).
MuJoCo's stage timers are paused over both (``rthm_mj.tower.mj_timers``).

Prints whether the two give the same load-cell record and end state bit for bit, and the median cost of one
exchange each way (one core, ``--repeats`` alternating blocks of ``--exchanges``).

    python benchmarks/bench_compiled_rig_call.py [--exchanges 3000] [--repeats 5] [--cpu 0]
"""

from __future__ import annotations

import argparse
import ctypes
import os
import statistics
import time


def _flags_pointer(model):
    """A numpy int32 view of ``model.opt.disableflags`` in the model's own memory."""
    import numpy as np

    old = model.opt.disableflags
    before = np.frombuffer(ctypes.string_at(model._address, 65536), np.uint8).copy()
    model.opt.disableflags = old ^ 0x5A5A5
    after = np.frombuffer(ctypes.string_at(model._address, 65536), np.uint8)
    model.opt.disableflags = old
    changed = np.flatnonzero(before != after)
    if changed.size == 0 or changed[-1] - changed[0] > 3:
        raise SystemExit("could not locate mjModel.opt.disableflags")
    offset = int(changed[0]) & ~3
    view = np.ctypeslib.as_array(ctypes.cast(model._address + offset, ctypes.POINTER(ctypes.c_int32)), shape=(1,))
    if int(view[0]) != old:
        raise SystemExit("could not locate mjModel.opt.disableflags")
    return view


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--exchanges", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--cpu", type=int, default=0)
    args = p.parse_args(argv)
    os.sched_setaffinity(0, {args.cpu})

    import numba
    import numpy as np

    from rthm_mj.loadcases import load_case
    from rthm_mj.tower import mj_timers
    from rthm_mj.virtual_test import make_physical, make_tower

    lib = mj_timers.library()
    if lib is None:
        raise SystemExit("the MuJoCo library was not found in the mujoco package")
    c_step, c_forward = lib.mj_step, lib.mj_forward
    for fn in (c_step, c_forward):
        fn.argtypes, fn.restype = [ctypes.c_void_p, ctypes.c_void_p], None

    @numba.njit
    def exchanges(mp, dp, ctrl, sensordata, commands, n_sub, flags, skip, adr, out):
        base = flags[0]
        for k in range(commands.size):
            ctrl[0] = commands[k]
            flags[0] = base | skip
            for _ in range(n_sub):
                c_step(mp, dp)
            flags[0] = base
            c_forward(mp, dp)
            out[k] = sensordata[adr]

    cfg = load_case(2)
    tower = make_tower(cfg, cfg.tower, with_loading=True)
    rig_py, rig_nb = (make_physical(cfg, tower, noisy=False) for _ in range(2))
    m, d = rig_nb.model, rig_nb.data
    flags = _flags_pointer(m)
    commands = 1.0 + 0.1 * np.sin(0.05 * np.arange(args.exchanges))
    out = np.empty(commands.size)

    def run_compiled():
        clock = mj_timers.pause()
        try:
            t0 = time.perf_counter()
            exchanges(m._address, d._address, d.ctrl, d.sensordata, commands, rig_nb.n_substeps, flags,
                      rig_nb.substep_disableflags, rig_nb._adr_cell, out)  # fmt: skip
            return (time.perf_counter() - t0) / commands.size
        finally:
            mj_timers.resume(clock)

    def run_python():
        rec = np.empty(commands.size)
        t0 = time.perf_counter()
        for k in range(commands.size):
            rig_py.set_command(float(commands[k]))
            rig_py._physics()
            rec[k] = rig_py._sensordata[rig_py._adr_cell]
        return (time.perf_counter() - t0) / commands.size, rec

    rig_nb.reset(preload_N=1.0)
    exchanges(m._address, d._address, d.ctrl, d.sensordata, commands[:2], 1, flags, 0, rig_nb._adr_cell, out[:2])
    times = {"python": [], "compiled": []}
    same = True
    for _ in range(args.repeats):
        for rig in (rig_py, rig_nb):
            rig.reset(preload_N=1.0)
        t_py, rec = run_python()
        t_nb = run_compiled()
        times["python"].append(t_py)
        times["compiled"].append(t_nb)
        same &= bool(
            np.array_equal(rec, out)
            and np.array_equal(rig_py.data.qpos, d.qpos)
            and np.array_equal(rig_py.data.qvel, d.qvel)
            and np.array_equal(rig_py.data.act, d.act)
        )
    med = {k: statistics.median(v) * 1e6 for k, v in times.items()}
    print(f"bit for bit (load-cell record, qpos, qvel, act): {same}")
    print(
        f"one exchange ({rig_nb.n_substeps} steps + forward), medians of {args.repeats} x {args.exchanges}: "
        f"through the bindings {med['python']:.1f} us, from the compiled kernel {med['compiled']:.1f} us "
        f"({med['python'] / med['compiled']:.2f}x)"
    )
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
