"""Boeing 777-200ER (9M-MRO, Trent 892) aerodynamic and fuel model of the optimal-search paper (METHOD.md section 7).

Both backends.  Units: mass kg, force N, speed m/s, density kg/m^3, fuel flow kg/s unless a name says kg/h.

* C_L = C_La (alpha - alpha_CL0),  C_D = C_D0 + K2 C_L^2
* L = q S C_L,  D = q S C_D,  q = rho V^2 / 2
* T cos(alpha + tau) = D  and  T sin(alpha + tau) + L = n m g cos(gamma)   (level flight: gamma = 0; a banked turn
  has load factor n = 1/cos(bank)); tau is the thrust inclination (not given by the paper: 0 by default).
* Fuel flow per engine FF = 31.47 + 0.004923 m + 0.01895 T.  The paper gives no units.  We read FF in kg/h, m in
  kg and T as the *total* thrust in N; the aircraft burns 2 FF.  That reading gives 6.1-6.4 t/h at 208-218 t near
  FL350 M0.84 (the ACARS average at 17:07 was 6406 kg/h), while reading T per engine gives an unrealistic
  4.1 t/h.  ``tests/test_aircraft.py`` checks the burn rate.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..core import ops
from ..core.constants import DEG, FT_M, G0_M_S2
from .atmosphere import air_density_kg_m3, isa_pressure_pa, isa_temperature_k

# Aerodynamics (optimal-search paper)
CL_ALPHA_PER_RAD = 5.1  # lift-curve slope, 1/rad
CD0 = 0.013  # zero-lift drag coefficient, -
ALPHA_CL0_RAD = -2.8 * DEG  # zero-lift angle of attack, rad
K2 = 0.047  # induced-drag factor, -
WING_AREA_M2 = 427.8  # reference wing area, m^2
THRUST_INCLINATION_RAD = 0.0  # tau, engine thrust line to body axis, rad (not given: 0)
N_ENGINES = 2

# Fuel flow per engine, kg/h = FF0 + FF_M * m[kg] + FF_T * T_total[N]
FF0_KG_H = 31.47
FF_M_KG_H_PER_KG = 0.004923
FF_T_KG_H_PER_N = 0.01895

# Masses and fuel bookkeeping (METHOD.md section 7; Malaysian factual information report)
ZERO_FUEL_MASS_KG = 174_369.0
FUEL_AT_ENGINE_START_KG = 49_100.0
FUEL_AT_1707_KG = 43_800.0  # last ACARS report, 17:07 UTC
FUEL_FLOW_AVG_KG_H = 6406.0  # average fuel flow 17:07-18:22
JET_A1_SPECIFIC_ENERGY_J_KG = 43.02e6
ENGINE_EFFICIENCY = 0.3232
T_ACARS_S = 17 * 3600.0 + 7 * 60.0  # 17:07:00


def _qs(rho, tas):
    return 0.5 * rho * tas * tas * WING_AREA_M2


def level_flight_thrust_n(mass_kg, tas_m_s, rho_kg_m3, load_factor=1.0, tau_rad: float = THRUST_INCLINATION_RAD):
    """Total thrust (N) for steady flight at load factor ``load_factor`` (1 in level flight).

    The force balance is implicit in alpha (the thrust's lift share depends on alpha); two fixed-point steps
    converge below 1e-6 relative because that share is about 0.1 % of the weight."""
    qs = _qs(rho_kg_m3, tas_m_s)
    weight = load_factor * mass_kg * G0_M_S2
    cl = weight / qs
    thrust = qs * (CD0 + K2 * cl * cl)
    for _ in range(2):
        alpha = cl / CL_ALPHA_PER_RAD + ALPHA_CL0_RAD
        cl = (weight - thrust * ops.sin(alpha + tau_rad)) / qs
        alpha = cl / CL_ALPHA_PER_RAD + ALPHA_CL0_RAD
        thrust = qs * (CD0 + K2 * cl * cl) / ops.cos(alpha + tau_rad)
    return thrust


def fuel_flow_kg_h(mass_kg, thrust_n):
    """Aircraft fuel flow (kg/h, both engines) at mass ``mass_kg`` and total thrust ``thrust_n``."""
    return N_ENGINES * (FF0_KG_H + FF_M_KG_H_PER_KG * mass_kg + FF_T_KG_H_PER_N * thrust_n)


def cruise_fuel_flow_kg_s(mass_kg, tas_m_s, rho_kg_m3, load_factor=1.0):
    """Fuel flow (kg/s) in steady level flight."""
    return fuel_flow_kg_h(mass_kg, level_flight_thrust_n(mass_kg, tas_m_s, rho_kg_m3, load_factor)) / 3600.0


# --------------------------------------------------------------------------------------- gliding
def best_glide_cl() -> float:
    """Lift coefficient of the best lift-to-drag ratio, sqrt(C_D0 / K2)."""
    return (CD0 / K2) ** 0.5


def best_glide_ratio() -> float:
    """(L/D)_max = 1 / (2 sqrt(C_D0 K2)), about 20.2."""
    return 1.0 / (2.0 * (CD0 * K2) ** 0.5)


def glide_tas_m_s(mass_kg, rho_kg_m3):
    """True airspeed (m/s) of an engines-out glide at the best glide ratio."""
    return ops.sqrt(2.0 * mass_kg * G0_M_S2 / (rho_kg_m3 * WING_AREA_M2 * best_glide_cl()))


def glide_isa_density(h_m):
    """ISA air density (kg/m^3) at pressure altitude ``h_m`` (the glide leaves the weather grid's levels)."""
    return air_density_kg_m3(isa_pressure_pa(h_m), isa_temperature_k(h_m))


# ---------------------------------------------------------------------------- fuel bookkeeping
@dataclass(frozen=True)
class FuelBookkeeping:
    """Fuel from the last ACARS report (17:07) to the last radar fix (18:22), METHOD.md section 7.

    burn = FF_avg * dt + (dE_potential + dE_kinetic) / (specific energy * efficiency), where the potential
    energy counts the climbs of the manoeuvres (FL350 -> FL450, the descent to FL120 recovers nothing, then
    FL120 -> the cruise FL) and the kinetic energy counts the net change from the 17:07 speed to the cruise
    true airspeed.  All values kg, s, m/s."""

    fuel_1707_kg: float
    burn_average_kg: float
    burn_potential_kg: float
    burn_kinetic_kg: float

    @property
    def burn_kg(self) -> float:
        return self.burn_average_kg + self.burn_potential_kg + self.burn_kinetic_kg

    @property
    def fuel_1822_kg(self) -> float:
        return self.fuel_1707_kg - self.burn_kg


def fuel_bookkeeping(
    cruise_fl,
    cruise_tas_m_s=250.0,
    *,
    t_radar_s: float = 18 * 3600.0 + 22 * 60.0,
    fl_1707: float = 350.0,
    tas_1707_m_s: float = 867.0 / 3.6,
    climb_profile_fl: tuple[float, ...] = (450.0, 120.0),
):
    """Fuel bookkeeping 17:07 -> 18:22 (see :class:`FuelBookkeeping`); ``cruise_fl`` may be symbolic.

    The mass for the energy terms is the 17:07 mass.  For a cruise at FL390 this gives about 9.75 t (the paper
    quotes about 10 065 kg; it does not state the speeds and masses it used)."""
    mass = ZERO_FUEL_MASS_KG + FUEL_AT_1707_KG
    levels = (fl_1707, *climb_profile_fl, cruise_fl)
    climb_ft = 0.0
    for a, b in zip(levels[:-1], levels[1:], strict=True):
        climb_ft = climb_ft + ops.fmax(b - a, 0.0) * 100.0
    de_pot = mass * G0_M_S2 * climb_ft * FT_M
    de_kin = 0.5 * mass * (cruise_tas_m_s * cruise_tas_m_s - tas_1707_m_s * tas_1707_m_s)
    per_kg = JET_A1_SPECIFIC_ENERGY_J_KG * ENGINE_EFFICIENCY
    return FuelBookkeeping(
        fuel_1707_kg=FUEL_AT_1707_KG,
        burn_average_kg=FUEL_FLOW_AVG_KG_H * (t_radar_s - T_ACARS_S) / 3600.0,
        burn_potential_kg=de_pot / per_kg,
        burn_kinetic_kg=de_kin / per_kg,
    )
