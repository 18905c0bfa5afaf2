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
* Fuel: d(fuel)/dt = -fuel flow of the aircraft model (:class:`~mh370nlp.models.aircraft.Aircraft`) at the
  air density and TAS of its atmosphere conventions, with the load factor of the bank during the turn.  The fuel
  at the radar fix comes from the paper's bookkeeping (:class:`~mh370nlp.models.aircraft.FuelBookkeeping`).

The glide after fuel exhaustion, to the sea
-------------------------------------------
State ``g = (lat_deg, lon_deg, h_m, dist_m)``; parameters ``(heading_deg, turn_rate_deg_s, mass_kg, t_start_s,
sink_m_s)``: constant heading (no crosswind correction; a non-zero turn rate gives the turning glides of the
locus E*), best-glide TAS in ISA density, winds from the grid (clamped to its levels, which end near FL265).
The descent is ``glide_descent``:

* ``"paper"``: the optimal-search paper's, which reaches the sea the stated time after t7; the sink rate is what
  it must be to do that, the height at t7 over the duration (``sink_m_s``);
* ``"best-glide"``: the physical one, sink rate TAS / (L/D)_max, however long it takes.

Either way the end point E is where the descent reaches the surface (h = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..core import ops
from ..core.constants import DEG, G0_M_S2, KT_M_S
from .aircraft import Aircraft, FuelBookkeeping, isa_density_kg_m3
from .atmosphere import (
    fl_to_m,
    isa_pressure_hpa_from_fl,
    mach_to_tas_m_s,
    speed_of_sound_m_s,
)
from .geodesy import rhumb_rates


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
    aircraft: Aircraft = Aircraft()
    bookkeeping: FuelBookkeeping = FuelBookkeeping()
    glide_descent: str = "paper"  # "paper" | "best-glide"
    glide_duration_s: float = 540.0  # the "paper" descent reaches the sea this long after t7

    # ------------------------------------------------------------------------------- air data
    def air(self, t_s, lat_deg, lon_deg, speed, fl, weather):
        """(u_ms, v_ms, T_k, tas_m_s, rho_kg_m3) at a point of the cruise."""
        p_hpa = isa_pressure_hpa_from_fl(fl)
        u, v, t_k = weather.uvt(t_s, p_hpa, lat_deg, lon_deg)
        if self.speed_mode == "mach":
            tas = mach_to_tas_m_s(speed, self.aircraft.tas_temperature_k(fl, t_k))
        else:
            tas = speed * KT_M_S + 0.0 * t_k
        rho = self.aircraft.density_kg_m3(p_hpa * 100.0, fl, t_k)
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
        """The state at the radar fix (both backends): its fuel from the paper's bookkeeping, which depends on the
        cruise FL (the climbs of the manoeuvres before the radar fix end at it)."""
        ttt, tk, speed, fl = p
        fuel = self.bookkeeping.fuel_kg(self.t_radar_s, fl)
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
        mass = self.aircraft.mass_kg(fuel_t)
        dfuel = -self.aircraft.cruise_fuel_flow_kg_s(mass, tas, rho, load) / 1000.0
        return dlat, dlon, dtrack, dfuel

    def flight_data(self, t_s, x, p, weather) -> dict:
        """Derived quantities at a state (for reports): GS, TAS, heading, Mach, fuel flow, air temperature."""
        lat, lon, track, fuel_t = x
        ttt, tk, speed, fl = p
        u, v, t_k, tas, rho = self.air(t_s, lat, lon, speed, fl, weather)
        gs, heading = self.wind_triangle(tas, track, u, v)
        mass = self.aircraft.mass_kg(fuel_t)
        return {
            "gs_m_s": gs,
            "tas_m_s": tas,
            "heading_deg": heading,
            "mach": tas / speed_of_sound_m_s(t_k),
            "wind_u_m_s": u,
            "wind_v_m_s": v,
            "air_temperature_k": t_k,
            "fuel_flow_kg_h": self.aircraft.cruise_fuel_flow_kg_s(mass, tas, rho) * 3600.0,
            "ve_m_s": gs * ops.sin(track * DEG),
            "vn_m_s": gs * ops.cos(track * DEG),
        }

    # ----------------------------------------------------------------------------------- glide
    def glide_rates(self, t_s, g, q, weather):
        """Glide derivatives (deg/s, deg/s, m/s, m/s); ``q = (heading0_deg, turn_rate_deg_s, mass_kg, t_start_s,
        sink_m_s)`` (``sink_m_s`` is used by the ``"paper"`` descent only)."""
        lat, lon, h, _ = g
        heading0, turn_rate, mass, t_start, sink = q
        heading = heading0 + turn_rate * (t_s - t_start)
        hc = ops.fmax(h, 0.0)
        tas = self.aircraft.glide_tas_m_s(mass, isa_density_kg_m3(hc))
        p_hpa = isa_pressure_hpa_from_fl(hc / 30.48)
        u, v, _ = weather.uvt(t_s, p_hpa, lat, lon)
        ve = tas * ops.sin(heading * DEG) + u
        vn = tas * ops.cos(heading * DEG) + v
        dlat, dlon = rhumb_rates(lat, hc, ve, vn)
        dh = -sink if self.glide_descent == "paper" else -tas / self.aircraft.best_glide_ratio()
        return dlat, dlon, dh, ops.sqrt(ve * ve + vn * vn)
