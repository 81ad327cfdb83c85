"""Headless batches: many scenario runs on a local process pool or a Ray cluster.

| module          | what                                                           |
|-----------------|----------------------------------------------------------------|
| ``spec``        | the batch file: scenarios, controllers, [sweep], [monte_carlo] |
| ``expand``      | batch -> runs (resolved scenarios with content-hash ids)       |
| ``executors``   | ``concurrent.futures.Executor`` backends: inline, process, ray |
| ``worker``      | the top-level function every backend runs                      |
| ``lifeline``    | pool workers end by themselves when the driver is killed       |
| ``engine``      | ``run_batch``: resume, progress, records, the outputs          |
| ``outdir``      | may this batch use --out (another batch's?), the --out lock    |
| ``signals``     | SIGTERM, SIGINT, SIGHUP -> ``BatchInterrupted``                |
| ``outputs``     | manifest (JSON), results table (CSV, Markdown)                 |
| ``figures``     | comparison figures per scenario and per metric (+ JSON)        |
| ``paper_table`` | results.md's runs of the paper's setting beside Tables 2-3     |

See docs/batches.md.
"""

from ssmr_mj.batch.engine import BatchReport, run_batch
from ssmr_mj.batch.expand import RunTask, expand_batch
from ssmr_mj.batch.spec import BatchSpec, load_batch

__all__ = ["BatchReport", "BatchSpec", "RunTask", "expand_batch", "load_batch", "run_batch"]
