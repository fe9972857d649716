"""Recordings of a real robot (CSV and ROS 2 bags): round trips, the resampling rule, and the
matrix of bad recordings, each refused with one line that names the file and what is wrong."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ilccf_cli.errors import InputError
from ilccf_cli.storage import (
    COMMAND_TOPIC,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    RecordingSpec,
    bag_typestore,
    csv_text,
    read_bag_command,
    read_recording,
    resample,
    resample_recording,
    write_bag,
    write_csv_recording,
)

TS = 1e-3
T = 200
JOINTS = tuple(f"joint_{i}" for i in range(1, 7))
LOWER = np.array([-2.9, -2.0, -2.5, -3.3, -2.1, -6.2])
UPPER = -LOWER
BASE = np.array([-0.011, -1.415, 0.632, 0.0, -0.787, 0.0])


def desired() -> np.ndarray:
    """A smooth joint path (T + 1, 6): joint 4 moves by 0.02 rad about 0, joint 6 stays at 0."""
    k = np.arange(T + 1)[:, None]
    amplitude = np.array([0.05, 0.04, 0.03, 0.02, 0.03, 0.0])
    return BASE + amplitude * np.sin(2 * np.pi * k / T)


def readings() -> np.ndarray:
    """Encoder readings (T + 1, 6): the desired path, a little off, on a 17-bit grid."""
    rng = np.random.default_rng(7)
    step = 2 * np.pi / 2**17
    return step * np.rint((desired() + 1e-3 * rng.standard_normal((T + 1, 6))) / step)


SPEC = RecordingSpec(JOINTS, TS, T, LOWER, UPPER, desired())
TIMES = np.arange(T + 1) * TS


def test_csv_round_trip_gives_the_same_doubles(tmp_path: Path) -> None:
    file = tmp_path / "rec.csv"
    write_csv_recording(file, JOINTS, TIMES, readings())
    out = resample_recording(read_recording(file), SPEC)
    assert np.array_equal(out, readings())  # bit for bit: 17 digits and snapped times


@pytest.mark.slow
def test_bag_round_trip_gives_the_same_doubles(tmp_path: Path) -> None:
    bag = tmp_path / "rec"
    write_bag(bag, JOINTS, TIMES, readings())
    assert (bag / "metadata.yaml").is_file() and (bag / "rec.mcap").is_file()
    for path in (bag, bag / "rec.mcap"):  # the folder or its .mcap file
        out = resample_recording(read_recording(path), SPEC)
        assert np.array_equal(out, readings())


@pytest.mark.slow
def test_bag_types_are_the_ros2_definitions() -> None:
    """The message definitions (and so their RIHS01 hashes) are those of ROS 2 Humble."""
    from rosbags.typesys import Stores, get_typestore

    humble = get_typestore(Stores.ROS2_HUMBLE)
    for name in (JOINT_STATE, JOINT_TRAJECTORY):
        assert bag_typestore().generate_msgdef(name) == humble.generate_msgdef(name)


@pytest.mark.slow
def test_command_bags_round_trip_as_trajectory_and_as_state(tmp_path: Path) -> None:
    r = readings()[:T]
    for message in (JOINT_TRAJECTORY, JOINT_STATE):
        bag = tmp_path / message.rsplit("/", 1)[1]
        write_bag(bag, JOINTS, TIMES[:T], r, message, COMMAND_TOPIC)
        names, t, positions = read_bag_command(bag)
        assert names == JOINTS and np.array_equal(positions, r)
        assert np.max(np.abs(t - TIMES[:T])) < 1e-12


@pytest.mark.slow
def test_a_bag_is_replaced_whole_and_nothing_else_is(tmp_path: Path) -> None:
    bag = tmp_path / "next"
    write_bag(bag, JOINTS, TIMES, readings())
    write_bag(bag, JOINTS, TIMES, readings() + 1e-3)
    assert np.array_equal(resample_recording(read_recording(bag), SPEC), readings() + 1e-3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["next"]  # no temporary left
    other = tmp_path / "folder"
    other.mkdir()
    with pytest.raises(InputError, match="not a ROS 2 bag; refusing"):
        write_bag(other, JOINTS, TIMES, readings())


def test_columns_in_another_order_are_matched_by_name(tmp_path: Path) -> None:
    order = [3, 0, 5, 1, 4, 2]
    file = tmp_path / "rec.csv"
    file.write_text(csv_text([JOINTS[i] for i in order], TIMES, readings()[:, order]))
    assert np.array_equal(resample_recording(read_recording(file), SPEC), readings())


def test_bag_messages_with_joints_in_another_order_are_matched_by_name(tmp_path: Path) -> None:
    bag = tmp_path / "rec"
    order = [5, 4, 3, 2, 1, 0]
    _raw_bag(bag, [(ns, [JOINTS[i] for i in order], row[order]) for ns, row in _rows()])
    assert np.array_equal(resample_recording(read_recording(bag), SPEC), readings())


def test_csv_units_in_the_header_and_an_offset_clock_are_accepted(tmp_path: Path) -> None:
    """``t [s]`` / ``joint [rad]`` headers (as export writes) and time from any origin."""
    file = tmp_path / "rec.csv"
    text = csv_text(JOINTS, 1234.5 + TIMES, readings())
    header, rest = text.split("\n", 1)
    file.write_text("# logged by the controller\n" + "t [s]," + header[2:] + "\n" + rest)
    out = resample_recording(read_recording(file), SPEC)
    # 1234.5 + k Ts - 1234.5 is k Ts to within 1e-12 s: every sample snaps, values unchanged
    assert np.array_equal(out, readings())


def test_resampling_of_a_faster_jittery_recording_is_linear_interpolation() -> None:
    """A 4 kHz log with jitter (≤ Ts/10): a linear signal is reproduced to rounding."""
    rng = np.random.default_rng(3)
    rel = np.sort(np.concatenate([[0.0], rng.uniform(0, T * TS, 4 * T), [T * TS]]))
    x = np.column_stack([2.0 * rel - 0.1, -0.5 * rel])
    out = resample(rel, x, TS, T)
    tau = np.arange(T + 1) * TS
    assert np.max(np.abs(out - np.column_stack([2.0 * tau - 0.1, -0.5 * tau]))) < 1e-14


def test_resampling_between_samples_interpolates_and_on_a_sample_snaps() -> None:
    rel = np.array([0.0, 0.4e-3, 1.0e-3 + 5e-7, 2.0e-3])  # the third is 0.5 µs off k = 1
    x = np.array([[0.0], [4.0], [7.0], [9.0]])
    out = resample(rel, x, TS, 2)
    assert out[:, 0].tolist() == [0.0, 7.0, 9.0]
    rel2 = np.array([0.0, 0.4e-3, 1.4e-3, 2.0e-3])
    mid = resample(rel2, x, TS, 2)[1, 0]
    assert mid == pytest.approx(4.0 + (1.0 - 0.4) / (1.4 - 0.4) * 3.0, rel=1e-12)


# --- the matrix of bad recordings ------------------------------------------------------------


def _rows(times: np.ndarray | None = None, R: np.ndarray | None = None) -> list:
    times = TIMES if times is None else times
    R = readings() if R is None else R
    return [(round(t * 1e9), row) for t, row in zip(times.tolist(), R, strict=True)]


def _raw_bag(
    folder: Path, messages: list[tuple[int, list[str], np.ndarray]], msgtype: str = JOINT_STATE
) -> None:
    """A bag of JointState messages (stamp ns, names, positions) exactly as given."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = bag_typestore()
    header, time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    state = store.types[JOINT_STATE]
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/joint_states", msgtype, typestore=store)
        for n, (ns, names, position) in enumerate(messages):
            msg = state(
                header=header(stamp=time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                name=list(names),
                position=np.asarray(position, dtype=float),
                velocity=np.empty(0),
                effort=np.empty(0),
            )
            writer.write(connection, n, store.serialize_cdr(msg, JOINT_STATE))


Maker = Callable[[Path], Path]


def _csv(joints, t, x) -> Maker:
    def make(folder: Path) -> Path:
        file = folder / "rec.csv"
        file.write_text(csv_text(list(joints), np.asarray(t), np.asarray(x)))
        return file

    return make


def _bag(joints, t, x) -> Maker:
    def make(folder: Path) -> Path:
        write_bag(folder / "rec", list(joints), np.asarray(t), np.asarray(x))
        return folder / "rec"

    return make


def _text(name: str, content: str | bytes) -> Maker:
    def make(folder: Path) -> Path:
        file = folder / name
        if isinstance(content, bytes):
            file.write_bytes(content)
        else:
            file.write_text(content)
        return file

    return make


def _raw(messages: list, msgtype: str = JOINT_STATE) -> Maker:
    def make(folder: Path) -> Path:
        _raw_bag(folder / "rec", messages, msgtype)
        return folder / "rec"

    return make


def _call(make: Callable[[Path], None], name: str) -> Maker:
    def made(folder: Path) -> Path:
        make(folder / name)
        return folder / name

    return made


def _with(x: np.ndarray, i: int, j: int, value: float) -> np.ndarray:
    x = x.copy()
    x[i, j] = value
    return x


def _garbage_mcap(folder: Path) -> Path:
    file = folder / "rec.mcap"
    file.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    return file


def _not_a_bag(folder: Path) -> Path:
    (folder / "rec").mkdir()
    (folder / "rec" / "notes.txt").write_text("hello")
    return folder / "rec"


def bad_cases(
    joints: tuple[str, ...], times: np.ndarray, R: np.ndarray
) -> dict[str, tuple[Maker, str]]:
    """Every bad recording of an execution whose good recording is R (T + 1, m) at ``times``.

    case -> (how to make its file in a folder, what the error must say). The messages are those
    of T = 200, Ts = 1 ms and this module's limits; another execution gets other numbers in a
    few of them (durations, limits).
    """
    J = list(joints)
    n = len(times) - 1
    ts = float(times[1] - times[0])
    m = len(J)
    header = "t," + ",".join(J)
    zeros = ",".join(["0"] * (m + 1))
    swapped = times.copy()
    swapped[50], swapped[51] = swapped[51], swapped[50]
    duplicate = times.copy()
    duplicate[80] = duplicate[79]
    keep = np.r_[0:100, 103 : n + 1]  # 3 ms without a sample
    # The joint whose values in degrees stay smallest (within any limits) yet lie farthest from
    # the path in radians: joint 4 here (about 0 ± 1.1 "rad").
    far = np.max(np.abs(np.rad2deg(R) - R), axis=0)
    far[np.max(np.abs(np.rad2deg(R)), axis=0) > 2.0] = -1.0
    jd = int(np.argmax(far))
    degrees4 = R.copy()
    degrees4[:, jd] = np.rad2deg(R[:, jd])
    rows = [(ns, J, row) for ns, row in _rows(times, R)]
    other = list(rows)
    other[6] = (rows[6][0], [*J[:-1], "gripper"], rows[6][2])
    short = list(rows)
    short[9] = (rows[9][0], J, rows[9][2][:-1])
    backwards = list(rows)
    backwards[20], backwards[21] = (rows[21][0], *rows[20][1:]), (rows[20][0], *rows[21][1:])
    truncated = _bag(J, times, R)

    def cut(folder: Path) -> Path:
        bag = truncated(folder)
        mcap = bag / "rec.mcap"
        mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
        return bag

    longer = np.arange(n + 11) * ts
    gripper = np.hstack([R, R[:, :1]])
    nan_time = np.where(np.arange(n + 1) == 9, np.nan, times)
    return {
        "csv missing joint": (_csv(J[:-1], times, R[:, :-1]), f"joint(s) {J[-1]} missing"),
        "bag missing joint": (_bag(J[1:], times, R[:, 1:]), f"joint(s) {J[0]} missing"),
        "csv extra joint": (_csv([*J, "gripper"], times, gripper), "gripper are not joints of"),
        "bag extra joint": (_bag([*J, "gripper"], times, gripper), "gripper are not joints of"),
        "csv non-monotonic time": (
            _csv(J, swapped, R),
            "line 53: timestamp t = 0.05 s comes before the previous 0.051 s",
        ),
        "csv duplicate time": (
            _csv(J, duplicate, R),
            "line 82: duplicate timestamp t = 0.079 s (the same as line 81)",
        ),
        "bag duplicate time": (_bag(J, duplicate, R), "message 81: duplicate timestamp"),
        "bag non-monotonic stamps": (
            _raw(backwards),
            "message 22: timestamp t = 0.02 s comes before",
        ),
        "csv gap": (_csv(J, times[keep], R[keep]), "line 102: gap of 0.004 s after t = 0.099 s"),
        "bag gap": (_bag(J, times[keep], R[keep]), "message 101: gap of 0.004 s"),
        "csv too short": (_csv(J, times[:150], R[:150]), "lasts 0.149 s (150 samples); expected"),
        "csv too long": (
            _csv(J, longer, np.vstack([R, R[-10:]])),
            f"lasts {longer[-1]:.9g} s ({n + 11} samples); expected the execution's T·Ts",
        ),
        "bag too short": (_bag(J, times[:-5], R[:-5]), f"lasts {times[-6]:.9g} s"),
        "csv NaN position": (
            _csv(J, times, _with(R, 40, 2, np.nan)),
            f"line 42: joint '{J[2]}' is nan",
        ),
        "bag NaN position": (
            _bag(J, times, _with(R, 40, 2, np.nan)),
            f"message 41: joint '{J[2]}' is nan",
        ),
        "csv infinite position": (
            _csv(J, times, _with(R, 3, 0, np.inf)),
            f"joint '{J[0]}' is inf",
        ),
        "csv NaN time": (_csv(J, nan_time, R), "line 11: timestamp is nan"),
        "csv degrees": (_csv(J, times, np.rad2deg(R)), "looks like degrees, not radians"),
        "bag degrees": (_bag(J, times, np.rad2deg(R)), "looks like degrees, not radians"),
        "csv degrees within limits": (
            _csv(J, times, degrees4),
            f"joint '{J[jd]}' looks like degrees, not radians: it lies up to",
        ),
        "csv unit deg": (
            _text("rec.csv", header.replace(f",{J[1]}", f",{J[1]} [deg]") + f"\n{zeros}\n"),
            f"column '{J[1]}' is in 'deg'; expected joint positions in rad (degrees",
        ),
        "csv time in ms": (
            _text("rec.csv", header.replace("t,", "t [ms],") + f"\n{zeros}\n"),
            "column 't' is in 'ms'",
        ),
        "csv beyond limits": (
            _csv(J, times, _with(R, 60, 1, -7.5)),
            f"line 62: joint '{J[1]}' is -7.5 rad, beyond its limits",
        ),
        "csv ragged row": (
            _text("rec.csv", f"{header}\n{zeros}\n{zeros[2:]}\n"),
            f"line 3: expected {m + 1} cells as in the header, found {m}",
        ),
        "csv not a number": (
            _text("rec.csv", f"{header}\n0,0,abc{zeros[5:]}\n"),
            f"line 2: column '{J[1]}': expected a number, found 'abc'",
        ),
        "csv no t column": (
            _text("rec.csv", f"time{header[1:]}\n{zeros}\n"),
            "no column 't'",
        ),
        "csv column twice": (
            _text("rec.csv", f"{header},{J[1]}\n{zeros},0\n"),
            f"column '{J[1]}' appears twice",
        ),
        "csv empty file": (_text("rec.csv", ""), "empty recording (no header, no samples)"),
        "csv header only": (
            _text("rec.csv", header + "\n"),
            "empty recording (a header and no samples)",
        ),
        "csv binary": (
            _text("rec.csv", b"\x89HDF\r\n\x1a\n\xff\xfe" + bytes(200)),
            "not a text CSV file",
        ),
        "bag empty": (_raw([]), "empty recording (no sensor_msgs/msg/JointState messages)"),
        "bag wrong message type": (
            _call(lambda f: write_bag(f, J, times, R, JOINT_TRAJECTORY, COMMAND_TOPIC), "rec"),
            "no sensor_msgs/msg/JointState messages; the bag's topics: /ilccf/command "
            "(trajectory_msgs/msg/JointTrajectory)",
        ),
        "bag other joints mid-stream": (_raw(other), "message 7: joints"),
        "bag fewer positions than names": (
            _raw(short),
            f"message 10: {m - 1} positions for {m} joint names",
        ),
        "mcap garbage": (_garbage_mcap, "not a readable ROS 2 bag"),
        "bag truncated": (cut, "not a readable ROS 2 bag"),
        "folder not a bag": (_not_a_bag, "not a ROS 2 bag (a bag folder holds metadata.yaml"),
        "unknown suffix": (_text("rec.txt", "t\n0\n"), "expected a .csv file or a ROS 2 bag"),
        "missing file": (lambda folder: folder / "absent.csv", "recording not found"),
    }


BAD = bad_cases(JOINTS, TIMES, readings())


def test_the_matrix_has_at_least_20_bad_recordings() -> None:
    assert len(BAD) >= 20


def test_the_degrees_within_limits_case_names_its_figures(tmp_path: Path) -> None:
    file = BAD["csv degrees within limits"][0](tmp_path)
    with pytest.raises(
        InputError, match=r"up to 1\.21 rad from the desired path, × π/180 within 0\.00281"
    ):
        resample_recording(read_recording(file), SPEC)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_recording_is_one_line_naming_the_file_and_what_is_wrong(
    case: str, tmp_path: Path
) -> None:
    make, expected = BAD[case]
    file = make(tmp_path)
    with pytest.raises(InputError) as info:
        resample_recording(read_recording(file), SPEC)
    message = str(info.value)
    assert "\n" not in message
    assert info.value.exit_code == 2
    assert message.startswith(str(file)) or message.startswith(str(file / "rec.mcap")), message
    assert expected in message, message
