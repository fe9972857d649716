"""Shared fixtures: the standard robot and the paper's path, built once per test session."""

from __future__ import annotations

import fcntl
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from ilccf_cli.path import DesiredPath, build_path, circle_from, contour_task, scurve
from ilccf_cli.robot import Robot, load_model

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SEED_Q = np.array([-0.011, -1.415, 0.632, 0.0, -0.787, 0.0])


@pytest.fixture(scope="session", autouse=True)
def one_blas_thread():
    """Tiny matrix products only: BLAS threads would spin against each other (see cli/_app.py)."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="session", autouse=True)
def path_cache_of_the_session(tmp_path_factory: pytest.TempPathFactory):
    """The path cache (simulation/_path_cache.py) in a folder of this session, never the user's.

    Session-wide, so that the session fixtures (standard_runs) and subprocesses (sweep workers,
    `ilccf` runs) use it too; tests of the cache itself point it elsewhere with monkeypatch.
    """
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("ILCCF_CACHE_DIR", str(tmp_path_factory.mktemp("ilccf_cache")))
        yield


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot(load_model(CONFIGS / "robots" / "ra610.urdf"), "tool")


@pytest.fixture(scope="session")
def paper_path(robot: Robot) -> DesiredPath:
    circle = circle_from(np.array([14.14214, 1278.14214, 153.0]) * 1e-3, 0.02, np.ones(3))
    task = contour_task(circle, np.array([0.0, 0.0, -1.0]), 0.0, robot.m)
    feedrate = scurve(circle.circumference, 0.1, 0.3, 1.485, 1e-3)
    return build_path(robot, task, feedrate, SEED_Q)


@pytest.fixture(scope="session")
def standard_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every standard scenario of configs/experiments, learnt once in one `ilccf learn` call.

    Also a copy of Case 1 with an ideal measurement (`case1_ideal`), and copies of Cases 3 and 6
    on robots without limits (`case3_unlimited`, `case6_unlimited`: the drives never saturate),
    which keep the findings about the learning law itself (Sugeno fallbacks, F4) visible where
    the real drives would saturate first. Returns name -> run file; the exit code and output of
    the call are in STANDARD_META.

    Under pytest-xdist the workers of one session share the runs: the first worker that needs
    them makes them (the others wait on a file lock) in the session's common folder.
    """
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent  # pytest-N/, the common folder of this session's workers
    folder = shared / "standard_runs"
    with _locked(shared / "standard_runs.lock"):
        meta_file = folder / "meta.json"
        if not meta_file.exists():
            _learn_standard_runs(folder)
            meta_file.write_text(json.dumps(STANDARD_META))
        STANDARD_META.update(json.loads(meta_file.read_text()))
    return {path.stem: path for path in sorted((folder / "runs").glob("*.h5"))}


@contextmanager
def _locked(file: Path) -> Iterator[None]:
    with file.open("w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _learn_standard_runs(folder: Path) -> None:
    from typer.testing import CliRunner

    from ilccf_cli.cli import app

    folder.mkdir(parents=True, exist_ok=True)
    text = (CONFIGS / "experiments/case1_fixed_rho025.toml").read_text()
    ideal = text.split("\n[measurement]")[0].replace('"../', f'"{CONFIGS}/')
    ideal = ideal.replace('name = "case1_fixed_rho025"', 'name = "case1_ideal"')
    (folder / "case1_ideal.toml").write_text(ideal)
    extra = [folder / "case1_ideal.toml"]
    for case, robot in (("case3_ilccfu", "ra610"), ("case6_ilccfi_noisy", "ra610_uncertain")):
        extra.append(unlimited_copy(CONFIGS / f"experiments/{case}.toml", robot, folder))
    experiments = sorted((CONFIGS / "experiments").glob("*.toml")) + extra
    result = CliRunner().invoke(app, ["learn", *map(str, experiments), "-d", str(folder / "runs")])
    STANDARD_META.update(code=result.exit_code, output=result.output)


STANDARD_META: dict[str, object] = {}

UNLIMITED = """
[limits]
lower_rad = -inf
upper_rad = inf
velocity_rad_s = inf
effort_nm = inf
"""


def unlimited_copy(experiment: Path, robot: str, folder: Path) -> Path:
    """A copy of ``experiment`` in ``folder`` on a copy of ``robot`` without joint limits.

    Named ``<case>_unlimited`` (the part of the experiment's name before the first ``_`` + the
    suffix): the drives never saturate and no command is out of limits.
    """
    robot_text = (CONFIGS / f"robots/{robot}.toml").read_text()
    robot_text = robot_text.replace('urdf = "', f'urdf = "{CONFIGS}/robots/')
    robot_file = folder / f"{robot}_unlimited.toml"
    robot_file.write_text(robot_text + UNLIMITED)
    name = experiment.stem.split("_")[0] + "_unlimited"
    text = experiment.read_text().replace('"../', f'"{CONFIGS}/')
    text = text.replace(f'"{CONFIGS}/robots/{robot}.toml"', f'"{robot_file}"')
    text = text.replace(f'name = "{experiment.stem}"', f'name = "{name}"')
    out = folder / f"{name}.toml"
    out.write_text(text)
    return out


def short_experiment(folder: Path, iterations: int = 2) -> Path:
    """Case 1 at a 2 ms sample time with ``iterations`` learning iterations (a short real run).

    The servo stays at 1 kHz: joint 6's digital servo is unstable at 500 Hz.
    """
    path = folder / "path.toml"
    path.write_text(
        (CONFIGS / "paths/circle_r20.toml")
        .read_text()
        .replace("sample_time_s = 0.001", "sample_time_s = 0.002")
    )
    robot = folder / "robot.toml"  # the servo stays at 1 kHz (joint 6 is unstable at 500 Hz)
    robot.write_text(
        (CONFIGS / "robots/ra610.toml")
        .read_text()
        .replace('urdf = "ra610.urdf"', f'urdf = "{CONFIGS}/robots/ra610.urdf"')
        .replace("[servo]\n", "[servo]\nrate_hz = 1000.0\n")
    )
    text = (CONFIGS / "experiments/case1_fixed_rho025.toml").read_text()
    text = text.replace('"../robots/ra610.toml"', f'"{robot}"')
    text = text.replace('"../paths/circle_r20.toml"', f'"{path}"')
    text = text.replace("iterations = 6", f"iterations = {iterations}")
    exp = folder / "short.toml"
    exp.write_text(text)
    return exp


#: Fixtures that run the standard scenarios (minutes): a test that needs one is slow. Every other
#: test that takes more than about 0.2 s (a simulated run, a subprocess, a docs build, a large
#: input matrix) carries ``@pytest.mark.slow`` itself, so that ``pytest -m "not slow"`` (the inner
#: loop: numerics, parsers, messages) stays under a minute.
LONG_FIXTURES = frozenset({"standard_runs", "ideal_case1"})


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark ``slow`` every test whose fixtures include a long one, so ``-m "not slow"`` is fast.

    Under pytest-xdist (``--dist loadgroup``, pyproject.toml) the tests of one module go to one
    worker, so that a module's fixtures (a sweep, a path) are made once. The order keeps the
    workers busy while one of them makes the standard runs (minutes): the first module that
    needs them goes first, the other modules that need them go last (``--no-loadscope-reorder``
    keeps this order; xdist would otherwise sort the modules by their number of tests).
    """
    long: set[str] = set()
    for item in items:
        module = item.nodeid.split("::")[0]
        if LONG_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
            long.add(module)
        item.add_marker(pytest.mark.xdist_group(module))
    first = next((i.nodeid.split("::")[0] for i in items if i.nodeid.split("::")[0] in long), None)

    def place(item: pytest.Item) -> int:
        module = item.nodeid.split("::")[0]
        return 0 if module == first else 2 if module in long else 1

    items.sort(key=place)  # stable: the order within each module stays
