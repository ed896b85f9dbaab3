"""Parameter sweeps: one built inverse model, many parameter sets, one table.

A sweep varies some parameters of a case around a base variant (the case's baseline, or
another one) and runs a backward simulation for every parameter set, on the model built
once per process (no symbolic work, no compilation per variant). Designs:

- ``grid``: full factorial, ``levels`` equally spaced values per parameter;
- ``lhs``: a Latin hypercube of ``samples`` points (``scipy.stats.qmc``);
- ``sobol``: the first ``samples`` points of a scrambled Sobol sequence.

Random designs use a fixed ``seed``: the same arguments give the same variants. Each
variant has a stable id, its index and a hash of its values (``000042-3fa9c1d2e7``).

Results form ONE table (pandas, one row per variant): the varied parameters [model
units], ``ok``/``refused``/``feasible``/``error``, energies in total and per phase,
losses by kind, peaks, the number of violations and the worst excess per bound,
``simulate_s``. A ``refused`` variant was not run: a parameter is outside its domain (a
mass that is not > 0); it is not counted as failed. The files of the output folder
(the manifest ``sweep.json``, the parts ``sweep.parts/``, the table ``sweep.parquet``
and the solvers' log ``sweep.log``; the folder is locked like every output folder) and
how an interrupted sweep resumes: :mod:`backsim.studies.sweep.files`.

Parallel runs: ``workers=N`` processes (each builds the simulator once, in its
initializer; they end with the sweep's process, even one killed with SIGKILL) or a
Dask distributed scheduler (``scheduler="tcp://..."``; the workers must import
``backsim`` and read the case file at the same path). A variant whose simulation
fails, or runs past the time limit, is a row with its error; the sweep goes on.

A case file may hold the study itself::

    [study.sweep]
    method = "lhs"          # grid (default), lhs or sobol
    samples = 200           # lhs and sobol
    seed = 0
    variant = "table1"      # the base variant (default: the baseline)
    [study.sweep.parameters]
    A_p = ["5 cm^2", "9 cm^2"]              # [low, high]: lhs, sobol
    alpha = [0.5, 1.0, 3]                   # [low, high, levels]: grid as well
    c_V = { low = 8e-8, high = 2e-7, levels = 4 }

Values are numbers in the model's unit or strings with a unit, as elsewhere in a case
file. The command line (``backsim sweep``, :mod:`backsim.cli.sweep`) overrides each
entry.

The modules, one concept each: :mod:`~backsim.studies.sweep.design` (ranges, designs,
variants, reading them), :mod:`~backsim.studies.sweep.evaluate` (a worker's rows),
:mod:`~backsim.studies.sweep.backends` (where chunks run),
:mod:`~backsim.studies.sweep.progress`, :mod:`~backsim.studies.sweep.files` and
:mod:`~backsim.studies.sweep.study` (:func:`run_sweep` and the study type).
"""

from __future__ import annotations

from backsim.studies.parallel import default_workers
from backsim.studies.sweep.design import (
    MAX_VARIANTS,
    METHODS,
    Design,
    Range,
    SweepVariant,
    check_design,
    design_from_case,
    parse_range,
    read_design,
    variant_id,
)
from backsim.studies.sweep.evaluate import ChunkOutcome, Task, run_chunk
from backsim.studies.sweep.files import LOG, MANIFEST, PARTS, TABLE, load_table
from backsim.studies.sweep.progress import Progress
from backsim.studies.sweep.study import (
    SWEEP,
    SweepInterrupted,
    SweepOutcome,
    SweepSettings,
    SweepStudy,
    run_sweep,
)

__all__ = [
    "LOG",
    "MANIFEST",
    "MAX_VARIANTS",
    "METHODS",
    "PARTS",
    "SWEEP",
    "TABLE",
    "ChunkOutcome",
    "Design",
    "Progress",
    "Range",
    "SweepInterrupted",
    "SweepOutcome",
    "SweepSettings",
    "SweepStudy",
    "SweepVariant",
    "Task",
    "check_design",
    "default_workers",
    "design_from_case",
    "load_table",
    "parse_range",
    "read_design",
    "run_chunk",
    "run_sweep",
    "variant_id",
]
