"""tests/module_order.py in a pytest of its own, on a small suite in a temporary directory: the
order it gives the collection, and when it records the modules' times."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SUITE = {
    "t/test_quick.py": "def test_a():\n    pass\n\ndef test_b():\n    pass\n",
    "t/test_slow.py": "import time\n\ndef test_c():\n    time.sleep(0.3)\n",
    "t/test_zmany.py": "\n".join(f"def test_{n}():\n    pass\n" for n in range(5)),
}
INI = "[pytest]\ntestpaths = t\nmodule_durations = durations.json\n"


def _suite(tmp_path: Path, durations: object | None = None) -> Path:
    (tmp_path / "pytest.ini").write_text(INI)
    for name, text in SUITE.items():
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text(text)
    if durations is not None:
        (tmp_path / "durations.json").write_text(json.dumps(durations))
    return tmp_path


def _pytest(where: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "tests.module_order", "-p", "no:cacheprovider", *args],
        cwd=where,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def _collected(where: Path) -> list[str]:
    done = _pytest(where, "--collect-only", "-q")
    assert done.returncode == 0, done.stdout + done.stderr
    return [line for line in done.stdout.splitlines() if "::" in line]


def test_modules_run_longest_first_by_the_recorded_times_unknown_ones_by_their_tests(tmp_path: Path) -> None:
    where = _suite(tmp_path, {"t/test_slow.py": 30.0, "t/test_quick.py": 0.1})
    # test_zmany.py is not in the file: 5 tests count 2.5 s, between the two.
    assert _collected(where) == [
        "t/test_slow.py::test_c",
        *(f"t/test_zmany.py::test_{n}" for n in range(5)),
        "t/test_quick.py::test_a",
        "t/test_quick.py::test_b",
    ]


def test_without_a_file_each_module_counts_by_its_number_of_tests(tmp_path: Path) -> None:
    modules = [line.split("::")[0] for line in _collected(_suite(tmp_path))]
    # pytest collects them in the order of their names: quick, slow, zmany.
    assert list(dict.fromkeys(modules)) == ["t/test_zmany.py", "t/test_quick.py", "t/test_slow.py"]


def test_a_file_that_is_not_module_seconds_is_refused_naming_it(tmp_path: Path) -> None:
    done = _pytest(_suite(tmp_path, {"t/test_slow.py": "long"}), "--collect-only", "-q")
    assert done.returncode == 4, done.stdout + done.stderr  # a usage error
    assert "durations.json: expected an object of module paths to seconds" in done.stderr


def test_a_whole_passing_run_records_each_modules_time_and_a_partial_one_does_not(tmp_path: Path) -> None:
    where = _suite(tmp_path)
    partial = _pytest(where, "--record-module-durations", "-k", "test_a")
    assert partial.returncode == 0, partial.stdout + partial.stderr
    assert "module durations not recorded" in partial.stdout
    assert not (where / "durations.json").exists()

    whole = _pytest(where, "--record-module-durations")
    assert whole.returncode == 0, whole.stdout + whole.stderr
    assert "module durations of 3 modules written" in whole.stdout
    recorded = json.loads((where / "durations.json").read_text())
    assert sorted(recorded) == ["t/test_quick.py", "t/test_slow.py", "t/test_zmany.py"]
    assert recorded["t/test_slow.py"] >= 0.3 > recorded["t/test_quick.py"]
    assert _collected(where)[0] == "t/test_slow.py::test_c"  # and the next run uses it
