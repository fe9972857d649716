"""Load an experiment TOML and every file it names; paths resolve relative to the naming file."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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


def load_experiment(file: Path) -> LoadedExperiment:
    """Read and validate an experiment, its robot and path configs and the robot's URDF text."""
    data, text = load_toml(file)
    config = validate(ExperimentConfig, data, file, text)
    texts = {str(file): text}

    robot_file = resolve(file, config.robot)
    robot_data, robot_text = _referenced(file, text, "robot", robot_file)
    robot = validate(RobotConfig, robot_data, robot_file, robot_text)
    texts[str(robot_file)] = robot_text

    path_file = resolve(file, config.path)
    path_data, path_text = _referenced(file, text, "path", path_file)
    path = validate(PathConfig, path_data, path_file, path_text)
    texts[str(path_file)] = path_text

    urdf_file = resolve(robot_file, robot.urdf)
    if not urdf_file.is_file():
        line = locate(robot_text, ("urdf",))
        found = "a directory" if urdf_file.is_dir() else "no such file"
        raise InputError(
            f"{robot_file}:{line}: field 'urdf': expected a URDF file, found {found} at {urdf_file}"
        )
    texts[str(urdf_file)] = read_text(urdf_file, "URDF file")

    if config.regulator.kind == "fuzzy":
        regulator_file = resolve(file, config.regulator.file)
        if not regulator_file.is_file():
            line = locate(text, ("regulator", "file"))
            raise InputError(
                f"{file}:{line}: field 'regulator.file': regulator file {regulator_file} not found"
            )
    return LoadedExperiment(file, config, robot_file, robot, path_file, path, urdf_file, texts)


def _referenced(file: Path, text: str, field: str, target: Path) -> tuple[dict[str, Any], str]:
    """Load the TOML file that field ``field`` of ``file`` names; a missing one names the field."""
    if not target.is_file():
        line = locate(text, (field,))
        found = "a directory" if target.is_dir() else "no such file"
        raise InputError(
            f"{file}:{line}: field '{field}': expected a TOML file, found {found} at {target}"
        )
    return load_toml(target)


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
                f"entries (one per joint of {loaded.urdf_file.name}), found {len(values)}"
            )
