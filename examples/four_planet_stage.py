"""A four-planet stage with the paper's gears, built from parameters rather than a preset.

What it shows: any number of planets at given angles (here 0/90/180/270°, which assemble since
(Z_s + Z_r)/4 = 26 is an integer), the 'geometric' mesh phasing of Parker and Lin (2004) against the
paper's 'in_phase' meshes, and the modal analysis: with four equally spaced identical planets the torsional
model has an (N − 1) = 3-fold planet mode. It also shows how the mesh phasing cancels mesh-frequency
content in the sun torque.
"""
import dataclasses
import math

import exudyn as exu
import numpy as np
from exudyn.itemInterface import LoadCoordinate

from coupling.presets import get_preset
from mbs_models import mesh
from mbs_models.modes import stage_modes
from mbs_models.stage import add_planetary_stage, default_simulation_settings

paper = get_preset("daneshi_far_2012").gearbox
gearbox = dataclasses.replace(paper, planet_angles=tuple(math.radians(a) for a in (0, 90, 180, 270)),
                              accept_assembly_mismatch=False)
gamma_sp, gamma_rp = mesh.mesh_phases("geometric", gearbox.sun.teeth, gearbox.ring.teeth, gearbox.planet_angles)
print("geometric phases [cycles]: sun-planet", np.round(gamma_sp, 3), "ring-planet", np.round(gamma_rp, 3))

modes = stage_modes(gearbox, sun_extra_inertia=0.43)
for f, kind in zip(modes.natural_frequencies_hz, modes.mode_types):
    print(f"  {f:10.1f} Hz  {kind}")

carrier_speed, carrier_torque = 2 * math.pi * 512 / 60, 79.5
for phasing in ("in_phase", "geometric"):
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    stage = add_planetary_stage(mbs, gearbox, sun_extra_inertia=0.43, initial_carrier_speed=carrier_speed,
                                preload_carrier_torque=carrier_torque, phasing=phasing, transmission_error=False,
                                mesh_sensors="none")
    rs, rr = gearbox.sun.base_radius, gearbox.ring.base_radius
    mbs.AddLoad(LoadCoordinate(markerNumber=stage.marker_carrier, load=carrier_torque))
    mbs.AddLoad(LoadCoordinate(markerNumber=stage.marker_sun, load=-carrier_torque * rs / (rs + rr)))
    mbs.Assemble()
    mbs.SolveDynamic(default_simulation_settings(2.5e-5, 0.1))
    meshes = stage.mesh_history(mbs)
    sun_torque = rs * meshes.force_sp.sum(axis=1)  # what the meshes put on the sun
    print(f"{phasing:>9}: sun torque {sun_torque.mean():.2f} N m, peak-to-peak {np.ptp(sun_torque[2000:]):.3f} N m; "
          f"per-planet mean force {np.round(meshes.force_sp[2000:].mean(axis=0), 2)} N")
