"""The B777-200ER aerodynamic and fuel model (METHOD.md section 7): the burn-rate unit choice and the bookkeeping."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mh370nlp.core.constants import G0_M_S2
from mh370nlp.models import aircraft
from mh370nlp.models import atmosphere as atm


def cruise(fl, mass_kg, mach):
    h = atm.fl_to_m(fl)
    t = atm.isa_temperature_k(h)
    rho = atm.air_density_kg_m3(atm.isa_pressure_pa(h), t)
    tas = atm.mach_to_tas_m_s(mach, t)
    thrust = aircraft.level_flight_thrust_n(mass_kg, tas, rho)
    return float(thrust), float(aircraft.fuel_flow_kg_h(mass_kg, thrust)), tas, rho


def test_cruise_burn_rate_is_realistic():
    """FF in kg/h per engine with m in kg and the total thrust in N: 6-7 t/h at 210 t near FL350 M0.84."""
    _, ff, _, _ = cruise(350, 210_000.0, 0.84)
    assert 6000.0 <= ff <= 7000.0
    # the ACARS average up to 17:07 (6406 kg/h) at the 17:07 mass, within 3 %
    _, ff1707, _, _ = cruise(350, aircraft.ZERO_FUEL_MASS_KG + aircraft.FUEL_AT_1707_KG, 0.84)
    assert ff1707 == pytest.approx(aircraft.FUEL_FLOW_AVG_KG_H, rel=0.03)
    # reading the thrust per engine would give an unrealistic 4 t/h
    thrust, _, _, _ = cruise(350, 210_000.0, 0.84)
    per_engine = 2 * (aircraft.FF0_KG_H + aircraft.FF_M_KG_H_PER_KG * 210_000.0 + aircraft.FF_T_KG_H_PER_N * thrust / 2)
    assert per_engine < 4500.0


def test_force_balance():
    """The fixed-point thrust solves T cos(a) = D and T sin(a) + L = m g (scipy fsolve as the reference)."""
    from scipy.optimize import fsolve

    thrust, _, tas, rho = cruise(390, 200_000.0, 0.84)
    qs = 0.5 * rho * tas**2 * aircraft.WING_AREA_M2
    w = 200_000.0 * G0_M_S2

    def eqs(z):
        cl, t = z
        alpha = cl / aircraft.CL_ALPHA_PER_RAD + aircraft.ALPHA_CL0_RAD
        drag = qs * (aircraft.CD0 + aircraft.K2 * cl**2)
        return [t * np.cos(alpha) - drag, t * np.sin(alpha) + qs * cl - w]

    cl_ref, t_ref = fsolve(eqs, [w / qs, 1e5], xtol=1e-13)
    assert thrust == pytest.approx(t_ref, rel=1e-6)
    # L/D of the polar near its best (20.2)
    drag = qs * (aircraft.CD0 + aircraft.K2 * cl_ref**2)
    assert qs * cl_ref / drag == pytest.approx(aircraft.best_glide_ratio(), rel=0.05)


def test_fuel_bookkeeping():
    b = aircraft.fuel_bookkeeping(390.0, 0.84 * 295.07)
    assert b.burn_average_kg == pytest.approx(6406.0 * 1.25)
    # climbs FL350->450 and FL120->390 at the 17:07 mass
    climb_m = (10_000 + 27_000) * 0.3048
    mass = aircraft.ZERO_FUEL_MASS_KG + aircraft.FUEL_AT_1707_KG
    assert b.burn_potential_kg == pytest.approx(mass * G0_M_S2 * climb_m / (43.02e6 * 0.3232), rel=1e-9)
    # the paper quotes about 10 065 kg for FL390; this reading gives 9.77 t (3 % lower)
    assert b.burn_kg == pytest.approx(10_065.0, rel=0.04)
    assert b.fuel_1822_kg == pytest.approx(43_800.0 - b.burn_kg)
    # a higher cruise level costs more climb
    assert aircraft.fuel_bookkeeping(430.0, 250.0).burn_kg > aircraft.fuel_bookkeeping(350.0, 250.0).burn_kg


def test_symbolic_fuel_flow_matches_numeric():
    m, v, r = ca.SX.sym("m"), ca.SX.sym("v"), ca.SX.sym("r")
    f = ca.Function("ff", [m, v, r], [aircraft.cruise_fuel_flow_kg_s(m, v, r)])
    _, ff, tas, rho = cruise(370, 195_000.0, 0.83)
    assert float(f(195_000.0, tas, rho)) * 3600.0 == pytest.approx(ff, rel=1e-12)
