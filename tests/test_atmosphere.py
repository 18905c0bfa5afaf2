"""ISA and air-data relations against standard-atmosphere values (ICAO Doc 7488)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mh370nlp.models import atmosphere as atm


@pytest.mark.parametrize(
    "fl, p_hpa",
    [(0, 1013.25), (100, 696.82), (250, 376.01), (300, 300.90), (350, 238.42), (390, 196.77), (450, 147.48)],
)
def test_isa_pressure_of_flight_levels(fl, p_hpa):
    assert float(atm.isa_pressure_hpa_from_fl(fl)) == pytest.approx(p_hpa, abs=0.02)


def test_tropopause_and_inverse():
    assert float(atm.isa_pressure_pa(11000.0)) == pytest.approx(22632.06, abs=0.5)
    assert float(atm.isa_temperature_k(11000.0)) == pytest.approx(216.65, abs=1e-9)
    h = np.linspace(0.0, 15000.0, 301)
    assert np.allclose(atm.pressure_altitude_m(atm.isa_pressure_pa(h)), h, atol=1e-6)


def test_speed_of_sound_and_mach_tas():
    assert float(atm.speed_of_sound_m_s(288.15)) == pytest.approx(340.294, abs=1e-3)
    assert float(atm.speed_of_sound_m_s(216.65)) == pytest.approx(295.070, abs=1e-3)
    tas = atm.mach_to_tas_m_s(0.84, 225.0)
    assert float(atm.tas_to_mach(tas, 225.0)) == pytest.approx(0.84, abs=1e-12)
    # symbolic and numeric agree
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [atm.isa_pressure_hpa_from_fl(x)])
    for fl in (250.0, 361.0, 430.0):
        assert float(f(fl)) == pytest.approx(float(atm.isa_pressure_hpa_from_fl(fl)), abs=1e-9)


def test_density():
    assert float(atm.air_density_kg_m3(101325.0, 288.15)) == pytest.approx(1.2250, abs=1e-4)
