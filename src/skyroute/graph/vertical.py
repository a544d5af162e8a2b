"""The cost of vertical flight, in metre-equivalents of the route objective (issue 24).

The objective ``J = integral of (1 + w r) ds`` counts a metre of level cruise as 1. A metre
climbed or descended costs ``climb_cost`` or ``descent_cost`` such metres: the ratio of the
energy per vertical metre to the energy per metre of level cruise, from a multirotor energy
model (:class:`EnergyModel`). The risk along a vertical leg is added as ``w r`` per metre, as
for level flight.

The model (momentum theory, Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed.,
Cambridge University Press 2006, ch. 2 and 5; the form used for small multirotors by Liu, Sengupta
and Kurzhanskiy, "A power consumption model for multi-rotor small unmanned aircraft systems",
ICUAS 2017), thrust ``T = m g``, rotor disc area ``A``, air density ``rho``, overall efficiency
``eta`` (figure of merit x motor and propeller):

- induced velocity in hover ``v_h = sqrt(T / (2 rho A))``;
- axial climb at ``v_c``: ``P_c = T (v_c / 2 + sqrt((v_c / 2)^2 + v_h^2)) / eta``;
- slow axial descent at ``v_d`` (below ``2 v_h``, where momentum theory has no valid solution,
  the vortex-ring regime): taken as hover power ``P_d = T v_h / eta``, the safe side;
- level cruise at ``V``: ``P_f = (T v_i + 0.5 rho CdA V^3) / eta`` with ``v_i`` solving
  ``v_i = v_h^2 / sqrt(V^2 + v_i^2)`` (Glauert).

Energy per metre: ``P_c / v_c`` up, ``P_d / v_d`` down, ``P_f / V`` level. The defaults (a
2 kg quadrotor with 24 cm rotors, 10 m/s cruise, 5 m/s climb, 3 m/s descent: the usual limits
of consumer quadrotors) give ``climb_cost`` about 3.4 and ``descent_cost`` about 3.9: climbing
30 m and coming back down costs as much energy as some 220 m of level flight, which is why a
route climbs over a block only when the way around is long or risky. The climb's floor is the
potential energy, ``m g / eta`` per metre (1.8 level metres with these values), whatever the
speed.
"""

from __future__ import annotations

import dataclasses
import math

from skyroute._errors import InvalidInputError
from skyroute.common.validate import is_finite_number

__all__ = ["DEFAULT_VERTICAL_COST", "EnergyModel", "VerticalCost"]

_G = 9.80665  # standard gravity [m/s^2]


@dataclasses.dataclass(frozen=True)
class EnergyModel:
    """A multirotor's energy per metre, level and vertical (module notes). Every field > 0.

    Attributes
    ----------
    mass_kg
        Take-off mass [kg].
    rotor_radius_m, rotors
        Radius of one rotor [m] and their number (disc area ``rotors * pi * r^2``).
    air_density
        [kg/m^3] (ISA sea level 1.225).
    efficiency
        Overall efficiency ``eta`` in (0, 1].
    drag_area_m2
        Equivalent flat-plate drag area ``CdA`` [m^2] in forward flight.
    cruise_mps, climb_mps, descent_mps
        Level cruise, climb and descent speeds [m/s].
    """

    mass_kg: float = 2.0
    rotor_radius_m: float = 0.12
    rotors: int = 4
    air_density: float = 1.225
    efficiency: float = 0.7
    drag_area_m2: float = 0.05
    cruise_mps: float = 10.0
    climb_mps: float = 5.0
    descent_mps: float = 3.0

    def __post_init__(self) -> None:
        problems = [
            f"{f.name} must be a finite number > 0, got {getattr(self, f.name)!r}"
            for f in dataclasses.fields(self)
            if not (is_finite_number(getattr(self, f.name)) and getattr(self, f.name) > 0)
        ]
        if self.efficiency > 1:
            problems.append(f"efficiency must be at most 1, got {self.efficiency!r}")
        if problems:
            raise InvalidInputError("invalid EnergyModel", problems=problems)

    def _thrust_and_vh(self) -> tuple[float, float]:
        t = self.mass_kg * _G
        area = self.rotors * math.pi * self.rotor_radius_m**2
        return t, math.sqrt(t / (2.0 * self.air_density * area))

    def cruise_j_per_m(self) -> float:
        """Energy per metre of level cruise [J/m]."""
        t, vh = self._thrust_and_vh()
        v = self.cruise_mps
        vi = vh
        for _ in range(60):  # fixed point of Glauert's v_i = v_h^2 / sqrt(V^2 + v_i^2): converges fast
            vi = vh * vh / math.sqrt(v * v + vi * vi)
        p = (t * vi + 0.5 * self.air_density * self.drag_area_m2 * v**3) / self.efficiency
        return p / v

    def climb_j_per_m(self) -> float:
        """Energy per metre climbed [J/m]."""
        t, vh = self._thrust_and_vh()
        vc = self.climb_mps
        return t * (0.5 * vc + math.sqrt(0.25 * vc * vc + vh * vh)) / self.efficiency / vc

    def descent_j_per_m(self) -> float:
        """Energy per metre descended [J/m] (hover power over the descent speed)."""
        t, vh = self._thrust_and_vh()
        return t * vh / self.efficiency / self.descent_mps


@dataclasses.dataclass(frozen=True)
class VerticalCost:
    """Cost per metre of vertical flight, in metres of level cruise (module notes).

    Attributes
    ----------
    climb_cost, descent_cost
        Metre-equivalents of the objective per metre up / down; finite and >= 0.

    Examples
    --------
    >>> vc = VerticalCost.from_energy_model()
    >>> round(vc.climb_cost, 2), round(vc.descent_cost, 2)
    (3.4, 3.92)
    >>> VerticalCost(climb_cost=-1.0, descent_cost=1.0)
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: climb_cost must be a finite number >= 0, got -1.0
    """

    climb_cost: float
    descent_cost: float

    def __post_init__(self) -> None:
        for name in ("climb_cost", "descent_cost"):
            v = getattr(self, name)
            if not (is_finite_number(v) and v >= 0):
                raise InvalidInputError(f"{name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, float(v))

    @classmethod
    def from_energy_model(cls, model: EnergyModel | None = None) -> VerticalCost:
        """The costs of :class:`EnergyModel` ``model`` (default: the documented 2 kg quadrotor)."""
        m = model or EnergyModel()
        level = m.cruise_j_per_m()
        return cls(climb_cost=m.climb_j_per_m() / level, descent_cost=m.descent_j_per_m() / level)

    def of(self, dz_m: float) -> float:
        """Cost of a vertical leg of ``dz_m`` [m] (> 0 up, < 0 down), risk excluded."""
        return self.climb_cost * dz_m if dz_m > 0 else -self.descent_cost * dz_m


DEFAULT_VERTICAL_COST = VerticalCost.from_energy_model()
"""Costs of the default :class:`EnergyModel` (a 2 kg quadrotor; see the module notes)."""
