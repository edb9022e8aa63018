"""motor_node's plant parameters (`plant.*`): the simulated wrist as it is (model/plant.py).

Declared once here, as WRENCH_SPECS are in wrench_input.py; `model.plant.PlantSpec.from_values`
reads them. At their defaults the plant is the model with exact sensors.
"""

from .parameters import Spec

PLANT_SPECS = (
    Spec('plant.mass_scale', [1.0, 1.0, 1.0, 1.0], 'Plant: factor of each body\'s mass, its '
         'centre of mass kept (proximal_1, proximal_2, terminal, distal) [-]', 0.1, 10.0, 4),
    Spec('plant.inertia_scale', [1.0, 1.0, 1.0, 1.0], 'Plant: factor of each body\'s inertia '
         'about its centre of mass (proximal_1, proximal_2, terminal, distal) [-]',
         0.1, 10.0, 4),
    Spec('plant.actuator_inertia_scale', 1.0,
         'Plant: factor of actuators.inertia_at_joint [-]', 0.1, 10.0),
    Spec('plant.payload.mass', 0.0, 'Plant: tool payload, a point mass on the tool axis [kg] '
         '(a change at runtime is a payload step)', 0.0, 20.0),
    Spec('plant.payload.distance', 0.0,
         'Plant: distance of the payload from O along the tool axis [m]', 0.0, 1.0),
    Spec('plant.own_friction', False, 'Plant: the gear friction is plant.friction.* '
         '(false: the friction.* the compensation uses)'),
    Spec('plant.friction.viscous', 0.05,
         'Plant: gear viscous friction with plant.own_friction [N m s/rad]', 0.0, 100.0),
    Spec('plant.friction.coulomb', 0.3,
         'Plant: gear Coulomb friction with plant.own_friction [N m]', 0.0, 100.0),
    Spec('plant.encoder_counts', 0, 'Plant: encoder counts per motor revolution, read '
         'through actuators.gear_ratio (0: exact positions)', 0, 1 << 30),
    Spec('plant.velocity_estimate', False, 'Plant: report the rate as a drive estimates it '
         '(backward difference of the encoder positions, low-passed; false: exact)'),
    Spec('plant.velocity_filter', 0.0005,
         'Plant: time constant of the rate estimate\'s low-pass [s]', 0.0, 0.1),
    Spec('plant.effort_noise', 0.0, 'Plant: standard deviation of Gaussian noise on the '
         'reported effort [N m] (0: none)', 0.0, 10.0),
    Spec('plant.noise_seed', 0, 'Plant: seed of the effort noise', 0, (1 << 31) - 1),
)
PLANT_PARAMETERS = frozenset(spec.name for spec in PLANT_SPECS)
