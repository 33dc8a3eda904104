"""Result objects of a hybrid run: columnar channels (OpenFAST-style names with units) + metadata.

Writing files, streaming and plotting read these; nothing in them depends on how they were produced.
Time channels: ``Time_[s]`` is model-scale time, ``TimeFull_[s]`` full-scale time.
Channels prefixed ``Mdl`` are model scale; the rest of the physical channels are full scale, except the
loading-system forces ``FDes_[N]``, ``FCmd_[N]``, ``FMeas_[N]`` (model scale, as the lab sees them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rthm_mj.atomic import (
    atomic_path,
    begin_folder,
    mark_complete,
    require_complete,
    write_atomic,
    write_text_atomic,
)
from rthm_mj.exitcodes import code_for_status
from rthm_mj.jsonio import dumps
from rthm_mj.openfast_io import write_out, write_outb
from rthm_mj.text_rows import write_rows
from rthm_mj.timing import loop_timing

#: Channels every run records, with their meaning (scale in brackets).
CHANNELS = {
    "Time_[s]": "time at the end of the exchange (model scale)",
    "TimeFull_[s]": "time at the end of the exchange (full scale)",
    "Wind1VelX_[m/s]": "hub-height free wind, longitudinal (full)",
    "RotSpeed_[rpm]": "rotor speed (full)",
    "BldPitch1_[deg]": "collective blade pitch (full)",
    "RotPwr_[kW]": "aerodynamic rotor power (full)",
    "RotTorq_[kN-m]": "aerodynamic rotor torque (full)",
    "GenTq_[kN-m]": "generator torque (full)",
    "RotThrustDes_[kN]": "desired rotor thrust from the aero substructure (full)",
    "RotThrust_[kN]": "rotor thrust applied to the tower: measured actuator force brought to full scale (full)",
    "FDes_[N]": "desired actuator force (model)",
    "FCmd_[N]": "actuator command from the compensator (model)",
    "FMeas_[N]": "load-cell force, as measured (model)",
    "Ec_[-]": "correlation error FMeas / FDes, eq. (18)",
    "TTDspFA_[m]": "tower-top fore-aft displacement, as measured (full)",
    "TTVelFA_[m/s]": "tower-top fore-aft velocity fed to the rotor (full)",
    "MdlTTDspFA_[m]": "tower-top fore-aft displacement, as measured (model)",
    "MdlTTVelFA_[m/s]": "tower-top fore-aft velocity (model)",
    "MdlTTAccFA_[m/s^2]": "tower-top fore-aft acceleration (model)",
    "TwrBsMyt_[kN-m]": "tower-base fore-aft bending moment, noise-free (full)",
    "MdlWorkMeas_[J]": "work of the measured force on the tower top since the start, int FMeas v dt (model)",
    "MdlWorkDes_[J]": "work of the desired force on the tower top since the start, int FDes v dt (model)",
    "MdlEnergyErr_[J]": "energy error MdlWorkMeas - MdlWorkDes (model)",
    "StepWall_[s]": "wall-clock compute time of the exchange",
}


@dataclass
class RunRecord:
    """One closed-loop run (the test or the reference): channels of equal length + metadata."""

    channels: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)
    status: str = "completed"
    #: Multi-dimensional series on the same time base, e.g. ``body_pos`` (n, n_bodies, 3) in metres, model
    #: scale, world frame, with the body names in ``meta["body_names"]`` (for the 3-D view).
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.channels["Time_[s]"])

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[name]

    def write_tsv(self, path: str | Path) -> Path:
        """Write the channels as an OpenFAST-like tab-separated text file (names with units in the header),
        atomically (a temporary file renamed onto ``path``)."""
        path = Path(path)
        names = list(self.channels)
        data = np.column_stack([np.asarray(self.channels[k], dtype=float) for k in names]) if names else None
        header = "\t".join(names)

        def write(fh):
            if data is None or data.size == 0:
                fh.write(header + "\n")
            else:
                fh.write(header + "\n")
                write_rows(fh, data, "%.9g")  # what np.savetxt(fmt="%.9g") writes, ~3x faster

        return write_atomic(path, write)

    @classmethod
    def read_tsv(cls, path: str | Path, *, check_complete: bool = True) -> RunRecord:
        """Read a time series written by ``write_tsv``. With ``check_complete`` (default) the file must be listed
        in its folder's completion marker (``rthm_mj.atomic``) with its size: a file of an unfinished write is
        refused (IncompleteOutputError) rather than read short."""
        path = Path(path)
        if check_complete:
            require_complete(path)
        with path.open() as fh:
            names = fh.readline().rstrip("\n").split("\t")
        data = np.loadtxt(path, delimiter="\t", skiprows=1, ndmin=2)
        if data.size == 0:
            data = np.empty((0, len(names)))
        return cls({k: data[:, j].copy() for j, k in enumerate(names)})


@dataclass
class HybridTestResult:
    """A virtual RTHM test judged against its reference simulation."""

    config: dict
    test: RunRecord
    reference: RunRecord
    metrics: dict
    identification: dict = field(default_factory=dict)
    wall_s: float = 0.0
    #: the objects behind the run, for the diagnostics (``rthm_mj.oracle``): "identification" (the records),
    #: "compensator"; not written anywhere
    parts: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def status(self) -> str:
        return self.test.status if not self.test.completed else self.reference.status

    def summary(self) -> dict:
        """The JSON summary printed by ``rthm run --json`` and written as metrics.json."""
        return {
            "load_case": self.config.get("name"),
            "compensator": self.config.get("compensator"),
            "status": self.status,
            **self.metrics,
            # the loading system's loop delay identified before the test (paper Fig. 2), model-scale ms
            "loop_delay_ms": self.identification.get("loop_delay_ms"),
            "wall_s": self.wall_s,
            "model_time_s": float(self.test["Time_[s]"][-1]) if self.test.n else 0.0,
            "exit_code": code_for_status(self.status),
            # compute time per exchange of the test loop (rthm_mj.timing)
            "timing": loop_timing(self.test),
            "config": self.config,
            # compensator estimate channels that were not finite and so left out of the record (rthm_mj.hybrid)
            **({"estimates_left_out": lo} if (lo := self.test.meta.get("estimates_left_out")) else {}),
        }

    def write(self, out_dir: str | Path) -> Path:
        """Write time series (test, reference) as TSV and as OpenFAST .outb/.out, and metrics.json into ``out_dir``,
        each file atomically, and the completion marker last (``rthm_mj.atomic``): the folder is complete only once
        all are written. A stopped or failed test is written the same way (its status says why); an OpenFAST file
        that cannot hold the record (e.g. non-finite values at a safety stop) is left out, and the marker says
        why."""
        out = begin_folder(out_dir)
        about = f"load case {self.config.get('name')}"
        files, skipped = [], {}
        for name, rec in (("test", self.test), ("reference", self.reference)):
            rec.write_tsv(out / f"{name}.tsv")
            files.append(f"{name}.tsv")
            for suffix, writer in ((".outb", write_outb), (".out", write_out)):
                target = out / f"{name}{suffix}"
                try:
                    with atomic_path(target) as tmp:
                        writer(rec, tmp, about)
                except ValueError as exc:
                    target.unlink(missing_ok=True)  # no stale file of an earlier run beside this record
                    skipped[target.name] = str(exc)
                else:
                    files.append(target.name)
        files += self._write_extra(out)
        write_text_atomic(out / "metrics.json", dumps(self.summary()) + "\n")
        files.append("metrics.json")
        mark_complete(out, files, status=self.status, skipped=skipped)
        return out

    def _write_extra(self, out: Path) -> list[str]:
        """Further files of a subclass (e.g. the lab link's series), written before metrics.json and listed in the
        completion marker; returns their names inside ``out``."""
        return []
