"""Pydantic models of the robot, path and experiment TOML files.

Every model forbids unknown keys and describes every field; `ilccf schema` prints the JSON Schema.
Units are in the field names where they are not SI (``radius_mm``).

Bounds: every number is finite (inf and NaN are refused by every model) and has a range that a
real experiment on this kind of arm could need and a runaway could not (a radius up to 2 m, a
sample time from 10 µs to 0.1 s, up to 1000 learning iterations, …). The bounds are in the
fields below and in the README's config reference.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from ilccf_cli.config._schema import NO_NEWLINE, NONZERO, equal_lengths

#: Largest number of samples T of one execution (100 s at 1 ms); checked before allocating.
MAX_SAMPLES = 100_000
#: Largest number of learning iterations.
MAX_ITERATIONS = 1000


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors, values are frozen, numbers finite."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _true_as_text(value: object) -> object:
    """TOML ``true`` for a choice whose option is named "true" (``velocity = true``)."""
    return "true" if value is True else value


def _no_bool(value: object) -> object:
    """Refuse TOML ``true``/``false`` for the filter order (``order = true`` is not 1)."""
    if isinstance(value, bool):
        raise ValueError("expected 1 or 2")  # the error names what was found
    return value


Kp = Annotated[float, Field(strict=True, ge=1e-3, le=1e8)]
Kd = Annotated[float, Field(strict=True, ge=1e-6, le=1e5)]
Coordinate = Annotated[float, Field(strict=True, ge=-1e4, le=1e4)]
Direction = Annotated[float, Field(strict=True, ge=-1e6, le=1e6)]
Angle = Annotated[float, Field(strict=True, ge=-100.0, le=100.0)]


# --- robot --------------------------------------------------------------------------------------
class Gains(Strict):
    """PD gains of the computed-torque loop, u = -Kp q - Kd qdot + Kp r (SPEC eq. 3)."""

    kp: list[Kp] = Field(description="Diagonal of Kp, one per joint, 1/s^2, in [1e-3, 1e8].")
    kd: list[Kd] = Field(description="Diagonal of Kd, one per joint, 1/s, in [1e-6, 1e5].")


class Servo(Strict):
    """The digital servo that computes the torque and holds it to its next tick."""

    rate_hz: float | None = Field(
        strict=True,
        default=None,
        gt=0.0,
        le=1e6,
        description="Servo rate in Hz, a whole multiple of the learning rate, at most 1 MHz; "
        "default: the learning rate (as on the paper's dSPACE).",
    )


class Uncertainty(Strict):
    """How the nominal model used by the computed torque differs from the true robot."""

    rule: Literal["none", "uniform", "per-link"] = Field(
        default="none",
        description="none: nominal = true; uniform: every link's mass, first moment and inertia "
        "scaled by 1 + delta; per-link: each link scaled by 1 + d_i, d_i uniform in "
        "[-delta, delta].",
    )
    delta: float = Field(
        strict=True, default=0.05, ge=0.0, lt=1.0, description="Relative size, 0.05 = 5 %."
    )
    seed: int = Field(
        strict=True, default=0, ge=0, le=2**63 - 1, description="Seed of the per-link draw."
    )


# In the schema a limit may be null: JSON has no inf, and editors (taplo) read TOML's inf as null.
LimitNumber = Annotated[float, Field(strict=True), WithJsonSchema({"type": ["number", "null"]})]
LimitValue = LimitNumber | list[LimitNumber] | None
# Positive or inf: checked by LimitsConfig._positive_limit (its message), stated for the schema.
PositiveLimit = Annotated[
    float,
    Field(strict=True),
    WithJsonSchema({"type": ["number", "null"], "exclusiveMinimum": 0}),
]
PositiveLimitValue = PositiveLimit | list[PositiveLimit] | None


class LimitsConfig(Strict):
    """Joint limits that replace the URDF's: a number for every joint, or a list, one per joint.

    ``inf`` removes a limit (TOML writes it ``inf``; the one table where inf is allowed); a key
    left out keeps the URDF's value.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=True)

    lower_rad: LimitValue = Field(default=None, description="Lower joint position limits, rad.")
    upper_rad: LimitValue = Field(default=None, description="Upper joint position limits, rad.")
    velocity_rad_s: PositiveLimitValue = Field(
        default=None, description="Largest joint speed abs(qdot), rad/s (positive or inf)."
    )
    effort_nm: PositiveLimitValue = Field(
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
    locked_joints: dict[str, Annotated[float, Field(strict=True)]] = Field(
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

    radius_mm: float = Field(
        strict=True, ge=0.1, le=2000.0, description="Radius R, mm, in [0.1, 2000]."
    )
    center_mm: tuple[Coordinate, Coordinate, Coordinate] = Field(
        description="Centre c, mm, each coordinate in [-1e4, 1e4]."
    )
    normal: tuple[Direction, Direction, Direction] = Field(
        description="Plane normal n (normalised on load).", json_schema_extra=NONZERO
    )

    @field_validator("normal")
    @classmethod
    def _nonzero(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if sum(x * x for x in v) < 1e-24:
            raise ValueError(f"the normal must be a non-zero vector, found {list(v)}")
        return v


StrictFloat = Annotated[float, Field(strict=True)]
Point = tuple[StrictFloat, StrictFloat, StrictFloat]


class OrientationKey(Strict):
    """A key tool axis at a fraction of the path's arc length."""

    at: float = Field(
        strict=True, ge=0.0, le=1.0, description="Fraction of the arc length, 0 to 1."
    )
    tool_axis: Point = Field(description="Tool axis there (normalised).")


class OrientationConfig(Strict):
    """Tool orientation along the path: a fixed tool axis, or key axes interpolated (slerp)."""

    model_config = ConfigDict(json_schema_extra={"not": {"required": ["tool_axis", "keys"]}})

    tool_axis: tuple[Direction, Direction, Direction] = Field(
        default=(0.0, 0.0, -1.0),
        description="Desired tool axis O_d (normalised on load).",
        json_schema_extra=NONZERO,
    )
    q6_rad: Angle = Field(
        default=0.0,
        description="Desired angle of the held joint (the paper's q6_d) when one joint is held, "
        "rad.",
    )
    held_rad: list[Angle] | None = Field(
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
        strict=True,
        ge=0.0,
        description="Radius of the arc tangent to both lines at each inner corner, mm.",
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

    v_max_mm_s: float = Field(
        strict=True, ge=0.01, le=1e4, description="Largest feedrate, mm/s, in [0.01, 1e4]."
    )
    a_max_mm_s2: float = Field(
        strict=True,
        ge=0.01,
        le=1e6,
        description="Largest tangential acceleration, mm/s^2, in [0.01, 1e6].",
    )
    j_max_mm_s3: float = Field(
        strict=True, ge=0.01, le=1e8, description="Largest tangential jerk, mm/s^3, in [0.01, 1e8]."
    )


class IKConfig(Strict):
    """Inverse kinematics of the desired path."""

    seed_rad: list[Angle] = Field(
        description="Initial guess for the first sample, one per joint, rad, in [-100, 100]."
    )


class PathConfig(Strict):
    """A path (the paper's circle, or segments) with fixed tool orientation and an S-curve."""

    model_config = ConfigDict(
        json_schema_extra={"oneOf": [{"required": ["circle"]}, {"required": ["segments"]}]}
    )

    sample_time_s: float = Field(
        strict=True,
        ge=1e-5,
        le=0.1,
        description="Learning sample time Ts, s, in [1e-5, 0.1]; the path may have at most "
        f"{MAX_SAMPLES} samples.",
    )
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

    iterations: int = Field(
        strict=True,
        default=6,
        ge=0,
        le=MAX_ITERATIONS,
        description=f"Learning iterations after the baseline, at most {MAX_ITERATIONS}.",
    )
    start: Literal["rest", "continuous"] = Field(
        default="rest",
        description="rest: each execution starts at rest on the path start; continuous: where the "
        "previous execution ended (SPEC F3).",
    )


class PaperDesign(LearningBase):
    """The paper's design: H+ with five components, ZOH design model, N_e truncation (F1, F2)."""

    design: Literal["paper"] = Field(description="Design name.")
    n_e: int = Field(
        strict=True,
        default=30,
        ge=1,
        le=MAX_SAMPLES,
        description="Gains kept per row, N_e (at most T).",
    )


class RobustDesign(LearningBase):
    """R1 + R2: surrogate loop without sampling zero, tangential sixth component, N_e truncation."""

    design: Literal["robust"] = Field(description="Design name.")
    n_e: int = Field(
        strict=True,
        default=30,
        ge=1,
        le=MAX_SAMPLES,
        description="Gains kept per row, N_e (at most T).",
    )
    model: Literal["zoh", "sampled-data"] = Field(
        default="sampled-data", description="Loop whose sampling zero the surrogate removes."
    )


class UntruncatedDesign(LearningBase):
    """The untruncated law in state-space form, O(n^2) per sample."""

    design: Literal["untruncated"] = Field(description="Design name.")
    model: Literal["zoh", "sampled-data"] = Field(
        default="sampled-data", description="Design model of the closed loop."
    )
    surrogate: bool = Field(strict=True, default=True, description="Remove the sampling zero (R1).")
    tangential: bool = Field(
        strict=True, default=True, description="Add the tangential component (R2)."
    )


class FilteredDesign(LearningBase):
    """R1 + R2 fed through the adjoint of the measurement filter, Θ smoothed, start not learnt.

    The learner sees ``ε̃ = F* W ε`` (the measured error run backwards through the truncated
    impulse response of the configured low-pass ``F``), so that it learns through ``|F|²``, which
    has no phase; Θ is smoothed along k by a zero-phase Hann window; the first samples, which no
    command reaches, are not learnt from; an optional dead zone at the measurement floor of each
    component. Row k is final ``max(filter_taps − 1, theta_half_width)`` samples after sample
    k + 1 (README, "The filtered design").
    """

    design: Literal["filtered"] = Field(description="Design name.")
    n_e: int = Field(strict=True, default=30, ge=1, description="Gains kept per row, N_e.")
    model: Literal["zoh", "sampled-data"] = Field(
        default="sampled-data", description="Loop whose sampling zero the surrogate removes."
    )
    filter_taps: int = Field(
        strict=True,
        default=50,
        ge=1,
        le=1000,
        description="Taps d of the time-reversed copy of the learning measurement's low-pass "
        "filter (its impulse response is below 1e-5 of its peak after ~50 samples at 50 Hz, "
        "1 kHz); the update of row k is final d - 1 samples later. Ignored (one tap, 1) when the "
        "learning measurement has no filter.",
    )
    theta_half_width: int = Field(
        strict=True,
        default=25,
        ge=0,
        description="Half-width h (samples) of the zero-phase Hann window that smooths Theta "
        "along k (gain 0.5 at about fs / (2h + 2): 19 Hz for h = 25 at 1 kHz); at most "
        "filter_taps - 1 unless the filter is off; 0 leaves Theta alone.",
    )
    start_samples: int | None = Field(
        strict=True,
        default=None,
        ge=0,
        description="Samples at the start where an error within half an encoder count (through "
        "|J|) is read as the quantization offset of a robot at rest, not as error (a dead zone "
        "of that width; SPEC F6). Default: until the desired path has moved every moving joint "
        "by one encoder count. No effect without quantization in the learning measurement.",
    )
    dead_zone: float = Field(
        strict=True,
        default=1.0,
        ge=0.0,
        description="Dead zone on the local RMS amplitude of each contour component of the "
        "filtered error, as a multiple of that component's measurement floor (RMS of eps_i of "
        "the measured desired path): errors the measurement cannot tell from its own floor are "
        "not learnt; 0: off.",
    )

    dead_zone_half_width: int = Field(
        strict=True,
        default=25,
        ge=0,
        le=500,
        description="Half-width hz (samples) of the zero-phase Hann window over which the local "
        "RMS amplitude of each component is taken for the dead zone; adds hz samples to the lag.",
    )

    @model_validator(mode="after")
    def _window_within_lag(self) -> FilteredDesign:
        if self.filter_taps > 1 and self.theta_half_width > self.filter_taps - 1:
            raise ValueError(
                f"theta_half_width must be at most filter_taps - 1 = {self.filter_taps - 1} "
                f"(the lag of the update), found {self.theta_half_width}"
            )
        return self


class JointILCDesign(LearningBase):
    """Joint-space ILC with a zero-phase Q-filter, between executions (issue 17, README).

    Per joint ``δr_{j+1} = Q (δr_j + L e_j)`` on the joint error ``e = q_d − y`` and the learnt
    correction ``δr = r − q_d``; ``L = γ q^δ P̂⁻¹`` (R1 surrogate inverse) or ``γ q^δ``; ``Q`` a
    forward–backward Butterworth. No contour error and no Θ: the regulator is not used.
    """

    design: Literal["joint-ilc"] = Field(description="Design name.")
    law: Literal["inverse", "lead"] = Field(
        default="inverse",
        description="L = gamma q^lead P^-1 with P^ the R1 surrogate of the joint loop "
        "('inverse'), or L = gamma q^lead ('lead', needs lead >= 1).",
    )
    gamma: float = Field(
        strict=True, default=0.5, gt=0.0, le=2.0, description="Learning gain gamma."
    )
    lead: int = Field(
        strict=True,
        default=0,
        ge=0,
        le=100,
        description="Phase lead delta of L, samples (e.g. the group delay of the learning "
        "measurement's low-pass filter).",
    )
    q_cutoff_hz: Annotated[float, Field(strict=True, gt=0.0, le=1e6)] | None = Field(
        default=20.0,
        description="Cutoff of the forward pass of the zero-phase Q (Hz, below Nyquist); the "
        "forward-backward filter has |Q| = 0.5 there; None: Q = 1.",
    )
    q_order: int = Field(
        strict=True, default=2, ge=1, le=2, description="Order of Q's forward pass (1 or 2)."
    )
    model: Literal["zoh", "sampled-data"] = Field(
        default="sampled-data", description="Loop whose R1 surrogate gives P^."
    )

    @model_validator(mode="after")
    def _lead_for_lead_law(self) -> JointILCDesign:
        if self.law == "lead" and self.lead < 1:
            raise ValueError(
                f"law = 'lead' needs lead >= 1 (relative degree one), found lead = {self.lead}"
            )
        return self


class NormOptimalDesign(LearningBase):
    """Norm-optimal ILC between executions (Amann, Owens & Rogers 1996; issue 17, README).

    ``r_{j+1} = r_j + (Gᵀ W_e G + W_Δ)⁻¹ Gᵀ W_e e_j``, ``G`` the lifted design model from r to
    the chosen error, solved by a Riccati recursion in O(T n³). No Θ: the regulator is not used.
    """

    design: Literal["norm-optimal"] = Field(description="Design name.")
    output: Literal["contour", "joint"] = Field(
        default="contour",
        description="The error minimised: 'contour' (the six components eps_1..eps_5, eps_t "
        "through J(k) at the measured path, e = -eps) or 'joint' (e = q_d - y).",
    )
    w_e: list[Annotated[float, Field(strict=True, gt=0.0, le=1e300)]] | None = Field(
        default=None,
        min_length=6,
        max_length=6,
        description="Error weight per component (6 values, all > 0); default: joint 1 per rad, "
        "contour components scaled to rad equivalents (1/(2R)^2 on eps_1 in m^2, 1/L^2 on the "
        "m-valued eps_2 and eps_t with L = 1 m, 1 on the rest).",
    )
    w_delta: float = Field(
        strict=True,
        default=1e-2,
        ge=0.0,
        le=1e300,
        description="W_delta = w_delta I, rad^-2 relative to w_e: the price of a change of command "
        "(0: the exact inverse of the model, in one step).",
    )
    model: Literal["zoh", "sampled-data"] = Field(
        default="sampled-data", description="Design model of the closed loop (no surrogate)."
    )
    include_filter: bool = Field(
        strict=True,
        default=True,
        description="Put the learning measurement's low-pass filter in G (the model of what the "
        "learning sees); no effect without a filter.",
    )

    @model_validator(mode="after")
    def _weights(self) -> NormOptimalDesign:
        if self.w_e is not None and (
            len(self.w_e) != 6 or not all(math.isfinite(w) and w > 0 for w in self.w_e)
        ):
            raise ValueError(f"w_e must be 6 finite values > 0, found {self.w_e}")
        return self


Learning = Annotated[
    PaperDesign
    | RobustDesign
    | UntruncatedDesign
    | FilteredDesign
    | JointILCDesign
    | NormOptimalDesign,
    Field(discriminator="design"),
]


class FixedRegulatorRef(Strict):
    """A fixed convergence parameter: Theta = rho I."""

    kind: Literal["fixed"] = Field(description="Regulator kind.")
    rho: float = Field(strict=True, gt=0.0, lt=1.0, description="Convergence parameter rho.")


class FuzzyRegulatorRef(Strict):
    """A fuzzy regulator described in its own TOML file (configs/fuzzy/)."""

    kind: Literal["fuzzy"] = Field(description="Regulator kind.")
    file: str = Field(description="Regulator TOML, relative to this experiment file.")
    universes: Literal["baseline", "file", "floor"] = Field(
        default="file",
        description="file: the universes written in the regulator file; baseline: the largest "
        "|eps_i| of the baseline execution, as the paper chose them; floor: floor_factor times "
        "the measurement floor of each component (RMS of eps_i of the measured desired path).",
    )
    floor_factor: float = Field(
        strict=True,
        default=10.0,
        gt=0.0,
        description="For universes = floor: universe of each component as a multiple of its "
        "measurement floor.",
    )


RegulatorRef = Annotated[FixedRegulatorRef | FuzzyRegulatorRef, Field(discriminator="kind")]


class SimulationConfig(Strict):
    """Numerical integration of the true robot."""

    substeps: int = Field(
        strict=True,
        default=1,
        ge=1,
        le=100,
        description="RK4 steps per servo tick (the torque is held over a tick), at most 100.",
    )


Stage = Literal["noise", "quantization", "filter"]


class NoiseConfig(Strict):
    """Measurement noise w(t) on every joint (SPEC section 5)."""

    model_config = ConfigDict(json_schema_extra=equal_lengths("frequencies_hz", "amplitudes_rad"))

    frequencies_hz: list[Annotated[float, Field(strict=True, gt=0.0, le=1e6)]] = Field(
        default=[55.0, 65.0],
        max_length=100,
        description="Frequencies of the sinusoidal components, Hz, in (0, 1e6].",
    )
    amplitudes_rad: list[Annotated[float, Field(strict=True, ge=0.0, le=0.1)]] = Field(
        default=[1e-6, 1e-6],
        max_length=100,
        description="Amplitude of each sinusoid, rad (one per frequency), in [0, 0.1].",
    )
    random_rad: float = Field(
        strict=True,
        default=0.8e-6,
        ge=0.0,
        le=0.1,
        description="Scale of the uniform [0, 1) random part, rad, in [0, 0.1].",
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

    bits_per_revolution: int = Field(
        strict=True, default=17, ge=1, le=40, description="Encoder resolution."
    )
    gear_ratio: float = Field(
        strict=True,
        default=1.0,
        gt=0.0,
        le=1e4,
        description="Motor turns per joint turn (encoder on the motor), in (0, 1e4].",
    )


class FilterConfig(Strict):
    """Causal Butterworth low-pass filter on the encoder signals."""

    cutoff_hz: float = Field(
        strict=True,
        default=50.0,
        gt=0.0,
        le=1e6,
        description="Cutoff frequency, Hz (below Nyquist).",
    )
    order: Annotated[Literal[1, 2], BeforeValidator(_no_bool)] = Field(
        default=2, description="Filter order, 1 or 2."
    )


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
    velocity: Annotated[
        Literal["true", "difference"],
        BeforeValidator(_true_as_text),
        WithJsonSchema({"enum": ["true", "difference", True]}),
    ] = Field(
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
        strict=True,
        default=2.0,
        gt=1.0,
        le=1e6,
        description="A sample diverges locally when its position contour error exceeds this factor "
        "times its own best in the earlier executions (and the floor).",
    )
    floor_mm: float = Field(
        strict=True,
        default=1e-3,
        ge=0.0,
        le=1e3,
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
        strict=True,
        default=20.0,
        gt=0.0,
        le=1e4,
        description="Largest position contour error allowed, mm, at most 1e4.",
    )
    max_orientation_error_rad: float = Field(
        strict=True,
        default=0.1,
        gt=0.0,
        le=10.0,
        description="Largest orientation contour error allowed, rad, at most 10.",
    )


class ExperimentConfig(Strict):
    """An experiment: robot, path, learning design and regulator."""

    name: str = Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$",
        description="Name of the run (default output runs/<name>.h5): letters, digits, _ . -",
        json_schema_extra=NO_NEWLINE,
    )
    description: str = Field(default="", description="What the experiment shows.")
    robot: str = Field(description="Robot TOML, relative to this file.")
    path: str = Field(description="Path TOML, relative to this file.")
    seed: int = Field(
        strict=True, default=0, ge=0, le=2**63 - 1, description="Seed of everything random."
    )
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
