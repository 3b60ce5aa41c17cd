"""Vehicle parameters and limits of the point-mass fixed-wing model (paper Eq. (1), (2), (6)).

All values SI and radians. Defaults are the paper's Table 2 (ERRATA item 9: its
"T_max (N) 10" is the thrust limit ``thrust_max_n``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from .errors import InvalidInputError


@dataclass(frozen=True)
class Vehicle:
    """Aerodynamic model and flight-envelope limits of one UAV.

    Attributes (units in the names)
    ----------
    mass_kg : M, kg.
    wing_area_m2 : S, effective area, m^2.
    air_density : rho, kg/m^3.
    gravity_mps2 : g, m/s^2.
    cd0 : zero-lift drag coefficient C_D0 (-).
    k_induced : induced-drag factor K in C_D = C_D0 + K C_L^2 (-).
    cl_alpha : lift slope C_L_alpha, 1/rad (C_L = C_L_alpha * alpha).
    v_min_mps, v_max_mps : speed limits, m/s.
    a_max_mps2 : limit of |p_ddot|, the magnitude of the inertial acceleration, m/s^2.
    gamma_min_rad, gamma_max_rad : flight-path angle limits, rad (positive climbing).
    alpha_max_rad : |alpha| limit, rad.
    phi_max_rad : |roll| limit, rad, in (0, pi/2).
    thrust_min_n, thrust_max_n : thrust limits, N.
    """

    mass_kg: float = 2.6
    wing_area_m2: float = 0.2589
    air_density: float = 1.225
    gravity_mps2: float = 9.81
    cd0: float = 0.01631
    k_induced: float = 0.04525
    cl_alpha: float = 4.2
    v_min_mps: float = 18.0
    v_max_mps: float = 32.0
    a_max_mps2: float = 10.0
    gamma_min_rad: float = math.radians(-20.0)
    gamma_max_rad: float = math.radians(30.0)
    alpha_max_rad: float = math.radians(10.0)
    phi_max_rad: float = math.radians(24.0)
    thrust_min_n: float = 0.0
    thrust_max_n: float = 10.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidInputError(f"vehicle.{f.name}", value, "must be a real number")
            if not math.isfinite(value):
                raise InvalidInputError(f"vehicle.{f.name}", value, "must be finite")
            object.__setattr__(self, f.name, float(value))
        for name in ("mass_kg", "wing_area_m2", "air_density", "gravity_mps2", "cl_alpha",
                     "v_min_mps", "a_max_mps2", "alpha_max_rad", "phi_max_rad", "thrust_max_n"):
            if getattr(self, name) <= 0.0:
                raise InvalidInputError(f"vehicle.{name}", getattr(self, name), "must be > 0")
        for name in ("cd0", "k_induced", "thrust_min_n"):
            if getattr(self, name) < 0.0:
                raise InvalidInputError(f"vehicle.{name}", getattr(self, name), "must be >= 0")
        if self.v_max_mps <= self.v_min_mps:
            raise InvalidInputError("vehicle.v_max_mps", self.v_max_mps,
                                    f"must exceed v_min_mps = {self.v_min_mps}")
        if self.thrust_max_n <= self.thrust_min_n:
            raise InvalidInputError("vehicle.thrust_max_n", self.thrust_max_n,
                                    f"must exceed thrust_min_n = {self.thrust_min_n}")
        if not -math.pi / 2 < self.gamma_min_rad < self.gamma_max_rad < math.pi / 2:
            raise InvalidInputError(
                "vehicle.gamma_min_rad/gamma_max_rad", (self.gamma_min_rad, self.gamma_max_rad),
                "need -pi/2 < gamma_min < gamma_max < pi/2")
        if self.phi_max_rad >= math.pi / 2:
            raise InvalidInputError("vehicle.phi_max_rad", self.phi_max_rad, "must be < pi/2")
        if self.alpha_max_rad >= math.pi / 4:
            raise InvalidInputError("vehicle.alpha_max_rad", self.alpha_max_rad,
                                    "must be < pi/4 (the linear lift model, Eq. (2))")

    def with_changes(self, **changes) -> "Vehicle":
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    #: Scenario/ROS-parameter spelling of the angle fields, in degrees.
    DEGREE_FIELDS = {
        "gamma_min_deg": "gamma_min_rad",
        "gamma_max_deg": "gamma_max_rad",
        "alpha_max_deg": "alpha_max_rad",
        "phi_max_deg": "phi_max_rad",
    }

    @classmethod
    def from_public_dict(cls, values: dict, *, base: "Vehicle | None" = None,
                         where: str = "vehicle") -> "Vehicle":
        """Build from the public spelling (scenario YAML keys and ROS parameter names).

        Angles come as ``*_deg`` keys; every other key is a field name. Unknown keys are
        refused with their name. Missing keys keep ``base`` (default: Table 2).
        """
        base = base or cls()
        known = {f.name for f in fields(cls)} - set(cls.DEGREE_FIELDS.values())
        changes = {}
        for key, value in values.items():
            if key in cls.DEGREE_FIELDS:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InvalidInputError(f"{where}.{key}", value, "must be a number (degrees)")
                changes[cls.DEGREE_FIELDS[key]] = math.radians(value)
            elif key in known:
                changes[key] = value
            else:
                raise InvalidInputError(f"{where}.{key}", value,
                                        f"unknown key; expected one of {sorted(cls.public_keys())}")
        try:
            return replace(base, **changes)
        except InvalidInputError as exc:
            # Re-spell radians fields as the degree keys the user wrote.
            raise InvalidInputError(exc.field.replace("vehicle", where), exc.value, exc.reason) from None

    @classmethod
    def public_keys(cls) -> list:
        """Public (scenario/parameter) key names, in field order."""
        inverse = {v: k for k, v in cls.DEGREE_FIELDS.items()}
        return [inverse.get(f.name, f.name) for f in fields(cls)]

    def to_public_dict(self) -> dict:
        """Inverse of :meth:`from_public_dict` (angles in degrees)."""
        inverse = {v: k for k, v in self.DEGREE_FIELDS.items()}
        return {inverse.get(f.name, f.name): (math.degrees(getattr(self, f.name))
                                              if f.name in inverse else getattr(self, f.name))
                for f in fields(self)}
