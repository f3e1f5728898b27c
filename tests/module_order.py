"""Run the test modules that take longest first, so that pytest-xdist's processes finish together.

``./fleetdeck test`` runs pytest-xdist with ``--dist loadscope --no-loadscope-reorder``: each
process is handed whole modules (their module-scoped fleets and stacks are built once) in the order
of the collection. A long module handed out last keeps one process busy while the others idle, so
this plugin orders the collection by each module's time in the last recorded full run, longest
first (the rule of thumb for spreading jobs over machines). The times are in the file the ini
option ``module_durations`` names (``tests/module_durations.json``, committed with the tests); a
module missing from it (a new one) counts ``UNKNOWN_TEST_S`` a test.

``pytest --record-module-durations`` (``./fleetdeck test --record-module-durations``) writes the
file from the run it ends, when the run passed and ran the whole suite (the ``testpaths``, no
``-k``, ``-m`` or ``--lf``): a partial run would drop the modules it skipped.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import pytest

DEFAULT_FILE = "tests/module_durations.json"
#: A module not in the file: about what a test of the suite's many fast modules takes.
UNKNOWN_TEST_S = 0.5


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addini(
        "module_durations", "seconds per test module, to run the longest first", default=DEFAULT_FILE
    )
    parser.addoption(
        "--record-module-durations",
        action="store_true",
        help="write each module's time in this run to the module_durations file (a full, passing run only)",
    )


def durations_file(config: pytest.Config) -> Path:
    return config.rootpath / config.getini("module_durations")


def module_of(nodeid: str) -> str:
    """The module part of a test id: ``tests/test_x.py::test_y[a]`` is ``tests/test_x.py``."""
    return nodeid.split("::", 1)[0]


def read_durations(path: Path) -> dict[str, float]:
    """Seconds per module from ``path``; an absent file orders nothing (every module unknown)."""
    if not path.exists():
        return {}
    data = json.loads(path.read_text())
    if not isinstance(data, dict) or not all(isinstance(v, int | float) for v in data.values()):
        raise pytest.UsageError(f"{path}: expected an object of module paths to seconds")
    return {str(k): float(v) for k, v in data.items()}


def longest_first(items: list[pytest.Item], durations: dict[str, float]) -> list[pytest.Item]:
    """``items`` grouped by module, the modules in decreasing expected time (ties keep the
    collection's order), the tests of a module in their own order."""
    by_module: dict[str, list[pytest.Item]] = {}
    for item in items:
        by_module.setdefault(module_of(item.nodeid), []).append(item)

    def expected_s(module: str) -> float:
        return durations.get(module, UNKNOWN_TEST_S * len(by_module[module]))

    ordered = sorted(by_module, key=expected_s, reverse=True)  # sorted() is stable
    return [item for module in ordered for item in by_module[module]]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items[:] = longest_first(items, read_durations(durations_file(config)))


class DurationRecorder:
    """Adds up each module's setup, call and teardown times from the reports of a run, and writes
    them to ``path`` when the run ends well."""

    def __init__(self, path: Path):
        self.path = path
        self.seconds: defaultdict[str, float] = defaultdict(float)

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        self.seconds[module_of(report.nodeid)] += report.duration

    def pytest_sessionfinish(self, session: pytest.Session, exitstatus: int) -> None:
        config = session.config
        reporter = config.pluginmanager.get_plugin("terminalreporter")
        whole = config.args_source == pytest.Config.ArgsSource.TESTPATHS and not (
            config.option.keyword or config.option.markexpr or getattr(config.option, "lf", False)
        )
        if exitstatus != pytest.ExitCode.OK or not whole:
            message = "module durations not recorded: the run failed or did not run the whole suite"
        else:
            seconds = {module: round(s, 1) for module, s in sorted(self.seconds.items())}
            self.path.write_text(json.dumps(seconds, indent=1) + "\n")
            message = f"module durations of {len(seconds)} modules written to {self.path}"
        if reporter is not None:
            reporter.write_line(message)


def pytest_configure(config: pytest.Config) -> None:
    # Workers only run tests; the controlling process (or a run without xdist) sees every report.
    if config.getoption("record_module_durations") and not hasattr(config, "workerinput"):
        config.pluginmanager.register(DurationRecorder(durations_file(config)), "fleetdeck-module-durations")
