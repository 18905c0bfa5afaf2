"""Phase dynamics of the flight hypothesis (METHOD.md section 6), written once for NumPy and CasADi.

This module states *what* the aircraft does; it knows nothing of shooting nodes or IPOPT
(:mod:`mh370nlp.transcription` decides how it is integrated and solved).

Powered flight, from the last radar fix to the 7th arc
-------------------------------------------------------
State ``x = (lat_deg, lon_deg, track_deg, fuel_t)``; parameters ``p = (ttt_min, tk_deg, speed, fl)`` where
``speed`` is the Mach number (``speed_mode="mach"``) or the true airspeed in kt (``speed_mode="tas"``).

* Straight leg: the track holds ``track0_deg`` (291 deg true) until the turn.
* Coordinated turn, smooth in the graph: the track rate is

      d(track)/dt = -omega * s(t) * tanh((track - TK) / delta),   omega = g tan(bank) / TAS,
      s(t) = logistic((t - t_turn) / tau),                         t_turn = t_radar + 60 TTT.

  ``s`` switches the turn on around ``t_turn`` over a few ``tau`` (a roll-in, 10 s by default); the tanh rolls
  out as the track reaches TK (within ``delta``, 10 deg by default), so the turn has the constant rate
  ``omega`` in between.  A symmetric logistic integrates to the same turn as a step at ``t_turn``, so TTT keeps
  its meaning; derivatives with respect to TTT and TK exist everywhere (no ``if``).  TK is *unwrapped*: the
  turn goes left when TK < track0 and right when TK > track0 (a right turn to 189 deg is TK = 549).
* Cruise at constant true track TK (a rhumb line: FMS/LNAV track hold), constant flight level and constant
  Mach (or TAS).  The heading corrects for the crosswind (wind triangle).
* Fuel: d(fuel)/dt = -fuel flow of the aircraft model at the local air density and TAS, with the load factor
  of the bank during the turn.

The glide after fuel exhaustion
-------------------------------
State ``g = (lat_deg, lon_deg, h_m)``; parameters ``(heading_deg, turn_rate_deg_s, mass_kg)``: constant heading
(no crosswind correction; a non-zero turn rate gives the turning glides of the locus E*), best-glide TAS in ISA
density, sink rate TAS / (L/D)_max, winds from the grid (clamped to its levels, which end near FL265).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..core import ops
from ..core.constants import DEG, G0_M_S2, KT_M_S
from . import aircraft
from .atmosphere import (
    air_density_kg_m3,
    fl_to_m,
    isa_pressure_hpa_from_fl,
    mach_to_tas_m_s,
    speed_of_sound_m_s,
)
from .geodesy import rhumb_rates

STATE_NAMES = ("lat_deg", "lon_deg", "track_deg", "fuel_t")
PARAM_NAMES = ("ttt_min", "tk_deg", "speed", "fl")
GLIDE_STATE_NAMES = ("lat_deg", "lon_deg", "h_m")


@dataclass(frozen=True)
class FlightModel:
    """Structural choices of the hypothesis (fixed when the NLP is built)."""

    t_radar_s: float
    lat0_deg: float = 6.604166667  # the last radar fix, N 6 deg 36' 15"
    lon0_deg: float = 96.553888889  # E 96 deg 33' 14"
    track0_deg: float = 291.0
    bank_deg: float = 25.0
    speed_mode: str = "mach"  # "mach" | "tas"
    turn_tau_s: float = 10.0
    turn_delta_deg: float = 10.0

    # ------------------------------------------------------------------------------- air data
    def air(self, t_s, lat_deg, lon_deg, speed, fl, weather):
        """(u_ms, v_ms, T_k, tas_m_s, rho_kg_m3) at a point of the cruise."""
        p_hpa = isa_pressure_hpa_from_fl(fl)
        u, v, t_k = weather.uvt(t_s, p_hpa, lat_deg, lon_deg)
        if self.speed_mode == "mach":
            tas = mach_to_tas_m_s(speed, t_k)
        else:
            tas = speed * KT_M_S + 0.0 * t_k
        rho = air_density_kg_m3(p_hpa * 100.0, t_k)
        return u, v, t_k, tas, rho

    @staticmethod
    def wind_triangle(tas, track_deg, u, v):
        """(gs_m_s, heading_deg) that hold the true track with true airspeed ``tas`` in wind (u, v)."""
        st, ct = ops.sin(track_deg * DEG), ops.cos(track_deg * DEG)
        cross = u * ct - v * st  # wind component to the right of the track
        along = u * st + v * ct
        gs = along + ops.sqrt(tas * tas - cross * cross)
        heading = track_deg - ops.arcsin(cross / tas) / DEG
        return gs, heading

    def turn_activity(self, t_s, track_deg, ttt_min, tk_deg):
        """(switch s(t) in [0, 1], tanh roll-out factor in [-1, 1]) of the smooth turn."""
        t_turn = self.t_radar_s + 60.0 * ttt_min
        s = ops.sigmoid((t_s - t_turn) / self.turn_tau_s)
        r = ops.tanh((track_deg - tk_deg) / self.turn_delta_deg)
        return s, r

    # ------------------------------------------------------------------------------------ start
    def start_state(self, p, weather):
        """The state at the radar fix (both backends): its fuel from the 17:07 -> 18:22 bookkeeping, which
        depends on the cruise FL and speed."""
        ttt, tk, speed, fl = p
        _, _, _, tas, _ = self.air(self.t_radar_s, self.lat0_deg, self.lon0_deg, speed, fl, weather)
        fuel = aircraft.fuel_bookkeeping(fl, tas, t_radar_s=self.t_radar_s).fuel_1822_kg
        zero = 0.0 * ttt
        return [self.lat0_deg + zero, self.lon0_deg + zero, self.track0_deg + zero, fuel / 1000.0]

    # ------------------------------------------------------------------------------------ rates
    def rates(self, t_s, x, p, weather):
        """Time derivatives of the powered-flight state: (deg/s, deg/s, deg/s, t/s)."""
        lat, lon, track, fuel_t = x
        ttt, tk, speed, fl = p
        h = fl_to_m(fl)
        u, v, _, tas, rho = self.air(t_s, lat, lon, speed, fl, weather)
        gs, _ = self.wind_triangle(tas, track, u, v)
        dlat, dlon = rhumb_rates(lat, h, gs * ops.sin(track * DEG), gs * ops.cos(track * DEG))
        s, r = self.turn_activity(t_s, track, ttt, tk)
        tan_bank = float(ops.tan(self.bank_deg * DEG))
        omega_deg_s = G0_M_S2 * tan_bank / tas / DEG
        dtrack = -omega_deg_s * s * r
        load = 1.0 + (1.0 / float(ops.cos(self.bank_deg * DEG)) - 1.0) * s * r * r
        mass = aircraft.ZERO_FUEL_MASS_KG + 1000.0 * fuel_t
        dfuel = -aircraft.cruise_fuel_flow_kg_s(mass, tas, rho, load) / 1000.0
        return dlat, dlon, dtrack, dfuel

    def flight_data(self, t_s, x, p, weather) -> dict:
        """Derived quantities at a state (for reports): GS, TAS, heading, Mach, fuel flow, air temperature."""
        lat, lon, track, fuel_t = x
        ttt, tk, speed, fl = p
        u, v, t_k, tas, rho = self.air(t_s, lat, lon, speed, fl, weather)
        gs, heading = self.wind_triangle(tas, track, u, v)
        mass = aircraft.ZERO_FUEL_MASS_KG + 1000.0 * fuel_t
        return {
            "gs_m_s": gs,
            "tas_m_s": tas,
            "heading_deg": heading,
            "mach": tas / speed_of_sound_m_s(t_k),
            "wind_u_m_s": u,
            "wind_v_m_s": v,
            "air_temperature_k": t_k,
            "fuel_flow_kg_h": aircraft.cruise_fuel_flow_kg_s(mass, tas, rho) * 3600.0,
            "ve_m_s": gs * ops.sin(track * DEG),
            "vn_m_s": gs * ops.cos(track * DEG),
        }

    # ----------------------------------------------------------------------------------- glide
    @staticmethod
    def glide_rates(t_s, g, q, weather):
        """Glide derivatives (deg/s, deg/s, m/s); ``q = (heading0_deg, turn_rate_deg_s, mass_kg, t_start_s)``."""
        lat, lon, h = g
        heading0, turn_rate, mass, t_start = q
        heading = heading0 + turn_rate * (t_s - t_start)
        hc = ops.fmax(h, 0.0)
        rho = aircraft.glide_isa_density(hc)
        tas = aircraft.glide_tas_m_s(mass, rho)
        p_hpa = isa_pressure_hpa_from_fl(hc / 30.48)
        u, v, _ = weather.uvt(t_s, p_hpa, lat, lon)
        ve = tas * ops.sin(heading * DEG) + u
        vn = tas * ops.cos(heading * DEG) + v
        dlat, dlon = rhumb_rates(lat, hc, ve, vn)
        return dlat, dlon, -tas / aircraft.best_glide_ratio()
