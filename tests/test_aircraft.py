"""The B777-200ER aerodynamic and fuel model (METHOD.md section 7): the burn-rate unit choice, the force balance,
the atmosphere conventions and the paper's fuel bookkeeping."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mh370nlp.core.constants import G0_M_S2, T7_S
from mh370nlp.core.timebase import parse_utc
from mh370nlp.models import atmosphere as atm
from mh370nlp.models.aircraft import Aircraft, FuelBookkeeping

AC = Aircraft()
BOOK = FuelBookkeeping()
T_RADAR_S = parse_utc("18:22:00")


def cruise(fl, mass_kg, mach, ac=AC):
    h = atm.fl_to_m(fl)
    t = atm.isa_temperature_k(h)
    rho = atm.air_density_kg_m3(atm.isa_pressure_pa(h), t)
    tas = atm.mach_to_tas_m_s(mach, t)
    thrust = ac.level_flight_thrust_n(mass_kg, tas, rho)
    return float(thrust), float(ac.fuel_flow_kg_h(mass_kg, thrust)), tas, rho


def test_cruise_burn_rate_is_realistic():
    """FF in kg/h per engine with m in kg and the total thrust in N: 6-7 t/h at 210 t near FL350 M0.84."""
    _, ff, _, _ = cruise(350, 210_000.0, 0.84)
    assert 6000.0 <= ff <= 7000.0
    # the ACARS average up to 17:07 (6406 kg/h) at the 17:07 mass, within 3 %
    _, ff1707, _, _ = cruise(350, AC.zero_fuel_mass_kg + BOOK.fuel_at_acars_kg, 0.84)
    assert ff1707 == pytest.approx(BOOK.average_flow_kg_h, rel=0.03)
    # reading the thrust per engine would give an unrealistic 4 t/h
    thrust, _, _, _ = cruise(350, 210_000.0, 0.84)
    per_engine = 2 * (AC.ff0_kg_h + AC.ff_mass_kg_h_per_kg * 210_000.0 + AC.ff_thrust_kg_h_per_n * thrust / 2)
    assert per_engine < 4500.0


def test_force_balance():
    """The fixed-point thrust solves T cos(a) = D and T sin(a) + L = m g (scipy fsolve as the reference)."""
    from scipy.optimize import fsolve

    thrust, _, tas, rho = cruise(390, 200_000.0, 0.84)
    qs = 0.5 * rho * tas**2 * AC.wing_area_m2
    w = 200_000.0 * G0_M_S2

    def eqs(z):
        cl, t = z
        alpha = np.radians(cl / AC.cl_alpha_per_rad * 180.0 / np.pi + AC.alpha_cl0_deg)
        drag = qs * (AC.cd0 + AC.k2 * cl**2)
        return [t * np.cos(alpha) - drag, t * np.sin(alpha) + qs * cl - w]

    cl_ref, t_ref = fsolve(eqs, [w / qs, 1e5], xtol=1e-13)
    assert thrust == pytest.approx(t_ref, rel=1e-6)
    # L/D of the polar near its best (20.2)
    drag = qs * (AC.cd0 + AC.k2 * cl_ref**2)
    assert qs * cl_ref / drag == pytest.approx(AC.best_glide_ratio(), rel=0.05)
    # (L/D)max of the paper's polar (C_D0 0.013, K2 0.047) as the largest C_L / C_D over a fine C_L grid, not the
    # closed form the model uses
    cl = np.linspace(0.05, 1.5, 290_001)
    assert AC.best_glide_ratio() == pytest.approx(np.max(cl / (0.013 + 0.047 * cl**2)), rel=1e-9)


def test_bookkeeping_as_the_paper_does_it():
    """METHOD.md section 7: 10 065.9 kg burnt from t_A (17:07:49) to 18:22 for FL390 (the paper prints 10 065.3)."""
    # the take-off leg's climb fuel above the average flow: 48 612.2 - 43 800 - 6406 kg/h x 26 min 06 s
    assert BOOK.climb_fuel_kg_per_ft * 34_930.0 == pytest.approx(2025.6, abs=0.05)
    assert BOOK.average_burn_kg(T_RADAR_S) == pytest.approx(7920.3, abs=0.05)
    assert BOOK.climb_ft(390.0) == pytest.approx(37_000.0)  # FL350 -> FL450, then FL120 -> FL390
    assert BOOK.burn_kg(T_RADAR_S, 390.0) == pytest.approx(10_065.9, abs=1.0)
    assert BOOK.fuel_kg(T_RADAR_S, 390.0) == pytest.approx(43_800.0 - 10_065.9, abs=1.0)
    # a higher cruise level costs 100 ft of climb fuel per FL
    d = BOOK.burn_kg(T_RADAR_S, 430.0) - BOOK.burn_kg(T_RADAR_S, 350.0)
    assert d == pytest.approx(8000.0 * BOOK.climb_fuel_kg_per_ft)
    # symbolic FL gives the same numbers
    fl = ca.SX.sym("fl")
    f = ca.Function("burn", [fl], [BOOK.burn_kg(T_RADAR_S, fl)])
    assert float(f(390.0)) == pytest.approx(BOOK.burn_kg(T_RADAR_S, 390.0), rel=1e-12)


def test_fuel_error_base_is_t_acars_to_t7():
    """The fuel error's per cent is of t_A -> t7, 25 900 s: the paper's +-1 % is about 259 s."""
    assert BOOK.fuel_error_base_s(T7_S) == pytest.approx(25_900.4, abs=0.1)


def test_atmosphere_conventions():
    """The temperature of Mach -> TAS: real, ISA at the FL (216.65 K above 11 km) or the lapse continued."""
    real = 225.0
    h = atm.fl_to_m(390.0)
    assert Aircraft(tas_temperature="real").tas_temperature_k(390.0, real) == real
    assert Aircraft(tas_temperature="isa").tas_temperature_k(390.0, real) == pytest.approx(216.65)
    assert Aircraft(tas_temperature="isa-no-tropopause").tas_temperature_k(390.0, real) == pytest.approx(
        288.15 - 0.0065 * h
    )
    assert Aircraft(density_temperature="isa").density_kg_m3(19_680.0, 390.0, real) == pytest.approx(
        19_680.0 / (287.05287 * 216.65)
    )
    with pytest.raises(ValueError, match="tas_temperature"):
        Aircraft(tas_temperature="standard")


def test_symbolic_fuel_flow_matches_numeric():
    m, v, r = ca.SX.sym("m"), ca.SX.sym("v"), ca.SX.sym("r")
    f = ca.Function("ff", [m, v, r], [AC.cruise_fuel_flow_kg_s(m, v, r)])
    _, ff, tas, rho = cruise(370, 195_000.0, 0.83)
    assert float(f(195_000.0, tas, rho)) * 3600.0 == pytest.approx(ff, rel=1e-12)


def test_drag_rise_lock_korn_by_hand():
    """The compressibility drag against a hand computation: Korn's M_crit = 0.870 - 0.162 C_L and Lock's
    dC_D = 20 f (M - M_crit)^4; off (factor 0, or no Mach) it is today's parabolic polar exactly."""
    ac = Aircraft(drag_rise_factor=1.5, drag_rise_mcrit=0.870, drag_rise_mcrit_per_cl=0.162)
    cl = 0.5
    # M_crit = 0.870 - 0.081 = 0.789; at M0.86 the excess is 0.071: 20 * 1.5 * 0.071^4 = 7.6235e-4
    assert float(ac.critical_mach(cl)) == pytest.approx(0.789, abs=1e-12)
    assert float(ac.wave_drag_coefficient(cl, 0.86)) == pytest.approx(30.0 * 0.071**4, rel=1e-12)
    assert float(ac.drag_coefficient(cl, 0.86)) == pytest.approx(ac.cd0 + ac.k2 * 0.25 + 7.6235e-4, rel=1e-5)
    assert float(ac.wave_drag_coefficient(cl, 0.78)) == 0.0  # below M_crit
    assert float(ac.drag_coefficient(cl)) == ac.cd0 + ac.k2 * cl * cl
    # off by default: the thrust is today's, with or without a Mach
    h = atm.fl_to_m(390)
    t = atm.isa_temperature_k(h)
    rho = atm.air_density_kg_m3(atm.isa_pressure_pa(h), t)
    tas = atm.mach_to_tas_m_s(0.86, t)
    assert AC.level_flight_thrust_n(2e5, tas, rho, mach=0.86) == AC.level_flight_thrust_n(2e5, tas, rho)
    # on: the thrust solves T cos(a) = q S C_D(C_L, M) and T sin(a) + L = m g (fsolve as the reference)
    from scipy.optimize import fsolve

    qs = 0.5 * rho * tas**2 * ac.wing_area_m2
    w = 2e5 * G0_M_S2

    def eqs(z):
        c, thr = z
        alpha = c / ac.cl_alpha_per_rad + np.radians(ac.alpha_cl0_deg)
        mcrit = 0.870 - 0.162 * c
        drag = qs * (ac.cd0 + ac.k2 * c**2 + 30.0 * max(0.86 - mcrit, 0.0) ** 4)
        return [thr * np.cos(alpha) - drag, thr * np.sin(alpha) + qs * c - w]

    _, t_ref = fsolve(eqs, [w / qs, 1e5], xtol=1e-13)
    thrust = ac.level_flight_thrust_n(2e5, tas, rho, mach=0.86)
    assert thrust == pytest.approx(t_ref, rel=1e-6)
    assert thrust > AC.level_flight_thrust_n(2e5, tas, rho) * 1.01
    # CasADi gives the same number, and a symbolic factor is never skipped
    f, m = ca.SX.sym("f"), ca.SX.sym("m")
    sym = Aircraft(drag_rise_factor=f)
    fn = ca.Function("t", [f, m], [sym.level_flight_thrust_n(2e5, tas, rho, mach=m)])
    assert float(fn(1.5, 0.86)) == pytest.approx(thrust, rel=1e-12)
    assert float(fn(0.0, 0.86)) == pytest.approx(AC.level_flight_thrust_n(2e5, tas, rho), rel=1e-12)
