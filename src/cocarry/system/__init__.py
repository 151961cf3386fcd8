"""The full co-carrying system: scene, 500 Hz pipeline (thesis Fig. 5.1), scenarios, metrics.

``load_scenario(path)``           read + validate a TOML scenario (:mod:`.scenario`)
``run_scenario(scenario)``        simulate it (human + object + UR10e in MuJoCo) -> ``RunResult``
``write_run(result, folder)``     metrics.json, signals.csv/.npz/.schema.json, figures (and an
                                  animation); ``load_run(folder)`` reads it back
``result.to_dataframe()``         the log as a pandas table (signals.csv's columns; docs/api.md)
``Pipeline``                      the controller alone, against any ``RobotBackend``
``builtin_scenario(name)``        the scenarios shipped in ``scenarios/`` (e.g. ``thesis-ch6``)
``build_run`` / ``attach_human`` / ``CycleRecorder``  the pieces of ``run_scenario``, for other
                                  loops over the same simulation (``cocarry run --dry-run``)

See ``docs/system.md``.
"""

from .builtin import builtin_names, builtin_scenario, scenarios_dir
from .metrics import METRIC_KEYS, compute_metrics
from .pipeline import PayloadCompensation, Pipeline
from .runner import (
    CONTROLLER_KEYS,
    LOG_LAYOUT,
    WORLD_KEYS,
    CycleRecorder,
    RunResult,
    SimulatedHuman,
    attach_human,
    build_run,
    load_run,
    run_scenario,
    write_run,
)
from .scenario import SCHEMA, Scenario, load_scenario, scenario_from_dict

__all__ = [
    "CONTROLLER_KEYS",
    "LOG_LAYOUT",
    "WORLD_KEYS",
    "CycleRecorder",
    "SimulatedHuman",
    "attach_human",
    "build_run",
    "METRIC_KEYS",
    "SCHEMA",
    "PayloadCompensation",
    "Pipeline",
    "RunResult",
    "Scenario",
    "builtin_names",
    "builtin_scenario",
    "compute_metrics",
    "load_run",
    "load_scenario",
    "run_scenario",
    "scenario_from_dict",
    "scenarios_dir",
    "write_run",
]
