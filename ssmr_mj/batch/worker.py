"""The function every backend runs: one run from plain data to its JSON record and its log.

It is a top-level function of an importable module taking and returning plain data, so it
works under every start method (fork, forkserver, spawn) and on Ray workers.
"""

from __future__ import annotations

import traceback
from typing import Any

from ssmr_mj.batch.identity import code_sha256
from ssmr_mj.log.run import DEFAULT_PLOT_EVERY
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.run.registry import allow_import
from ssmr_mj.run.scenario_run import (
    STATUS_FAILED,
    outcome_record,
    run_scenario,
)
from ssmr_mj.scenario.core import scenario_from_dict


def run_task(payload: dict[str, Any]) -> dict[str, Any]:
    """Runs one batch run and returns its record (``ssmr_mj.run.scenario_run.outcome_record``).

    Never raises for a bad run: a scenario that fails to build, a controller error or a
    divergence comes back as a record with status failed or diverged and the reason. With a
    ``log_path`` the run is written there as an ``.mcap`` log (``ScenarioLog``; its status
    says the same as the record's).

    Args:
        payload: ``RunTask.payload()``: ``run_id`` and ``scenario`` (its TOML tables), plus
            optional ``log_path`` (str), ``log_rate`` (plotting channels every this many
            control periods), ``allowed_imports`` (``module:Class`` paths) and
            ``code_sha256`` (the driver's ``ssmr_mj.batch.identity.code_sha256``).
    """
    run_id = payload["run_id"]
    try:
        driver_code = payload.get("code_sha256")
        if driver_code is not None and driver_code != code_sha256():
            # Another ssmr-mj (or MuJoCo, numpy) than the driver's, e.g. on a Ray node: the
            # same scenario could give other results, which must not be filed under its id.
            raise RuntimeError(
                f"code mismatch on the worker (code sha256 {code_sha256()[:12]}, the "
                f"driver's {str(driver_code)[:12]}): install the same ssmr-mj everywhere"
            )
        for target in payload.get("allowed_imports", ()):
            allow_import(target)  # the driver's user allowed these on its command line
        scenario = scenario_from_dict(payload["scenario"], source=f"run {run_id}")
        if scenario.run_id() != run_id:
            # The worker's code resolves the scenario differently from the driver's (another
            # version on a remote node): its results would not belong to this id.
            raise RuntimeError(f"run id mismatch on the worker ({scenario.run_id()})")
        log = payload.get("log_path")
        factory = (
            None
            if log is None
            else scenario_logger(log, plot_every=int(payload.get("log_rate", DEFAULT_PLOT_EVERY)))
        )
        record = outcome_record(scenario, run_scenario(scenario, logger_factory=factory))
    except Exception as error:  # noqa: BLE001 - one bad run must never stop a batch
        last = traceback.extract_tb(error.__traceback__)[-1:]
        where = f" at {last[0].filename}:{last[0].lineno}" if last else ""
        record = {
            "run_id": run_id,
            "status": STATUS_FAILED,
            "reason": f"{type(error).__name__}: {error}{where}",
            "metrics": {},
            "events": [],
        }
    return record
