"""Plant: the true robot under the digital computed-torque servo, and the measurement stage.

The servo law (``plant._servo``) is written once and shared by every plant and by the timing
harness; a plant integrates the true robot under it (:class:`Plant`, one implementation per
engine: :class:`PinocchioPlant`, :class:`MujocoPlant`). The measurement stage and the
measurement floors live here too.
"""

from ilccf_cli.plant._batch import Lockstep, batchable, run_batch, run_together, same_plant
from ilccf_cli.plant._floors import (
    component_floor,
    measurement_floor_mm,
    quantization_floor_mm,
    universe_floor,
)
from ilccf_cli.plant._measurement import (
    IdealMeasurement,
    LowPass,
    Measurement,
    StagedMeasurement,
    build_measurement,
    butterworth,
    controller_stages,
    encoder_step,
)
from ilccf_cli.plant._mujoco import COULOMB_LAWS, MujocoPlant
from ilccf_cli.plant._pinocchio import PinocchioPlant
from ilccf_cli.plant._protocol import Plant, PlantResponse, check_execution
from ilccf_cli.plant._registry import PLANTS, make_plant
from ilccf_cli.plant._servo import ComputedTorqueServo, ServoLaw

__all__ = [
    "COULOMB_LAWS",
    "Lockstep",
    "batchable",
    "run_batch",
    "run_together",
    "same_plant",
    "MujocoPlant",
    "PLANTS",
    "ComputedTorqueServo",
    "Plant",
    "ServoLaw",
    "check_execution",
    "make_plant",
    "IdealMeasurement",
    "LowPass",
    "Measurement",
    "PinocchioPlant",
    "PlantResponse",
    "StagedMeasurement",
    "build_measurement",
    "butterworth",
    "controller_stages",
    "component_floor",
    "encoder_step",
    "measurement_floor_mm",
    "quantization_floor_mm",
    "universe_floor",
]
