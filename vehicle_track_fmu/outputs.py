"""Output variables: names, units, descriptions (they become FMU variable names and CSV columns).

Signs: the track frame of :mod:`vehicle` (x forward, y right, z down). Wheel–rail forces are those the
wheel exerts on the rail: Q vertical, compressive positive; Y lateral, positive towards the field side
(the flange pushing the rail outwards); H the wheelset's lateral force on the track, positive to the
right. Accelerations are positive downward (z) and to the right (y).
"""
from __future__ import annotations

from dataclasses import dataclass


from .physics.wheel_rail import WHEEL_NAMES


@dataclass(frozen=True)
class OutputVariable:
    name: str
    unit: str
    description: str


_PER_WHEEL = (
    ("Q", "N", "vertical wheel–rail force on the rail, compressive positive"),
    ("Y", "N", "lateral wheel–rail force on the rail, positive towards the field side"),
    ("YQ", "1", "derailment quotient Y/Q (0 while Q ≤ 1 N)"),
    ("dQQ", "1", "wheel unloading ratio (Q0 − Q)/Q0, Q0 = static wheel load"),
    ("s_rail", "m", "contact position on the rail head, from the rail-profile origin, + towards the gauge side"),
    ("e_wheel", "m", "contact position on the wheel, from the tape circle, + towards the flange"),
    ("delta", "rad", "contact angle of the (larger-force) contact"),
    ("jump", "1", "1 while the wheel is separated from the rail (Q = 0), else 0"),
    ("two_point", "1", "1 while two contact zones (or all three: tread, flange root, flange face) carry load"),
    ("N", "N", "normal contact force, sum over contact zones"),
    ("xi", "1", "longitudinal creepage"),
    ("eta", "1", "lateral creepage"),
    ("spin", "1/m", "spin creepage"),
    ("Fx", "N", "longitudinal creep force on the wheel"),
    ("Fy", "N", "lateral creep force on the wheel, in the contact plane, + towards the track centre"),
    ("a_irr", "m/s2", "irregularity acceleration seen by the wheel, d²r/dt² (up +)"),
    ("penetration", "m", "Hertz normal penetration (0 for the constraint model)"),
    ("Q2", "N", "vertical force of the second contact (the loaded zone with the second largest normal force) "
                "while two or more carry load, else 0; Q is the sum over all"),
    ("delta2", "rad", "contact angle of the second contact while two carry load, else 0"),
    ("s_rail2", "m", "rail-head position of the second contact while two carry load, else 0"),
)

_GLOBAL = (
    ("carbody.az", "m/s2", "car body vertical acceleration at its centre of gravity, down +"),
    ("carbody.ay", "m/s2", "car body lateral acceleration at its centre of gravity, right +"),
    ("carbody.vz_sec.b1L", "m/s", "car body vertical velocity at the secondary suspension, bogie 1 left, down +"),
    ("carbody.vz_sec.b1R", "m/s", "car body vertical velocity at the secondary suspension, bogie 1 right, down +"),
    ("carbody.vz_sec.b2L", "m/s", "car body vertical velocity at the secondary suspension, bogie 2 left, down +"),
    ("carbody.vz_sec.b2R", "m/s", "car body vertical velocity at the secondary suspension, bogie 2 right, down +"),
    ("rail.L.az_ws1", "m/s2", "left rail vertical acceleration under wheelset 1, down +"),
    ("rail.L.ay_ws1", "m/s2", "left rail lateral acceleration under wheelset 1, right +"),
    ("rail.L.w_ws1", "m", "left rail vertical displacement under wheelset 1, down +"),
    ("x_vehicle", "m", "position of the leading wheelset along the track"),
    ("carbody.ay_track", "m/s2", "car body lateral acceleration in the track plane including the curve's "
                                 "centripetal part, less the cant's gravity component (non-compensated), right +"),
    ("track.curvature_ws1", "1/m", "track curvature under the leading wheelset (the scenario's layout plus the "
                                   "track.curvature input), right-hand curve +"),
    ("track.cant_ws1", "m", "cant under the leading wheelset (layout plus the track.cant input), + the left rail "
                            "higher (the high rail of a right-hand curve)"),
)


def output_variables() -> list[OutputVariable]:
    out = []
    for w in WHEEL_NAMES:
        for key, unit, desc in _PER_WHEEL:
            out.append(OutputVariable(f"{w}.{key}", unit, f"{w}: {desc}"))
    for j in range(1, 5):
        out.append(OutputVariable(f"ws{j}.H", "N", f"wheelset {j}: lateral axle force on the track, right +"))
    for name, unit, desc in _GLOBAL:
        out.append(OutputVariable(name, unit, desc))
    for b in (1, 2):
        for axis, d in (("az", "vertical, down +"), ("ay", "lateral, right +")):
            out.append(OutputVariable(f"carbody.{axis}_b{b}", "m/s2",
                                      f"car body {d} acceleration above the centre of bogie {b} (on the car body's "
                                      "centre line, at its centre of gravity's height): the measuring point of "
                                      "EN 14363 and EN 12299"))
    for j in range(1, 5):
        out.append(OutputVariable(f"ws{j}.y_rel", "m", f"wheelset {j}: lateral displacement relative to the track "
                                                       "centre line, right +"))
        out.append(OutputVariable(f"ws{j}.aoa", "rad", f"wheelset {j}: yaw angle relative to the track (angle of "
                                                       "attack), nose to the right +"))
    return out


OUTPUTS = output_variables()
OUTPUT_NAMES = [o.name for o in OUTPUTS]
PER_WHEEL_KEYS = [k for k, _, _ in _PER_WHEEL]
