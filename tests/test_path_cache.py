"""The path cache (simulation/_path_cache.py): bit-identical hits, a key over every input, safety.

The experiments are copies of Case 1 (the circle) and of the tilted square (a curve with key
axes: every optional array) at a 4 ms sample time, so that each IK takes a fraction of a second.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import ilccf_cli
from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment, parse_overrides
from ilccf_cli.errors import InputError
from ilccf_cli.path import DesiredPath
from ilccf_cli.scenario import _build as _scenario
from ilccf_cli.scenario import _cache as _path_cache
from ilccf_cli.scenario import build_scenario
from ilccf_cli.scenario._cache import cache_dir, load_path, path_key, store_path

from .conftest import CONFIGS, short_experiment

FIELDS = (
    "theta",
    "P",
    "tangent",
    "q",
    "ik_residual",
    "sigma_min",
    "normal",
    "binormal",
    "axis",
)
EXPERIMENTS = {
    "circle": ("case1_fixed_rho025", "circle_r20"),
    "tilted_square": ("square_r5_tilted_case1_fixed_rho025", "square_r5_tilted"),
}


def experiment_copy(
    folder: Path,
    kind: str = "circle",
    path_edit: tuple[str, str] | None = None,
    robot_edit: tuple[str, str] | None = None,
    urdf_extra: str = "",
) -> Path:
    """A copy of an experiment in ``folder`` at Ts = 4 ms, with one text edit of a file.

    ``path_edit`` and ``robot_edit`` are (old, new) replacements in the path and robot TOML,
    ``urdf_extra`` is appended to a copy of the URDF (an XML comment changes only its bytes).
    """
    experiment, path_name = EXPERIMENTS[kind]
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / "ra610.urdf"
    urdf.write_text((CONFIGS / "robots/ra610.urdf").read_text() + urdf_extra)
    robot = (CONFIGS / "robots/ra610.toml").read_text()
    robot = robot.replace('urdf = "ra610.urdf"', f'urdf = "{urdf}"')
    if robot_edit:
        assert robot_edit[0] in robot, robot_edit
        robot = robot.replace(*robot_edit)
    (folder / "robot.toml").write_text(robot)
    path = (CONFIGS / f"paths/{path_name}.toml").read_text()
    path = path.replace("sample_time_s = 0.001", "sample_time_s = 0.004")
    if path_edit:
        assert path_edit[0] in path, path_edit
        path = path.replace(*path_edit)
    (folder / "path.toml").write_text(path)
    text = (CONFIGS / f"experiments/{experiment}.toml").read_text()
    text = text.replace('"../robots/ra610.toml"', f'"{folder / "robot.toml"}"')
    text = text.replace(f'"../paths/{path_name}.toml"', f'"{folder / "path.toml"}"')
    out = folder / "experiment.toml"
    out.write_text(text)
    return out


def build(experiment: Path) -> DesiredPath:
    return build_scenario(load_experiment(experiment)).path


def cached_files(folder: Path) -> list[Path]:
    return sorted((folder / "paths").glob("*"))


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty cache folder of this test, the cache on."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("ILCCF_CACHE_DIR", str(folder))
    monkeypatch.delenv("ILCCF_NO_CACHE", raising=False)
    return folder


def assert_same_path(a: DesiredPath, b: DesiredPath) -> None:
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.flags.c_contiguous and y.flags.c_contiguous, name
            assert np.array_equal(x, y), name


@pytest.mark.slow
@pytest.mark.parametrize("kind", EXPERIMENTS)
def test_a_hit_gives_the_arrays_of_a_fresh_computation_bit_for_bit(
    kind: str, cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    experiment = experiment_copy(tmp_path / "exp", kind)
    monkeypatch.setenv("ILCCF_NO_CACHE", "1")
    fresh = build(experiment)
    assert not cache.exists()
    monkeypatch.delenv("ILCCF_NO_CACHE")
    missed = build(experiment)
    assert len(cached_files(cache)) == 1

    def no_ik(*_: object) -> None:
        raise AssertionError("a hit must not solve the IK")

    monkeypatch.setattr(_scenario, "build_path", no_ik)
    hit = build(experiment)
    assert_same_path(fresh, missed)
    assert_same_path(fresh, hit)
    if kind == "tilted_square":
        assert hit.normal is not None and hit.axis is not None


@pytest.mark.slow
def test_learn_from_a_cached_path_writes_the_same_run(cache: Path, tmp_path: Path) -> None:
    experiment = short_experiment(tmp_path, iterations=1)
    runner = CliRunner()
    for name in ("miss", "hit"):
        result = runner.invoke(app, ["learn", str(experiment), "-o", str(tmp_path / f"{name}.h5")])
        assert result.exit_code == 0, result.output
    assert len(cached_files(cache)) == 1
    with h5py.File(tmp_path / "miss.h5") as a, h5py.File(tmp_path / "hit.h5") as b:
        names: list[str] = []
        a.visit(names.append)
        datasets = [n for n in names if isinstance(a[n], h5py.Dataset)]
        assert "path/q" in datasets and "executions/1/r" in datasets
        for name in datasets:
            assert np.array_equal(a[name][()], b[name][()]), name


# One edit per input of the path: each must change the key.
CHANGES: dict[str, dict[str, object]] = {
    "urdf bytes": {"urdf_extra": "\n<!-- a comment -->\n"},
    "tool frame": {"robot_edit": ('tool_frame = "tool"', 'tool_frame = "link_6"')},
    "locked joint": {"robot_edit": ("[gains]", "locked_joints = { joint_6 = 0.0 }\n[gains]")},
    "held joint": {"robot_edit": ("[gains]", 'held_joints = ["joint_4"]\n[gains]')},
    "limits": {"robot_edit": ("[gains]", "[limits]\nupper_rad = 3.0\n[gains]")},
    "sample time": {"path_edit": ("sample_time_s = 0.004", "sample_time_s = 0.005")},
    "radius": {"path_edit": ("radius_mm = 20.0", "radius_mm = 19.0")},
    "centre": {"path_edit": ("153.0]", "154.0]")},
    "plane normal": {"path_edit": ("normal = [1.0, 1.0, 1.0]", "normal = [1.0, 1.0, 1.1]")},
    "tool axis": {"path_edit": ("[0.0, 0.0, -1.0]", "[0.0, 0.01, -1.0]")},
    "held angle": {"path_edit": ("q6_rad = 0.0 ", "q6_rad = 0.1 ")},
    "feedrate": {"path_edit": ("v_max_mm_s = 100.0", "v_max_mm_s = 90.0")},
    "jerk": {"path_edit": ("j_max_mm_s3 = 1485.0", "j_max_mm_s3 = 1400.0")},
    "ik seed": {"path_edit": ("-0.787, 0.0]", "-0.786, 0.0]")},
}


@pytest.mark.slow
def test_the_key_changes_with_every_input_of_the_path(tmp_path: Path) -> None:
    keys = {"base": path_key(load_experiment(experiment_copy(tmp_path / "base")))}
    for i, (what, edit) in enumerate(CHANGES.items()):
        experiment = experiment_copy(tmp_path / f"c{i}", **edit)  # type: ignore[arg-type]
        keys[what] = path_key(load_experiment(experiment))
    base = load_experiment(experiment_copy(tmp_path / "base"))
    keys["--set"] = path_key(
        load_experiment(base.file, parse_overrides(["path.feedrate.a_max_mm_s2=290"]))
    )
    keys["curve"] = path_key(load_experiment(experiment_copy(tmp_path / "curve", "tilted_square")))
    assert len(set(keys.values())) == len(keys), keys


def test_the_key_changes_with_the_code_and_the_libraries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    loaded = load_experiment(experiment_copy(tmp_path / "base"))
    base = path_key(loaded)
    fingerprint = _path_cache.code_fingerprint()
    for field in fingerprint:
        changed = dict(fingerprint, **{field: "something else"})
        monkeypatch.setattr(_path_cache, "code_fingerprint", lambda changed=changed: changed)
        assert path_key(loaded) != base, field
    monkeypatch.undo()
    _path_cache.code_fingerprint.cache_clear()
    monkeypatch.setattr(ilccf_cli, "__version__", "99.0")
    assert path_key(loaded) != base
    _path_cache.code_fingerprint.cache_clear()
    monkeypatch.undo()
    assert path_key(loaded) == base
    assert set(fingerprint) >= {"ilccf", "source_sha256", "numpy", "pinocchio", "ruckig"}


@pytest.mark.slow
@pytest.mark.parametrize("what", CHANGES)
def test_a_changed_input_is_a_miss(
    what: str, cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The IK runs again for every change: it stores a new path, or fails where the base did not.

    A failure proves the miss as well: a hit would have returned the base's path. Locking a joint
    of the 6-joint RA610 fails before the path (5 joints are too few): the key test covers it.
    """
    build(experiment_copy(tmp_path / "base"))
    (stored,) = cached_files(cache)
    solved: list[int] = []
    original = _scenario.build_path

    def counted(*args: object, **kwargs: object) -> DesiredPath:
        solved.append(1)
        return original(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(_scenario, "build_path", counted)
    changed = experiment_copy(tmp_path / "changed", **CHANGES[what])  # type: ignore[arg-type]
    try:
        path = build(changed)
    except InputError as exc:
        assert cached_files(cache) == [stored]
        if what == "locked joint":
            assert "after locked_joints" in str(exc) and solved == []
        else:
            assert solved == [1] and "path sample 0" in str(exc), (what, str(exc))
        return
    assert solved == [1], what
    assert len(cached_files(cache)) == 2
    monkeypatch.setenv("ILCCF_NO_CACHE", "1")
    assert_same_path(build(changed), path)


def test_fields_that_never_enter_the_path_keep_the_key(tmp_path: Path) -> None:
    base = path_key(load_experiment(experiment_copy(tmp_path / "base")))
    for i, edit in enumerate(
        [
            ("kp = [185.0,", "kp = [186.0,"),
            ('rule = "none"', 'rule = "uniform"'),
            ("# rate_hz = 1000.0", "rate_hz = 2000.0"),
        ]
    ):
        assert path_key(load_experiment(experiment_copy(tmp_path / f"e{i}", robot_edit=edit))) == (
            base
        )
    loaded = load_experiment(experiment_copy(tmp_path / "base"))
    rho = load_experiment(loaded.file, parse_overrides(["regulator.rho=0.5", "seed=3"]))
    assert path_key(rho) == base


@pytest.mark.slow
@pytest.mark.parametrize(
    "damage",
    ["garbage", "empty", "truncated", "wrong key", "wrong shape", "missing array"],
)
def test_a_corrupt_cache_file_is_ignored_and_rewritten(
    damage: str, cache: Path, tmp_path: Path
) -> None:
    experiment = experiment_copy(tmp_path / "exp")
    fresh = build(experiment)
    (file,) = cached_files(cache)
    good = file.read_bytes()
    arrays = {name: getattr(fresh, name) for name in FIELDS if getattr(fresh, name) is not None}
    if damage == "garbage":
        file.write_bytes(b"not an npz file")
    elif damage == "empty":
        file.write_bytes(b"")
    elif damage == "truncated":
        file.write_bytes(good[: len(good) // 2])
    elif damage == "wrong key":
        np.savez(file, key=np.array("0" * 64), **arrays)
    elif damage == "wrong shape":
        np.savez(file, key=np.array(file.stem), **dict(arrays, q=arrays["q"][:-1]))
    else:
        np.savez(file, key=np.array(file.stem), **{k: v for k, v in arrays.items() if k != "q"})
    again = build(experiment)
    assert_same_path(fresh, again)
    assert file.read_bytes() == good  # rewritten: the same arrays give the same file


@pytest.mark.slow
def test_an_unwritable_cache_folder_falls_back_to_computing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    experiment = experiment_copy(tmp_path / "exp")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("ILCCF_CACHE_DIR", str(blocker / "cache"))  # cannot be a folder
    monkeypatch.delenv("ILCCF_NO_CACHE", raising=False)
    path = build(experiment)
    monkeypatch.setenv("ILCCF_NO_CACHE", "1")
    assert_same_path(path, build(experiment))
    assert blocker.read_text() == ""


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_cache_folder_is_left_alone(cache: Path, tmp_path: Path) -> None:
    (cache / "paths").mkdir(parents=True)
    (cache / "paths").chmod(0o500)
    try:
        build(experiment_copy(tmp_path / "exp"))
        assert cached_files(cache) == []
    finally:
        (cache / "paths").chmod(0o700)


@pytest.mark.slow
def test_ilccf_no_cache_writes_nothing(cache: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("ILCCF_NO_CACHE", "1")
    build(experiment_copy(tmp_path / "exp"))
    assert not cache.exists()
    assert cache_dir() is None
    monkeypatch.setenv("ILCCF_NO_CACHE", "0")
    assert cache_dir() == cache


def test_the_default_folder_is_xdg_cache_home_then_home(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.delenv("ILCCF_CACHE_DIR", raising=False)
    monkeypatch.delenv("ILCCF_NO_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "ilccf"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/path")  # not absolute: ignored (XDG spec)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "ilccf"


@pytest.mark.slow
def test_concurrent_writers_and_readers_never_see_half_a_file(cache: Path, tmp_path: Path) -> None:
    loaded = load_experiment(experiment_copy(tmp_path / "exp"))
    scenario = build_scenario(loaded)
    path, key = scenario.path, path_key(loaded)
    m = scenario.true_robot.m
    failures: list[str] = []

    def write() -> None:
        for _ in range(20):
            if not store_path(cache, key, path):
                failures.append("store failed")

    def read() -> None:
        for _ in range(60):
            got = load_path(cache, key, path.task, path.feedrate, m)
            if got is not None and not np.array_equal(got.q, path.q):
                failures.append("different q")
            if got is None and (cache / "paths" / f"{key}.npz").exists():
                failures.append("a file that exists did not load")

    store_path(cache, key, path)
    threads = [threading.Thread(target=write) for _ in range(3)]
    threads += [threading.Thread(target=read) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert failures == []
    assert [f.name for f in cached_files(cache)] == [f"{key}.npz"]  # no temporary file left
