"""One small experiment harness, shared by the simulated experiment, the robot experiment
and calibration.

    spec -> tasks -> executor (local | dask) -> run store with resume -> statistics -> report

- An experiment's *spec* (its own dataclass, built from the command line) lists its *tasks*;
  a task's result is a pure function of its key (seeds included), so results do not depend
  on the executor, the number of workers or the order in which tasks finish.
- Tasks travel to the executor in *chunks*: plain JSON-like dicts handed to a module-level
  task function `fn(chunk) -> list[row]` (`executors.execute`). Locally: in this process or
  a spawned process pool; on Dask: `client.map` on a scheduler (the workers import the same
  function from their own installation of this project; see docs/experiments.md).
- Rows go to a *run store* (`store.RunStore`): `runs.csv` with the key and the deterministic
  results, `timings.csv` with what a clock measured; appended and flushed as chunks finish,
  read back on the next run to skip what is done (resume), rewritten sorted at the end so the
  same seed gives a byte-identical file.
- Statistics (`planning.stats`), tables and figures (`report`) read the store.

This package imports no Drake: the Drake task functions live in `sessions/`.
"""

from planning.harness.executors import ExecutorSpec, execute, run_into  # noqa: F401
from planning.harness.progress import Progress  # noqa: F401
from planning.harness.store import RunStore, canonical_key  # noqa: F401
