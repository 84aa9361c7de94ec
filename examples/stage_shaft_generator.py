"""The paper's stage with an elastic shaft between the sun and the generator rotor.

What it shows: the gearbox items are ordinary Exudyn items, so a user adds a generator rotor of their own
(a Node1D + ObjectRotationalMass1D) and joins it to the sun with mbs_models.shaft.add_shaft, instead of
lumping the rotor into the sun as the paper does. The shaft adds a low torsional mode (generator against
the gearbox) that the mesh excitation can reach; the example prints the modes and the shaft's twist at load.
"""
import math

import exudyn as exu
import numpy as np
from exudyn.itemInterface import LoadCoordinate, MarkerNodeCoordinate, Node1D, ObjectRotationalMass1D
from scipy.linalg import eigh

from coupling.presets import get_preset
from mbs_models import kinematics
from mbs_models.modes import system_matrices
from mbs_models.parameters import Shaft
from mbs_models.shaft import add_shaft
from mbs_models.stage import add_planetary_stage, default_simulation_settings

gearbox = get_preset("daneshi_far_2012").gearbox
shaft = Shaft(torsional_stiffness=5e4, torsional_damping=2.0, inertia=0.01)
carrier_speed, carrier_torque = 2 * math.pi * 512 / 60, 79.5
sun_speed = kinematics.sun_speed_from_carrier(gearbox, carrier_speed)
generator_torque_rated = carrier_torque * gearbox.sun.base_radius / (gearbox.sun.base_radius + gearbox.ring.base_radius)

sc = exu.SystemContainer()
mbs = sc.AddSystem()
stage = add_planetary_stage(mbs, gearbox, initial_carrier_speed=carrier_speed, preload_carrier_torque=carrier_torque,
                            mesh_sensors="none")  # no generator inertia lumped into the sun
rotor = mbs.AddNode(Node1D(initialCoordinates=[0.0], initialVelocities=[sun_speed]))
mbs.AddObject(ObjectRotationalMass1D(inertia=0.43, nodeNumber=rotor))
rotor_marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=rotor, coordinate=0))
shaft_items = add_shaft(mbs, stage.marker_sun, rotor_marker, shaft)
mbs.AddLoad(LoadCoordinate(markerNumber=stage.marker_carrier, load=carrier_torque))
mbs.AddLoad(LoadCoordinate(markerNumber=rotor_marker, load=-generator_torque_rated))
mbs.Assemble()

mass, stiffness, _ = system_matrices(mbs)  # linearised about the initial state (mesh law as built)
freqs = np.sqrt(np.abs(eigh(stiffness, mass, eigvals_only=True))) / (2 * math.pi)
print("natural frequencies [Hz]:", np.round(freqs, 1))

mbs.SolveDynamic(default_simulation_settings(2.5e-5, 0.2))
twist = mbs.GetSensorStoredData(shaft_items.sensor_twist)[:, 1]
print(f"shaft twist at the end {1e3 * twist[-1]:.3f} mrad; static T/k = "
      f"{1e3 * generator_torque_rated / shaft.torsional_stiffness:.3f} mrad (the sign follows the markers' order)")
