"""Pydantic models of the robot, path and experiment TOML files.

Every model forbids unknown keys and describes every field; `ilccf schema` prints the JSON Schema.
Units are in the field names where they are not SI (``radius_mm``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _true_as_text(value: object) -> object:
    """TOML ``true`` for a choice whose option is named "true" (``velocity = true``)."""
    return "true" if value is True else value


def _positive(values: list[float], name: str) -> list[float]:
    bad = [v for v in values if not v > 0.0]
    if bad:
        raise ValueError(f"every {name} must be positive, found {bad[0]!r}")
    return values


# --- robot --------------------------------------------------------------------------------------
class Gains(Strict):
    """PD gains of the computed-torque loop, u = -Kp q - Kd qdot + Kp r (SPEC eq. 3)."""

    kp: list[float] = Field(description="Diagonal of Kp, one per joint, 1/s^2.")
    kd: list[float] = Field(description="Diagonal of Kd, one per joint, 1/s.")

    @field_validator("kp", "kd")
    @classmethod
    def _check_positive(cls, v: list[float]) -> list[float]:
        return _positive(v, "gain")


class Servo(Strict):
    """The digital servo that computes the torque and holds it to its next tick."""

    rate_hz: float | None = Field(
        default=None,
        gt=0.0,
        description="Servo rate in Hz, a whole multiple of the learning rate; default: the "
        "learning rate (as on the paper's dSPACE).",
    )


class Uncertainty(Strict):
    """How the nominal model used by the computed torque differs from the true robot."""

    rule: Literal["none", "uniform", "per-link"] = Field(
        default="none",
        description="none: nominal = true; uniform: every link's mass, first moment and inertia "
        "scaled by 1 + delta; per-link: each link scaled by 1 + d_i, d_i uniform in "
        "[-delta, delta].",
    )
    delta: float = Field(default=0.05, ge=0.0, lt=1.0, description="Relative size, 0.05 = 5 %.")
    seed: int = Field(default=0, ge=0, description="Seed of the per-link draw.")


LimitValue = float | list[float] | None


class LimitsConfig(Strict):
    """Joint limits that replace the URDF's: a number for every joint, or a list, one per joint.

    ``inf`` removes a limit (TOML writes it ``inf``); a key left out keeps the URDF's value.
    """

    lower_rad: LimitValue = Field(default=None, description="Lower joint position limits, rad.")
    upper_rad: LimitValue = Field(default=None, description="Upper joint position limits, rad.")
    velocity_rad_s: LimitValue = Field(
        default=None, description="Largest joint speed abs(qdot), rad/s (positive or inf)."
    )
    effort_nm: LimitValue = Field(
        default=None,
        description="Largest joint torque abs(tau), N m (positive or inf): the servo saturates "
        "its torque here, as a drive does.",
    )

    @field_validator("lower_rad", "upper_rad", "velocity_rad_s", "effort_nm")
    @classmethod
    def _not_nan(cls, v: LimitValue) -> LimitValue:
        values = [] if v is None else (v if isinstance(v, list) else [v])
        if any(x != x for x in values):
            raise ValueError("expected a number or inf, found nan")
        return v

    @field_validator("velocity_rad_s", "effort_nm")
    @classmethod
    def _positive_limit(cls, v: LimitValue) -> LimitValue:
        values = [] if v is None else (v if isinstance(v, list) else [v])
        bad = [x for x in values if not x > 0.0]
        if bad:
            raise ValueError(f"expected a positive number or inf, found {bad[0]:g}")
        return v


class RobotConfig(Strict):
    """A robot: URDF, tool frame, PD gains, servo, joint limits and model uncertainty."""

    urdf: str = Field(
        description="URDF file, relative to this TOML file, or "
        "'package://<distribution>/<path>': a file shipped inside an installed Python "
        "distribution (example-robot-data installs its robots under cmeel.prefix/share/"
        "<distribution>/), found at load time."
    )
    tool_frame: str = Field(description="Name of the tool frame; its z-axis is the tool axis O.")
    locked_joints: dict[str, float] = Field(
        default_factory=dict,
        description="Joints removed from the model at a fixed value, name -> rad (m for a "
        "prismatic joint), with pinocchio's reduced model: fingers, a mimic joint's leader. "
        "A mimic joint is locked with its leader.",
    )
    held_joints: list[str] | None = Field(
        default=None,
        description="Joints held at their path value by one contour component each (the "
        "paper's q6 - q6_d): exactly m - 5 of them for m joints, so that H is square. Default: "
        "the last joint on a six-joint arm.",
    )
    gains: Gains = Field(description="PD gains.")
    servo: Servo = Field(default_factory=Servo, description="Digital servo.")
    uncertainty: Uncertainty = Field(default_factory=Uncertainty, description="Model uncertainty.")
    limits: LimitsConfig = Field(
        default_factory=LimitsConfig, description="Joint limits replacing the URDF's."
    )


# --- path ---------------------------------------------------------------------------------------
class CircleConfig(Strict):
    """The circle to contour, in the robot base frame."""

    radius_mm: float = Field(gt=0.0, description="Radius R, mm.")
    center_mm: tuple[float, float, float] = Field(description="Centre c, mm.")
    normal: tuple[float, float, float] = Field(description="Plane normal n (normalised on load).")

    @field_validator("normal")
    @classmethod
    def _nonzero(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if sum(x * x for x in v) < 1e-24:
            raise ValueError(f"the normal must be a non-zero vector, found {list(v)}")
        return v


class OrientationKey(Strict):
    """A key tool axis at a fraction of the path's arc length."""

    at: float = Field(ge=0.0, le=1.0, description="Fraction of the arc length, 0 to 1.")
    tool_axis: tuple[float, float, float] = Field(description="Tool axis there (normalised).")


class OrientationConfig(Strict):
    """Tool orientation along the path: a fixed tool axis, or key axes interpolated (slerp)."""

    tool_axis: tuple[float, float, float] = Field(
        default=(0.0, 0.0, -1.0), description="Desired tool axis O_d (normalised on load)."
    )
    q6_rad: float = Field(
        default=0.0,
        description="Desired angle of the held joint (the paper's q6_d) when one joint is held, "
        "rad.",
    )
    held_rad: list[float] | None = Field(
        default=None,
        description="Desired angle of each held joint, in the robot's held_joints order, rad; "
        "needed when more than one joint is held (replaces q6_rad).",
    )
    keys: list[OrientationKey] | None = Field(
        default=None,
        description="Key tool axes along the path, 'at' from 0 to 1 strictly increasing; the "
        "axis turns between them on a great circle (slerp with a smoothstep). Replaces "
        "tool_axis.",
    )

    @model_validator(mode="after")
    def _axis_or_keys(self) -> OrientationConfig:
        if self.keys is not None and "tool_axis" in self.model_fields_set:
            raise ValueError("expected either tool_axis or keys, found both")
        return self

    @field_validator("tool_axis")
    @classmethod
    def _nonzero(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if sum(x * x for x in v) < 1e-24:
            raise ValueError(f"the tool axis must be a non-zero vector, found {list(v)}")
        return v


Point = tuple[float, float, float]


class LineSegment(Strict):
    """A straight segment from start to end."""

    kind: Literal["line"] = Field(description="Segment kind.")
    start_mm: Point = Field(description="Start point, mm (where the previous segment ends).")
    end_mm: Point = Field(description="End point, mm.")


class ArcSegment(Strict):
    """A circular arc from start to end, by its centre (and the normal) or a third point."""

    kind: Literal["arc"] = Field(description="Segment kind.")
    start_mm: Point = Field(description="Start point, mm (where the previous segment ends).")
    end_mm: Point = Field(description="End point, mm.")
    center_mm: Point | None = Field(
        default=None, description="Centre, mm (with normal); or give through_mm."
    )
    through_mm: Point | None = Field(
        default=None, description="A point of the arc between start and end, mm."
    )
    normal: Point | None = Field(
        default=None,
        description="With center_mm: the arc turns counter-clockwise about this axis.",
    )


class CircleSegment(Strict):
    """A full turn of a circle, from start back to start."""

    kind: Literal["circle"] = Field(description="Segment kind.")
    start_mm: Point = Field(description="Start (and end) point, mm.")
    center_mm: Point = Field(description="Centre, mm.")
    normal: Point = Field(description="The circle turns counter-clockwise about this axis.")


class PolylineSegment(Strict):
    """Straight lines through points, each inner corner rounded by an arc of a given radius."""

    kind: Literal["polyline"] = Field(description="Segment kind.")
    points_mm: list[Point] = Field(
        min_length=2, description="Vertices, mm; the first is the start."
    )
    blend_radius_mm: float = Field(
        ge=0.0, description="Radius of the arc tangent to both lines at each inner corner, mm."
    )


class SplineSegment(Strict):
    """A cubic B-spline through points (scipy), periodic when the last point is the first."""

    kind: Literal["spline"] = Field(description="Segment kind.")
    points_mm: list[Point] = Field(
        min_length=4, description="Points the spline passes through, in order, mm."
    )


Segment = Annotated[
    LineSegment | ArcSegment | CircleSegment | PolylineSegment | SplineSegment,
    Field(discriminator="kind"),
]


class FeedrateConfig(Strict):
    """Jerk-limited rest-to-rest feedrate along the arc length (ruckig)."""

    v_max_mm_s: float = Field(gt=0.0, description="Largest feedrate, mm/s.")
    a_max_mm_s2: float = Field(gt=0.0, description="Largest tangential acceleration, mm/s^2.")
    j_max_mm_s3: float = Field(gt=0.0, description="Largest tangential jerk, mm/s^3.")


class IKConfig(Strict):
    """Inverse kinematics of the desired path."""

    seed_rad: list[float] = Field(description="Initial guess for the first sample, one per joint.")


class PathConfig(Strict):
    """A path (the paper's circle, or segments) with fixed tool orientation and an S-curve."""

    sample_time_s: float = Field(gt=0.0, description="Learning sample time Ts, s.")
    circle: CircleConfig | None = Field(
        default=None,
        description="The paper's circle (sphere and plane components); or give segments.",
    )
    segments: list[Segment] | None = Field(
        default=None,
        min_length=1,
        description="Segments in order, each starting where the previous one ends (local "
        "normal and binormal components); or give circle.",
    )
    orientation: OrientationConfig = Field(
        default_factory=OrientationConfig, description="Tool orientation."
    )
    feedrate: FeedrateConfig = Field(description="Feedrate profile.")
    ik: IKConfig = Field(description="Inverse kinematics.")

    @model_validator(mode="after")
    def _circle_or_segments(self) -> PathConfig:
        if (self.circle is None) == (self.segments is None):
            raise ValueError(
                "expected either [circle] or [[segments]], found "
                + ("both" if self.circle is not None else "neither")
            )
        return self


# --- experiment ---------------------------------------------------------------------------------
class LearningBase(Strict):
    """Settings shared by every learning design."""

    iterations: int = Field(default=6, ge=0, description="Learning iterations after the baseline.")
    start: Literal["rest", "continuous"] = Field(
        default="rest",
        description="rest: each execution starts at rest on the path start; continuous: where the "
        "previous execution ended (SPEC F3).",
    )


class PaperDesign(LearningBase):
    """The paper's design: H+ with five components, ZOH design model, N_e truncation (F1, F2)."""

    design: Literal["paper"] = Field(description="Design name.")
    n_e: int = Field(default=30, ge=1, description="Gains kept per row, N_e.")


class RobustDesign(LearningBase):
    """R1 + R2: surrogate loop without sampling zero, tangential sixth component, N_e truncation."""

    design: Literal["robust"] = Field(description="Design name.")
    n_e: int = Field(default=30, ge=1, description="Gains kept per row, N_e.")
    model: Literal["zoh", "sampled-data"] = Field(
        default="sampled-data", description="Loop whose sampling zero the surrogate removes."
    )


class UntruncatedDesign(LearningBase):
    """The untruncated law in state-space form, O(n^2) per sample."""

    design: Literal["untruncated"] = Field(description="Design name.")
    model: Literal["zoh", "sampled-data"] = Field(
        default="sampled-data", description="Design model of the closed loop."
    )
    surrogate: bool = Field(default=True, description="Remove the sampling zero (R1).")
    tangential: bool = Field(default=True, description="Add the tangential component (R2).")


Learning = Annotated[PaperDesign | RobustDesign | UntruncatedDesign, Field(discriminator="design")]


class FixedRegulatorRef(Strict):
    """A fixed convergence parameter: Theta = rho I."""

    kind: Literal["fixed"] = Field(description="Regulator kind.")
    rho: float = Field(gt=0.0, lt=1.0, description="Convergence parameter rho.")


class FuzzyRegulatorRef(Strict):
    """A fuzzy regulator described in its own TOML file (configs/fuzzy/)."""

    kind: Literal["fuzzy"] = Field(description="Regulator kind.")
    file: str = Field(description="Regulator TOML, relative to this experiment file.")
    universes: Literal["baseline", "file"] = Field(
        default="file",
        description="file: the universes written in the regulator file; baseline: the largest "
        "|eps_i| of the baseline execution, as the paper chose them.",
    )


RegulatorRef = Annotated[FixedRegulatorRef | FuzzyRegulatorRef, Field(discriminator="kind")]


class SimulationConfig(Strict):
    """Numerical integration of the true robot."""

    substeps: int = Field(
        default=1, ge=1, description="RK4 steps per servo tick (the torque is held over a tick)."
    )


Stage = Literal["noise", "quantization", "filter"]


class NoiseConfig(Strict):
    """Measurement noise w(t) on every joint (SPEC section 5)."""

    frequencies_hz: list[float] = Field(
        default=[55.0, 65.0], description="Frequencies of the sinusoidal components, Hz."
    )
    amplitudes_rad: list[float] = Field(
        default=[1e-6, 1e-6], description="Amplitude of each sinusoid, rad (one per frequency)."
    )
    random_rad: float = Field(
        default=0.8e-6, ge=0.0, description="Scale of the uniform [0, 1) random part, rad."
    )

    @model_validator(mode="after")
    def _one_amplitude_per_frequency(self) -> NoiseConfig:
        if len(self.frequencies_hz) != len(self.amplitudes_rad):
            raise ValueError(
                f"expected one amplitude per frequency: {len(self.frequencies_hz)} frequencies, "
                f"found {len(self.amplitudes_rad)} amplitudes"
            )
        return self


class QuantizationConfig(Strict):
    """Encoder quantization."""

    bits_per_revolution: int = Field(default=17, ge=1, le=40, description="Encoder resolution.")
    gear_ratio: float = Field(
        default=1.0, gt=0.0, description="Motor turns per joint turn (encoder on the motor)."
    )


class FilterConfig(Strict):
    """Causal Butterworth low-pass filter on the encoder signals."""

    cutoff_hz: float = Field(default=50.0, gt=0.0, description="Cutoff frequency, Hz.")
    order: Literal[1, 2] = Field(default=2, description="Filter order, 1 or 2.")


class MeasurementConfig(Strict):
    """What the sensors add between the true joint state and the servo and the learning."""

    learning: list[Stage] = Field(
        default=[],
        description="Stages applied to the learning measurement y, from: noise, quantization, "
        "filter (always in that order).",
    )
    servo: list[Stage] = Field(
        default=[], description="Stages applied to the servo's position feedback."
    )
    velocity: Annotated[Literal["true", "difference"], BeforeValidator(_true_as_text)] = Field(
        default="true",
        description="Servo velocity feedback: the true velocity, or the backward difference of the "
        "servo's position feedback over one tick.",
    )
    noise: NoiseConfig = Field(default_factory=NoiseConfig, description="Noise w(t).")
    quantization: QuantizationConfig = Field(
        default_factory=QuantizationConfig, description="Encoder quantization."
    )
    filter: FilterConfig = Field(default_factory=FilterConfig, description="Low-pass filter.")


class AnalysisConfig(Strict):
    """How executions are judged after the fact (no effect on the run itself)."""

    local_divergence_factor: float = Field(
        default=2.0,
        gt=1.0,
        description="A sample diverges locally when its position contour error exceeds this factor "
        "times its own best in the earlier executions (and the floor).",
    )
    floor_mm: float = Field(
        default=1e-3,
        ge=0.0,
        description="Smallest position contour error that can count as local divergence, mm; "
        "raised to the quantization and noise floor when those are simulated.",
    )


class GuardConfig(Strict):
    """Divergence guard: a run stops with exit code 3 when any bound is crossed.

    A joint outside its position limits always stops the run. What happens when an execution is
    not admissible (torque saturated, a speed above its limit, a command outside the joint
    limits) is ``limits``: ``count`` (default) records it and goes on, as a saturating drive does;
    ``stop`` stops the run after that execution, keeping it and every earlier one.
    """

    limits: Literal["count", "stop"] = Field(
        default="count",
        description="count: record inadmissible executions (saturated torque, speed or command "
        "beyond the limits) and go on; stop: stop the run (exit 3) at the first one.",
    )

    max_position_error_mm: float = Field(
        default=20.0, gt=0.0, description="Largest position contour error allowed, mm."
    )
    max_orientation_error_rad: float = Field(
        default=0.1, gt=0.0, description="Largest orientation contour error allowed, rad."
    )


class ExperimentConfig(Strict):
    """An experiment: robot, path, learning design and regulator."""

    name: str = Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$",
        description="Name of the run (default output runs/<name>.h5): letters, digits, _ . -",
    )
    description: str = Field(default="", description="What the experiment shows.")
    robot: str = Field(description="Robot TOML, relative to this file.")
    path: str = Field(description="Path TOML, relative to this file.")
    seed: int = Field(default=0, ge=0, description="Seed of everything random.")
    expect: Literal["converges", "diverges"] = Field(
        default="converges",
        description="What the experiment is meant to show: 'diverges' for a run that shows a "
        "failure on purpose (the paper design, F1/F2). Its divergence then exits 0 with a note; "
        "an unexpected divergence exits 3.",
    )
    learning: Learning = Field(description="Learning design and iterations.")
    regulator: RegulatorRef = Field(description="How Theta is chosen.")
    simulation: SimulationConfig = Field(
        default_factory=SimulationConfig, description="Integration of the true robot."
    )
    measurement: MeasurementConfig = Field(
        default_factory=MeasurementConfig, description="Sensors: noise, quantization, filter."
    )
    analysis: AnalysisConfig = Field(
        default_factory=AnalysisConfig, description="Local divergence and noise floor."
    )
    guard: GuardConfig = Field(default_factory=GuardConfig, description="Divergence guard.")
