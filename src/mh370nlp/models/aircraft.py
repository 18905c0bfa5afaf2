"""Boeing 777-200ER (9M-MRO, Trent 892): the aerodynamic and fuel model of the optimal-search paper, as data.

Both backends.  Units: mass kg, force N, speed m/s, density kg/m^3, fuel flow kg/s unless a name says kg/h.

* C_L = C_La (alpha - alpha_CL0),  C_D = C_D0 + K2 C_L^2 + dC_D,wave
* dC_D,wave = f 20 (M - M_crit)^4 above M_crit (Lock's law; f is ``drag_rise_factor``, 0 by default: no drag rise,
  as in the paper), with M_crit = M_crit,0 - (dM_crit/dC_L) C_L, the C_L dependence of Korn's equation
  M_dd = kappa_A / cos(L) - (t/c) / cos^2(L) - C_L / (10 cos^3(L)), M_crit = M_dd - (0.1 / 80)^(1/3).  For the 777
  (quarter-chord sweep L = 31.6 deg, mean t/c about 0.10, a supercritical section's kappa_A 0.95): M_crit,0 0.870,
  dM_crit/dC_L 0.162, so M_crit 0.79 at C_L 0.5 (not in the paper; the flight's Mach is the real air's)
* L = q S C_L,  D = q S C_D,  q = rho V^2 / 2
* T cos(alpha + tau) = D  and  T sin(alpha + tau) + L = n m g  (a banked turn has load factor n = 1/cos(bank));
  tau is the thrust inclination (not given by the paper: 0 by default).
* Fuel flow per engine FF = FF0 + FF_m m + FF_T T (the paper's eq. 20, Table 6: 31.47, 0.004923, 0.01895).  The
  paper gives no units; read as kg/h with m in kg and T the *total* thrust in N, the aircraft burns 2 FF: 6.1 t/h
  at 210 t near FL350 M0.84 (the ACARS average at 17:07 was 6406 kg/h); reading T per engine gives 4.1 t/h.

Every number is a field of :class:`Aircraft`, stated in the problem file's ``[aircraft]`` section with its
provenance, so that the model can be calibrated (``mh370nlp calibrate``).  The paper gives C_La, C_D0, alpha_CL0
and K2 (its Table 5) and the fuel-flow coefficients; it does not give the wing area S, tau, the masses, or how it
formed the air density and the true airspeed.  ``tas_temperature`` and ``density_temperature`` name the
temperature used for each: the real air temperature of the weather grid, the ISA temperature at the flight level,
or the ISA troposphere's lapse continued above the tropopause.

:class:`FuelBookkeeping` is the paper's fuel count from engine start to the radar fix (METHOD.md section 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import ops
from ..core.constants import DEG, FT_M, G0_M_S2
from .atmosphere import (
    LAPSE_K_M,
    T0_K,
    air_density_kg_m3,
    fl_to_m,
    isa_pressure_pa,
    isa_temperature_k,
)

TEMPERATURES = ("real", "isa", "isa-no-tropopause")


@dataclass(frozen=True)
class Aircraft:
    """Every number of the aircraft model (see the module doc); defaults are the paper's and the 777-200ER's."""

    wing_area_m2: float = 427.8  # 777-200ER reference area (not in the paper)
    cd0: float = 0.013  # zero-lift drag coefficient (paper Table 5)
    k2: float = 0.047  # induced-drag factor (paper Table 5)
    cl_alpha_per_rad: float = 5.1  # lift-curve slope (paper Table 5)
    alpha_cl0_deg: float = -2.8  # zero-lift angle of attack (paper Table 5)
    thrust_inclination_deg: float = 0.0  # tau (not in the paper)
    ff0_kg_h: float = 31.47  # fuel flow per engine, constant term (paper eq. 20)
    ff_mass_kg_h_per_kg: float = 0.004923  # per kg of mass
    ff_thrust_kg_h_per_n: float = 0.01895  # per N of total thrust
    engines: int = 2
    zero_fuel_mass_kg: float = 174_369.0  # Malaysian factual information report
    drag_rise_factor: float = 0.0  # times Lock's 20 (M - M_crit)^4 (0: no compressibility drag, the paper's)
    drag_rise_mcrit: float = 0.870  # M_crit at C_L = 0 (Korn's equation for the 777's wing)
    drag_rise_mcrit_per_cl: float = 0.162  # M_crit falls by this per unit C_L (Korn: 1 / (10 cos^3 31.6 deg))
    tas_temperature: str = "real"  # the temperature of Mach -> TAS
    density_temperature: str = "real"  # the temperature of the air density

    def __post_init__(self) -> None:
        for name in ("tas_temperature", "density_temperature"):
            if getattr(self, name) not in TEMPERATURES:
                raise ValueError(f"{name} must be one of {TEMPERATURES}, not {getattr(self, name)!r}")

    # ----------------------------------------------------------------------------- atmosphere
    def temperature_k(self, convention: str, fl, t_real_k):
        """The temperature (K) a convention uses at flight level ``fl`` where the air is at ``t_real_k``."""
        if convention == "real":
            return t_real_k
        h = fl_to_m(fl)
        if convention == "isa":
            return isa_temperature_k(h) + 0.0 * t_real_k
        return T0_K - LAPSE_K_M * h + 0.0 * t_real_k  # the tropospheric lapse, continued above 11 km

    def tas_temperature_k(self, fl, t_real_k):
        return self.temperature_k(self.tas_temperature, fl, t_real_k)

    def density_kg_m3(self, p_pa, fl, t_real_k):
        """Air density at pressure ``p_pa`` under the density convention."""
        return air_density_kg_m3(p_pa, self.temperature_k(self.density_temperature, fl, t_real_k))

    # ---------------------------------------------------------------------------- force balance
    def _qs(self, rho, tas):
        return 0.5 * rho * tas * tas * self.wing_area_m2

    @property
    def has_drag_rise(self) -> bool:
        """False when the compressibility drag is off (a drag_rise_factor of exactly 0, not a symbol)."""
        f = self.drag_rise_factor
        return ops.is_symbolic(f) or float(f) != 0.0

    def critical_mach(self, cl):
        """M_crit at lift coefficient ``cl`` (Korn's C_L dependence)."""
        return self.drag_rise_mcrit - self.drag_rise_mcrit_per_cl * cl

    def wave_drag_coefficient(self, cl, mach):
        """Lock's law: drag_rise_factor 20 (M - M_crit(C_L))^4 above M_crit, 0 below (C^3 at M_crit)."""
        excess = ops.fmax(mach - self.critical_mach(cl), 0.0)
        return 20.0 * self.drag_rise_factor * excess**4

    def drag_coefficient(self, cl, mach=None):
        """C_D at lift coefficient ``cl`` and Mach ``mach`` (None, or no drag rise: the parabolic polar)."""
        cd = self.cd0 + self.k2 * cl * cl
        if mach is None or not self.has_drag_rise:
            return cd
        return cd + self.wave_drag_coefficient(cl, mach)

    def level_flight_thrust_n(self, mass_kg, tas_m_s, rho_kg_m3, load_factor=1.0, mach=None):
        """Total thrust (N) for steady flight at load factor ``load_factor`` (1 in level flight) and Mach
        ``mach`` (for the compressibility drag; None: none).

        The force balance is implicit in alpha (the thrust's lift share depends on alpha); two fixed-point steps
        converge below 1e-6 relative because that share is about 0.1 % of the weight."""
        qs = self._qs(rho_kg_m3, tas_m_s)
        weight = load_factor * mass_kg * G0_M_S2
        tau = self.thrust_inclination_deg * DEG
        a0 = self.alpha_cl0_deg * DEG
        cl = weight / qs
        thrust = qs * self.drag_coefficient(cl, mach)
        for _ in range(2):
            alpha = cl / self.cl_alpha_per_rad + a0
            cl = (weight - thrust * ops.sin(alpha + tau)) / qs
            alpha = cl / self.cl_alpha_per_rad + a0
            thrust = qs * self.drag_coefficient(cl, mach) / ops.cos(alpha + tau)
        return thrust

    def fuel_flow_kg_h(self, mass_kg, thrust_n):
        """Aircraft fuel flow (kg/h, all engines) at mass ``mass_kg`` and total thrust ``thrust_n``."""
        per_engine = self.ff0_kg_h + self.ff_mass_kg_h_per_kg * mass_kg + self.ff_thrust_kg_h_per_n * thrust_n
        return self.engines * per_engine

    def cruise_fuel_flow_kg_s(self, mass_kg, tas_m_s, rho_kg_m3, load_factor=1.0, mach=None):
        """Fuel flow (kg/s) in steady level flight."""
        thrust = self.level_flight_thrust_n(mass_kg, tas_m_s, rho_kg_m3, load_factor, mach)
        return self.fuel_flow_kg_h(mass_kg, thrust) / 3600.0

    # -------------------------------------------------------------------------------- gliding
    def best_glide_cl(self) -> float:
        """Lift coefficient of the best lift-to-drag ratio, sqrt(C_D0 / K2) (the glide's low Mach: no drag rise)."""
        return (self.cd0 / self.k2) ** 0.5

    def best_glide_ratio(self) -> float:
        """(L/D)_max = 1 / (2 sqrt(C_D0 K2)), about 20.2 with the paper's coefficients."""
        return 1.0 / (2.0 * (self.cd0 * self.k2) ** 0.5)

    def glide_tas_m_s(self, mass_kg, rho_kg_m3):
        """True airspeed (m/s) of an engines-out glide at the best glide ratio."""
        return ops.sqrt(2.0 * mass_kg * G0_M_S2 / (rho_kg_m3 * self.wing_area_m2 * self.best_glide_cl()))

    def mass_kg(self, fuel_t):
        """Aircraft mass (kg) with ``fuel_t`` tonnes of fuel."""
        return self.zero_fuel_mass_kg + 1000.0 * fuel_t


def isa_density_kg_m3(h_m):
    """ISA air density (kg/m^3) at pressure altitude ``h_m`` (the glide leaves the weather grid's levels)."""
    return air_density_kg_m3(isa_pressure_pa(h_m), isa_temperature_k(h_m))


# ---------------------------------------------------------------------------- fuel bookkeeping
@dataclass(frozen=True)
class FuelBookkeeping:
    """The optimal-search paper's fuel count up to the radar fix (METHOD.md section 7).

    The climb fuel is potential energy only, at one average mass and one efficiency, so it is proportional to the
    height climbed; the constant comes from the take-off leg, which climbs ``takeoff_climb_ft`` from the field to
    FL350 and burns ``fuel_at_takeoff_kg - fuel_at_acars_kg - average_flow_kg_h * (t_acars - t_takeoff)`` above
    the average flow (2 025.6 kg).  From the last ACARS report to the radar fix the aircraft burns the average flow
    plus the climb fuel of its manoeuvres: from ``acars_fl`` through each of ``manoeuvre_fl`` to the cruise FL
    (a descent recovers nothing).  For FL390: 7 920.3 + 2 145.6 = 10 065.9 kg (the paper prints 10 065.3)."""

    t_takeoff_s: float = 16 * 3600.0 + 41 * 60.0 + 43.0  # 16:41:43
    fuel_at_takeoff_kg: float = 48_612.2  # 49 100 kg at engine start minus 457.8 kg of taxi
    t_acars_s: float = 17 * 3600.0 + 7 * 60.0 + 49.0  # t_A, 17:07:49, the last ACARS report
    fuel_at_acars_kg: float = 43_800.0
    average_flow_kg_h: float = 6406.0  # FF_avg
    takeoff_climb_ft: float = 34_930.0  # the field to FL350
    acars_fl: float = 350.0
    manoeuvre_fl: tuple[float, ...] = (450.0, 120.0)

    @property
    def climb_fuel_kg_per_ft(self) -> float:
        dt_h = (self.t_acars_s - self.t_takeoff_s) / 3600.0
        above = self.fuel_at_takeoff_kg - self.fuel_at_acars_kg - self.average_flow_kg_h * dt_h
        return above / self.takeoff_climb_ft

    def climb_ft(self, cruise_fl):
        """Height climbed (ft) from the ACARS level through the manoeuvres to ``cruise_fl`` (both backends)."""
        levels = (self.acars_fl, *self.manoeuvre_fl, cruise_fl)
        climb = 0.0 * cruise_fl
        for a, b in zip(levels[:-1], levels[1:], strict=True):
            climb = climb + ops.fmax(b - a, 0.0) * 100.0
        return climb

    def average_burn_kg(self, t_s: float) -> float:
        """The average flow's burn from t_A to ``t_s``."""
        return self.average_flow_kg_h * (t_s - self.t_acars_s) / 3600.0

    def burn_kg(self, t_s: float, cruise_fl):
        """Fuel burnt from t_A to ``t_s`` (the radar fix) for a cruise at ``cruise_fl`` (both backends)."""
        return self.average_burn_kg(t_s) + self.climb_fuel_kg_per_ft * self.climb_ft(cruise_fl)

    def fuel_kg(self, t_s: float, cruise_fl):
        """Fuel on board at ``t_s`` (the radar fix) for a cruise at ``cruise_fl``."""
        return self.fuel_at_acars_kg - self.burn_kg(t_s, cruise_fl)

    def fuel_error_base_s(self, t7_s: float) -> float:
        """The time the fuel error's per cent refers to: t_A to t7 (25 900 s; the paper's +-1 % is 259 s)."""
        return t7_s - self.t_acars_s


def fuel_confirmed(fuel_error_pct, within_pct: float):
    """The fuel-confirmed rule: a fuel error (per cent of :meth:`FuelBookkeeping.fuel_error_base_s`) within
    ``within_pct`` either way (the problem's ``fuel.confirmed_within_pct``).  A number gives a ``bool``, an array a
    boolean array; a missing error (``None``, NaN) is not confirmed."""
    pct = np.asarray(np.nan if fuel_error_pct is None else fuel_error_pct, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = np.abs(pct) <= within_pct
    return bool(ok) if ok.ndim == 0 else ok


__all__ = ["TEMPERATURES", "Aircraft", "FT_M", "FuelBookkeeping", "fuel_confirmed", "isa_density_kg_m3"]
