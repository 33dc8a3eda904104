"""``rthm run``'s second process: the oracle bound computed beside the test (``--workers 2``), since it starts
from the reference's desired force and so does not depend on the test (``rthm_mj.oracle.oracle_from_reference``).
Imported by the CLI before the simulation: ``oracle_beside`` starts the process, which imports while this one
does."""

from __future__ import annotations

#: below this run length (full-scale s) ``rthm run`` computes the oracle in its own process unless --workers 2: the
#: second process first spends ~1.7 s (its imports, its wind and reference) before the oracle, which takes ~2.4 s
#: at 380 s (a pulse response + two passes) and about half at 200 s
BESIDE_MIN_DURATION_S = 200.0


class _OracleBeside:
    """The oracle bound computed in a second process while this one runs the test (``rthm_mj.oracle
    .oracle_from_reference``: its own wind and reference, the same numbers). ``result`` gives what it computed,
    or None (the oracle is then computed here, after the test, as with one process), and ends the process."""

    def __init__(self, pool, cfg):
        from rthm_mj.oracle import oracle_from_reference

        self._pool = pool
        self._future = pool.submit(oracle_from_reference, cfg)

    def result(self):
        """What the second process computed (waiting for it), or None where it failed; ends the process."""
        import sys

        try:
            return self._future.result()
        except Exception as exc:
            print(
                f"rthm run: warning: the oracle's second process failed ({type(exc).__name__}: {exc}); "
                "computing it here",
                file=sys.stderr,
            )
            return None
        finally:
            self._pool.shutdown(wait=True)

    def abandon(self) -> None:
        """End the second process now, without its result (the test was interrupted or failed)."""
        procs = list((getattr(self._pool, "_processes", None) or {}).values())  # Python < 3.14: no terminate_workers
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.terminate()


def oracle_beside(args, cfg):
    """An ``_OracleBeside`` where it applies (the oracle asked for, two workers, an oracle that starts from the
    reference), else None."""
    import os

    from rthm_mj.task_graph import start_pool

    workers = args.workers
    if workers is None:  # two where two CPUs are ours and the oracle outlasts a second process's start
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        workers = min(cpus, 2) if cfg.duration_full_s >= BESIDE_MIN_DURATION_S else 1
    # an oracle that starts from the test's desired force (another reference tower) waits for the test
    if args.no_oracle or workers < 2 or not cfg.reference_is_test_tower:
        return None
    return _OracleBeside(start_pool(2, ("rthm_mj.oracle",)), cfg)  # first: it imports while this process does
