"""Load an experiment TOML and every file it names; paths resolve relative to the naming file."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ilccf_cli.config._models import ExperimentConfig, PathConfig, RobotConfig
from ilccf_cli.config._toml import load_toml, locate, read_text, validate
from ilccf_cli.errors import InputError


@dataclass(frozen=True)
class LoadedExperiment:
    """An experiment config with the configs it references, validated, and their texts.

    Attributes
    ----------
    file, robot_file, path_file, urdf_file : resolved paths.
    config, robot, path : the validated models.
    texts : text of every file read, keyed by its path as written in the run (for reproducibility).
    """

    file: Path
    config: ExperimentConfig
    robot_file: Path
    robot: RobotConfig
    path_file: Path
    path: PathConfig
    urdf_file: Path
    texts: dict[str, str]

    def line_of(self, file: Path, loc: tuple[str, ...]) -> str:
        """``file:line`` of the key at ``loc`` in a loaded TOML file (or just ``file``)."""
        line = locate(self.texts.get(str(file), ""), loc)
        return f"{file}:{line}" if line else str(file)


def resolve(base: Path, name: str) -> Path:
    """Resolve ``name`` relative to the directory of the file ``base``."""
    candidate = Path(name)
    return candidate if candidate.is_absolute() else Path(os.path.normpath(base.parent / candidate))


PACKAGE_SCHEME = "package://"


def resolve_urdf(robot_file: Path, name: str) -> Path:
    """The URDF file a robot TOML names: a path relative to it, or a ``package://`` address.

    ``package://<distribution>/<path>`` is a file inside the installed Python distribution
    (``importlib.metadata``): first ``cmeel.prefix/share/<distribution>/<path>`` (where cmeel
    wheels such as example-robot-data install their data), then ``<path>`` under its root.
    Raises InputError naming the TOML file when the distribution is not installed.
    """
    if not name.startswith(PACKAGE_SCHEME):
        return resolve(robot_file, name)
    from importlib import metadata

    distribution, _, inside = name[len(PACKAGE_SCHEME) :].partition("/")
    try:
        dist = metadata.distribution(distribution)
    except metadata.PackageNotFoundError:
        raise InputError(
            f"{robot_file}: field 'urdf': {name} needs the Python distribution "
            f"'{distribution}', which is not installed (pip install {distribution})"
        ) from None
    for candidate in (f"cmeel.prefix/share/{distribution}/{inside}", inside):
        located = Path(str(dist.locate_file(candidate)))
        if located.is_file():
            return located
    return Path(str(dist.locate_file(f"cmeel.prefix/share/{distribution}/{inside}")))


def load_experiment(file: Path) -> LoadedExperiment:
    """Read and validate an experiment, its robot and path configs and the robot's URDF text."""
    data, text = load_toml(file)
    config = validate(ExperimentConfig, data, file, text)
    texts = {str(file): text}

    robot_file = resolve(file, config.robot)
    robot_data, robot_text = load_toml(robot_file)
    robot = validate(RobotConfig, robot_data, robot_file, robot_text)
    texts[str(robot_file)] = robot_text

    path_file = resolve(file, config.path)
    path_data, path_text = load_toml(path_file)
    path = validate(PathConfig, path_data, path_file, path_text)
    texts[str(path_file)] = path_text

    urdf_file = resolve_urdf(robot_file, robot.urdf)
    texts[str(urdf_file)] = read_text(urdf_file, "URDF file")

    if config.regulator.kind == "fuzzy":
        regulator_file = resolve(file, config.regulator.file)
        if not regulator_file.is_file():
            line = locate(text, ("regulator", "file"))
            raise InputError(
                f"{file}:{line}: field 'regulator.file': regulator file {regulator_file} not found"
            )
    return LoadedExperiment(file, config, robot_file, robot, path_file, path, urdf_file, texts)


def check_joint_count(loaded: LoadedExperiment, joints: int) -> None:
    """Raise InputError when gains or the IK seed do not have one entry per joint."""
    for field, values, where in (
        (("gains", "kp"), loaded.robot.gains.kp, loaded.robot_file),
        (("gains", "kd"), loaded.robot.gains.kd, loaded.robot_file),
        (("ik", "seed_rad"), loaded.path.ik.seed_rad, loaded.path_file),
    ):
        if len(values) != joints:
            raise InputError(
                f"{loaded.line_of(where, field)}: field '{'.'.join(field)}': expected {joints} "
                f"entries (one per moving joint of {loaded.urdf_file.name}"
                + (", after locked_joints" if loaded.robot.locked_joints else "")
                + f"), found {len(values)}"
            )
