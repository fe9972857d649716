"""Bad inputs through the CLI: each is exit 2, one `error:` line naming the file, no traceback, and
no file created or changed.

Every case edits one value in a copy of the standard configs (or gives one bad argument) and runs
`ilccf learn … -d OUT` (or the command named). Most are refused by the config models in
milliseconds; the few found only once the robot and path are built take about a second.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app

from .conftest import CONFIGS

runner = CliRunner()

PATH = "paths/circle_r20.toml"
ROBOT = "robots/ra610.toml"
CASE1 = "experiments/case1_fixed_rho025.toml"
CASE4 = "experiments/case4_ilccfi.toml"
FUZZY = "fuzzy/ilccfi_paper.toml"

NUMBERS = ["nan", "inf", "-inf", '"x"', "true", "[1.0]"]


def key(file: str, name: str, values: list[str], experiment: str = CASE1) -> list[tuple]:
    """Cases setting ``name = value`` in ``file`` (the first line assigning ``name``)."""
    return [(f"{file}:{name}={v}", experiment, file, ("set", name, v), file) for v in values]


def append(file: str, table: str, text: str, experiment: str = CASE1) -> tuple:
    return (
        f"{file}:[{table}] {text}",
        experiment,
        file,
        ("append", f"\n[{table}]\n{text}\n"),
        file,
    )


CASES: list[tuple] = [
    # --- path ----------------------------------------------------------------------------------
    *key(PATH, "sample_time_s", [*NUMBERS, "0", "-0.001", "1e-7", "1.0", "1e300"]),
    *key(PATH, "radius_mm", [*NUMBERS, "0.0", "-20.0", "1e6", "0.01", "1e300"]),
    *key(
        PATH,
        "center_mm",
        [
            "[nan, 1278.0, 153.0]",
            "[inf, 1278.0, 153.0]",
            "[14.0, -inf, 153.0]",
            "[1e5, 1278.0, 153.0]",
            "[14.0, 1278.0]",
            "[14.0, 1278.0, 153.0, 1.0]",
            '"x"',
            '["a", 1.0, 2.0]',
            "14.0",
        ],
    ),
    *key(
        PATH,
        "normal",
        [
            "[0.0, 0.0, 0.0]",
            "[nan, 1.0, 1.0]",
            "[inf, 1.0, 1.0]",
            "[1e300, 1.0, 1.0]",
            "[1.0, 1.0]",
        ],
    ),
    *key(
        PATH, "tool_axis", ["[0.0, 0.0, 0.0]", "[nan, 0.0, -1.0]", "[0.0, 0.0, inf]", "[0.0, 0.0]"]
    ),
    *key(PATH, "q6_rad", ["nan", "inf", "-inf", "1e6", '"x"']),
    *key(PATH, "v_max_mm_s", [*NUMBERS, "0.0", "-1.0", "1e-6", "1e9"]),
    *key(PATH, "a_max_mm_s2", ["nan", "inf", "0.0", "-1.0", "1e12", '"x"']),
    *key(PATH, "j_max_mm_s3", ["nan", "inf", "0.0", "-5.0", "1e15"]),
    *key(
        PATH,
        "seed_rad",
        [
            "[nan, -1.415, 0.632, 0.0, -0.787, 0.0]",
            "[inf, -1.415, 0.632, 0.0, -0.787, 0.0]",
            "[-0.011, -1.415, 0.632, 0.0, -0.787]",
            "[-0.011, -1.415, 0.632, 0.0, -0.787, 0.0, 0.0]",
            "[1e6, -1.415, 0.632, 0.0, -0.787, 0.0]",
            "[90.0, -1.415, 0.632, 0.0, -0.787, 0.0]",
        ],
    ),
    *key(PATH, "radius_mn", ["20.0"]),  # a new, unknown key (the line is added)
    # --- robot ---------------------------------------------------------------------------------
    *key(
        ROBOT,
        "kp",
        [
            "[nan, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
            "[inf, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
            "[0.0, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
            "[-1.0, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
            "[1e300, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
            "[1e8, 210.0, 160.0, 420.0, 14500.0, 290000.0]",  # in range, unstable servo
            "[1e-9, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
            "[true, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
            "[210.0, 160.0, 420.0, 14500.0, 290000.0]",
            '"x"',
        ],
    ),
    *key(
        ROBOT,
        "kd",
        [
            "[nan, 2.0, 1.5, 0.7, 55.0, 250.0]",
            "[inf, 2.0, 1.5, 0.7, 55.0, 250.0]",
            "[0.0, 2.0, 1.5, 0.7, 55.0, 250.0]",
            "[1e300, 2.0, 1.5, 0.7, 55.0, 250.0]",
            "[1e5, 2.0, 1.5, 0.7, 55.0, 250.0]",  # in range, unstable servo
            "[1.0, 2.0, 1.5, 0.7, 55.0, 250.0, 1.0]",
        ],
    ),
    *key(ROBOT, "delta", ["nan", "inf", "-0.1", "1.0", '"x"']),
    *key(ROBOT, "rule", ['"bogus"', "1"]),
    *key(ROBOT, "urdf", ['"missing.urdf"', '"."']),
    *key(ROBOT, "tool_frame", ['"gripper"', "3"]),
    (
        f"{ROBOT}:servo.rate_hz=nan",
        CASE1,
        ROBOT,
        ("sub", "[servo]\n", "[servo]\nrate_hz = nan\n"),
        ROBOT,
    ),
    (
        f"{ROBOT}:servo.rate_hz=inf",
        CASE1,
        ROBOT,
        ("sub", "[servo]\n", "[servo]\nrate_hz = inf\n"),
        ROBOT,
    ),
    (
        f"{ROBOT}:servo.rate_hz=0.0",
        CASE1,
        ROBOT,
        ("sub", "[servo]\n", "[servo]\nrate_hz = 0.0\n"),
        ROBOT,
    ),
    (
        f"{ROBOT}:servo.rate_hz=-1000.0",
        CASE1,
        ROBOT,
        ("sub", "[servo]\n", "[servo]\nrate_hz = -1000.0\n"),
        ROBOT,
    ),
    (
        f"{ROBOT}:servo.rate_hz=1e9",
        CASE1,
        ROBOT,
        ("sub", "[servo]\n", "[servo]\nrate_hz = 1e9\n"),
        ROBOT,
    ),
    (
        f"{ROBOT}:servo.rate_hz=1500.0",
        CASE1,
        ROBOT,
        ("sub", "[servo]\n", "[servo]\nrate_hz = 1500.0\n"),
        ROBOT,
    ),
    append(ROBOT, "extra", "x = 1"),
    # --- experiment ----------------------------------------------------------------------------
    *key(CASE1, "iterations", ["-1", "1000000000", "1001", "1.5", '"x"', "nan"]),
    *key(CASE1, "n_e", ["0", "-1", "1000000", "5000", "2.5"]),
    *key(CASE1, "seed", ["-1", '"x"', "1.5", "inf"]),
    *key(CASE1, "design", ['"bogus"', "1"]),
    *key(CASE1, "kind", ['"bogus"']),
    *key(CASE1, "rho", ["0.0", "1.0", "1.5", "nan", "inf", "-0.1", '"x"']),
    *key(CASE1, "name", ['"../x"', '""', '"a b"']),
    *key(CASE1, "start", ['"bogus"']),
    *key(CASE1, "model", ['"bogus"']),
    *key(CASE1, "learning", ['["bogus"]', '"quantization"']),
    *key(CASE1, "robot", ['"../robots/missing.toml"', '"../robots"']),
    *key(CASE1, "path", ['"../paths/missing.toml"']),
    *key(CASE1, "bits_per_revolution", ["0", "41", "nan", "17.5"]),
    *key(CASE1, "gear_ratio", ["0.0", "inf", "nan", "1e9"]),
    *key(CASE1, "cutoff_hz", ["0.0", "inf", "nan", "600.0", "1e9"]),
    *key(CASE1, "order", ["3", "0"]),
    append(CASE1, "simulation", "substeps = 0"),
    append(CASE1, "simulation", "substeps = 1000000"),
    append(CASE1, "measurement.noise", "frequencies_hz = [nan, 65.0]"),
    append(CASE1, "measurement.noise", "frequencies_hz = [inf, 65.0]"),
    append(CASE1, "measurement.noise", "frequencies_hz = [-55.0, 65.0]"),
    append(CASE1, "measurement.noise", "amplitudes_rad = [inf, inf]"),
    append(CASE1, "measurement.noise", "amplitudes_rad = [nan, 1e-6]"),
    append(CASE1, "measurement.noise", "amplitudes_rad = [-1e-6, 1e-6]"),
    append(CASE1, "measurement.noise", "amplitudes_rad = [1.0, 1e-6]"),
    append(CASE1, "measurement.noise", "amplitudes_rad = [1e-6]"),
    append(CASE1, "measurement.noise", "random_rad = inf"),
    append(CASE1, "measurement.noise", "random_rad = -1.0"),
    append(CASE1, "measurement.noise", "random_rad = nan"),
    append(CASE1, "analysis", "local_divergence_factor = 2.0"),  # the old count's: gone
    append(CASE1, "analysis", "floor_mm = -1.0"),
    append(CASE1, "analysis", "floor_mm = inf"),
    append(CASE1, "analysis", "floor_mm = nan"),
    append(CASE1, "analysis", "floor_mm = 1e9"),
    append(CASE1, "guard", "max_position_error_mm = 0.0"),
    append(CASE1, "guard", "max_position_error_mm = inf"),
    append(CASE1, "guard", "max_position_error_mm = nan"),
    append(CASE1, "guard", "max_position_error_mm = -1.0"),
    append(CASE1, "guard", "max_orientation_error_rad = inf"),
    append(CASE1, "guard", "max_orientation_error_rad = 0.0"),
    append(CASE1, "guard", "max_orientation_error_rad = 1e9"),
    append(CASE1, "bogus", "x = 1"),
    # --- fuzzy regulator -----------------------------------------------------------------------
    *key(FUZZY, "eps_p1", ["nan", "inf", "0.0", "-1.0", "1e300", '"x"'], CASE4),
    *key(FUZZY, "rho_min", ["0.0", "nan", "0.95"], CASE4),
    *key(FUZZY, "rho_max", ["1.0", "inf"], CASE4),
    *key(FUZZY, "aggregation", ['"min"'], CASE4),
    *key(FUZZY, "position", ['"missing.txt"'], CASE4),
    *key(CASE4, "universes", ['"bogus"'], CASE4),
]


def syntax_cases() -> list[tuple]:
    return (
        [(f"{f}:syntax", CASE1, f, ("raw", "x = = 1\n"), f) for f in (PATH, ROBOT, CASE1)]
        + [(f"{f}:empty", CASE1, f, ("replace", ""), f) for f in (PATH, ROBOT)]
        + [
            (
                "urdf:garbage",
                CASE1,
                "robots/ra610.urdf",
                ("replace", "<robot name='x'><link name="),
                "ra610.urdf",
            ),
            (
                "urdf:bad joint type",
                CASE1,
                "robots/ra610.urdf",
                ("sub", '<joint name="joint_2"', '<joint name="joint_2" type="bogus"'),
                "ra610.urdf",
            ),
            (
                "table:bad label",
                CASE4,
                "fuzzy/position.txt",
                ("sub", "VL              | M ", "VL              | MX"),
                "position.txt",
            ),
            (
                "table:too few cells",
                CASE4,
                "fuzzy/position.txt",
                ("sub", "VS              | VL  VL  L   M   M", "VS              | VL  VL  L   M"),
                "position.txt",
            ),
            ("table:not utf-8", CASE4, "fuzzy/q6.txt", ("bytes", b"\xff\xfe\x00bad"), "q6.txt"),
        ]
    )


ALL = CASES + syntax_cases()


def edit(root: Path, file: str, how: tuple) -> None:
    target = root / file
    text = target.read_text(encoding="utf-8") if how[0] != "bytes" else ""
    if how[0] == "set":
        _, name, value = how
        pattern = re.compile(rf"^(\s*){re.escape(name)}\s*=.*$", re.MULTILINE)
        if pattern.search(text):
            text = pattern.sub(lambda m: f"{m.group(1)}{name} = {value}", text, count=1)
        else:  # a key that is not there: add it at the top level
            text = f"{name} = {value}\n" + text
    elif how[0] == "append":
        text += how[1]
    elif how[0] == "raw":
        text = how[1] + text
    elif how[0] == "replace":
        text = how[1]
    elif how[0] == "sub":
        assert how[1] in text, how
        text = text.replace(how[1], how[2], 1)
    elif how[0] == "bytes":
        target.write_bytes(how[1])
        return
    target.write_text(text, encoding="utf-8")


def snapshot(root: Path) -> dict[str, str]:
    state = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            path = Path(dirpath) / name
            rel = str(path.relative_to(root))
            state[rel] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "dir"
    return state


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("pristine") / "configs"
    shutil.copytree(CONFIGS, root)
    return root


def check_clean(result, before: dict, after: dict, names: str) -> str:
    assert "Traceback" not in result.output and "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("error: "), line
    assert names in line, line
    assert "np.float64" not in line and "np.int64" not in line, line
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert after == before, "a file was created or changed"
    return line


@pytest.mark.slow
@pytest.mark.parametrize(
    ("case", "experiment", "file", "how", "names"), ALL, ids=[c[0] for c in ALL]
)
def test_bad_config_is_one_line_exit_2_and_touches_nothing(
    pristine: Path, tmp_path: Path, case: str, experiment: str, file: str, how: tuple, names: str
) -> None:
    root = tmp_path / "configs"
    shutil.copytree(pristine, root)
    edit(root, file, how)
    before = snapshot(tmp_path)
    result = runner.invoke(app, ["learn", str(root / experiment), "-d", str(tmp_path / "runs")])
    line = check_clean(result, before, snapshot(tmp_path), Path(names).name)
    if how[0] in {"set", "append"} and names.endswith(".toml"):
        assert re.search(r"\.toml(:\d+)?: ", line), line  # FILE[:LINE]: …
        assert expected_field(how) in named_fields(line), line


#: Cases whose error names the table rather than the key: a check across fields (the servo's
#: stability needs kp and kd, one amplitude per frequency, rho_min below rho_max) or an unknown
#: table. Every other case must name the key it sets.
NAMES_THE_TABLE = {
    ("set", "kp"): "gains",
    ("set", "kd"): "gains",
    ("set", "rho_min"): "output",
    ("set", "rho_max"): "output",
    ("append", "amplitudes_rad"): "noise",
    ("append", "frequencies_hz"): "noise",
    ("append", "x"): None,  # [extra] x = 1, [bogus] x = 1: the unknown table itself
}


def expected_field(how: tuple) -> str:
    """The field a case's error must name (see :data:`NAMES_THE_TABLE` for the exceptions)."""
    if how[0] == "set":
        key_name = how[1]
    else:
        lines = how[1].strip().splitlines()
        key_name = lines[-1].split("=")[0].strip()
    if (how[0], key_name) not in NAMES_THE_TABLE:
        return key_name
    table = NAMES_THE_TABLE[(how[0], key_name)]
    if table is None:  # the table of the appended text: "[extra]" -> extra
        return how[1].strip().splitlines()[0].strip("[]").split(".")[-1]
    return table


def named_fields(line: str) -> set[str]:
    """Every dotted part of every field an error line names (``field 'a.b[0]'`` -> a, b)."""
    fields = re.findall(r"field '([^']+)'", line)
    assert fields, f"the error names no field: {line}"
    return {part for f in fields for part in re.split(r"[.\[\]]", f) if part}


def arg_cases(root: Path, tmp: Path) -> list[tuple[list[str], str]]:
    exp = str(root / CASE1)
    fifo = tmp / "fifo"
    os.mkfifo(fifo)
    (tmp / "dir.h5").mkdir()
    (tmp / "notes.txt").write_text("notes\n")
    loop = tmp / "loop.h5"
    os.symlink(loop, loop)
    csv_neg = tmp / "neg.csv"
    csv_neg.write_text("1e-5,-6e-4,2e-5,6e-4,1e-4\n")
    csv_nan = tmp / "nan.csv"
    csv_nan.write_text("1e-5,nan,2e-5,6e-4,1e-4\n")
    csv_cols = tmp / "cols.csv"
    csv_cols.write_text("1e-5,6e-4,2e-5\n")
    fuzzy = str(root / FUZZY)
    return [
        (["simulate", exp, "-n", "0", "-d", str(tmp / "r")], "--executions"),
        (["simulate", exp, "-n", "-1", "-d", str(tmp / "r")], "--executions"),
        (["simulate", exp, "-n", "1000000000", "-d", str(tmp / "r")], "--executions"),
        (["simulate", exp, "-n", "abc", "-d", str(tmp / "r")], "--executions"),
        (["learn"], "ilccf learn"),
        (["learn", exp, "--bogus"], "--bogus"),
        (["bogus"], "bogus"),
        (["learn", str(tmp / "missing.toml")], "missing.toml"),
        (["learn", exp, "-o", str(tmp / "dir.h5")], "dir.h5"),
        (["learn", exp, "-o", str(fifo)], "fifo"),
        (["learn", exp, "-o", str(loop)], "loop.h5"),
        (["learn", exp, "-o", str(tmp / "notes.txt")], "notes.txt"),
        (["learn", exp, "-o", exp], "case1_fixed_rho025.toml"),
        (["learn", exp, exp, "-o", str(tmp / "x.h5")], "--output"),
        (["report", str(tmp / "notes.txt")], "notes.txt"),
        (["report", str(tmp / "missing.h5")], "missing.h5"),
        (["report", str(tmp / "dir.h5")], "dir.h5"),
        (["fuzzy", "eval", fuzzy, str(csv_neg)], "neg.csv"),
        (["fuzzy", "eval", fuzzy, str(csv_nan)], "nan.csv"),
        (["fuzzy", "eval", fuzzy, str(csv_cols)], "cols.csv"),
        (["fuzzy", "eval", fuzzy, str(csv_neg), "--universes", "1,2,3"], "--universes"),
        (["fuzzy", "eval", fuzzy, str(csv_neg), "--universes", "1,2,3,4,nan"], "--universes"),
        (["fuzzy", "show", str(tmp / "missing.toml")], "missing.toml"),
        (["validate", str(tmp / "notes.txt")], "notes.txt"),
        (["check-timing", exp, "--plot", str(tmp / "dir.h5")], "dir.h5"),
    ]


ARG_COUNT = 25


@pytest.mark.slow
@pytest.mark.parametrize("number", range(ARG_COUNT))
def test_bad_argument_is_one_line_exit_2_and_touches_nothing(
    pristine: Path, tmp_path: Path, number: int
) -> None:
    cases = arg_cases(pristine, tmp_path)
    assert len(cases) == ARG_COUNT
    args, names = cases[number]
    before = snapshot(tmp_path)
    pristine_before = snapshot(pristine)
    result = runner.invoke(app, args)
    check_clean(result, before, snapshot(tmp_path), names)
    assert snapshot(pristine) == pristine_before


def test_the_matrix_has_at_least_150_distinct_bad_inputs() -> None:
    ids = [c[0] for c in ALL] + [f"arg{n}" for n in range(ARG_COUNT)]
    assert len(set(ids)) == len(ids) >= 150


@pytest.mark.slow
def test_urdfdom_output_is_folded_into_the_one_line(pristine: Path, tmp_path: Path) -> None:
    """urdfdom writes to file descriptor 2 itself: only a real process shows whether it leaks."""
    import subprocess
    import sys

    root = tmp_path / "configs"
    shutil.copytree(pristine, root)
    edit(
        root,
        "robots/ra610.urdf",
        ("sub", '<joint name="joint_2"', '<joint name="joint_2" type="x"'),
    )
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            "from ilccf_cli._entry import main; main()",
            "validate",
            str(root / CASE1),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert "ra610.urdf: URDF does not parse" in lines[0] and "(urdfdom: " in lines[0], lines[0]
