"""The vehicles: the paper's NSV attitude plant and the winged cone, with what they share.

The paper's NSV attitude plant, eqs. (1)-(2) (:mod:`~nsvctl.vehicles.nsv`), the winged-cone
vehicle over its envelope flown by its surfaces (:mod:`~nsvctl.vehicles.winged_cone`), its
Mach >= 4 aerodynamic coefficient fits (:mod:`~nsvctl.vehicles.winged_cone_aero`), its
effectors (control allocation, surface servos, the moment produced:
:mod:`~nsvctl.vehicles.effectors`), the §4 cascade around a vehicle's plant
(:mod:`~nsvctl.vehicles.cascade`), the protocol every vehicle follows and their registry
(:mod:`~nsvctl.vehicles.protocol`) and the standard atmosphere
(:mod:`~nsvctl.vehicles.atmosphere`).
"""
