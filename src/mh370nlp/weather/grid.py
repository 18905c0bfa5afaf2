"""Gridded winds and temperature: one interpolant, two backends.

A weather file (CF NetCDF, or GRIB through cfgrib) holds u, v (m/s) and T (K) on isobaric surfaces.  It is
read once, checked at the boundary (names, units, coordinate order, NaNs) and normalised to arrays on the
axes (time, pressure, latitude, longitude), all ascending.  Interpolation is multilinear in
(t, ln p, lat, lon) -- linear in log-pressure because geopotential height, and so the ISA flight level, is
close to linear in ln p -- or, with ``method="smooth"``, a C2 tensor-product cubic B-spline on the same axes.

Units throughout: time in s after 2014-03-07T00:00Z (:mod:`mh370nlp.timebase`), pressure in hPa, latitude
and longitude in degrees, wind in m/s, temperature in K.

Nothing extrapolates silently.  Numeric evaluation applies the grid's ``out_of_domain`` policy ("raise" or
"clamp" with a :class:`WeatherDomainWarning`).  Symbolic (CasADi) evaluation always clamps each input to the
grid box, since an NLP cannot raise mid-iteration; check the solved trajectory with
:meth:`WeatherGrid.check_domain` afterwards.
"""

from __future__ import annotations

import hashlib
import importlib
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import xarray as xr
from scipy.interpolate import RegularGridInterpolator, make_interp_spline

from ..core import ops
from ..core.errors import DataFileError, WeatherDomainError
from ..core.timebase import datetime64_to_seconds, format_utc
from ..models.atmosphere import isa_pressure_hpa_from_fl

METHODS = ("linear", "smooth")
POLICIES = ("raise", "clamp")
AXES = ("time", "pressure", "latitude", "longitude")
_AXIS_UNIT = {"time": "s", "pressure": "hPa", "latitude": "deg", "longitude": "deg"}

# Names tried in order; the first present wins.  cfgrib/GFS and ERA5 first, then common alternates.
_VAR_NAMES = {
    "u": ("u", "ugrd", "ua", "uwnd", "UGRD"),
    "v": ("v", "vgrd", "va", "vwnd", "VGRD"),
    "t": ("t", "tmp", "ta", "air", "TMP", "temperature"),
}
_VAR_STANDARD_NAME = {"u": "eastward_wind", "v": "northward_wind", "t": "air_temperature"}
# valid_time before time: in cfgrib output "time" is the reference time and "valid_time" = time + step.
_COORD_NAMES = {
    "time": ("valid_time", "time"),
    "pressure": ("isobaricInhPa", "pressure_level", "level", "plev", "pressure", "lev", "isobaricInPa"),
    "latitude": ("latitude", "lat"),
    "longitude": ("longitude", "lon"),
}
_COORD_STANDARD_NAME = {
    "time": "time",
    "pressure": "air_pressure",
    "latitude": "latitude",
    "longitude": "longitude",
}

# Unit spellings, compared after lower-casing and removing blanks.
_WIND_UNITS = {"ms-1", "ms**-1", "ms^-1", "m/s", "m.s-1", "m.s**-1", "ms⁻¹", "meter/second", "metre/second"}
_WIND_UNITS |= {"meters/second", "metres/second", "meterspersecond", "metrespersecond"}
_KELVIN_UNITS = {"k", "kelvin", "degk", "deg_k", "degrees_kelvin"}
_CELSIUS_UNITS = {"degc", "c", "°c", "deg_c", "celsius", "degree_celsius", "degrees_celsius", "degreesc"}
_HPA_UNITS = {"hpa", "mbar", "millibar", "millibars", "mb"}
_PA_UNITS = {"pa", "pascal", "pascals"}
_UNITLESS_PRESSURE = {"isobaricInhPa": "hpa", "pressure_level": "hpa", "isobaricInPa": "pa"}
ZERO_C_K = 273.15  # 0 degC in K

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
_GRIB_SUFFIXES = {".grib", ".grb", ".grib1", ".grib2", ".grb2"}
# cfgrib options.  indexpath="" stops cfgrib writing an .idx file next to the data (shared data is read-only in
# CI).  By default cfgrib makes reference time and step two dimensions, so a file mixing analyses and
# forecasts (GDAS 3-hourly: 00Z+0h, 00Z+3h, 06Z+0h, ...) gets a 2-D valid_time with NaN holes; make
# valid_time the one time dimension instead, keeping time and step as coordinates along it.  As extra
# coordinates cfgrib also refuses two messages for one valid time with different reference times.
_CFGRIB_KWARGS = {
    "indexpath": "",
    "time_dims": ("valid_time",),
    "extra_coords": {"time": "valid_time", "step": "valid_time"},
}


class WeatherDomainWarning(UserWarning):
    """Points outside the weather grid were clamped to its edge (policy ``out_of_domain="clamp"``)."""


# ----------------------------------------------------------------------------------------------- reading


def open_weather(path: str | Path, *, method: str = "linear", out_of_domain: str = "raise") -> WeatherGrid:
    """Open a weather file and return its checked, normalised :class:`WeatherGrid`.

    ``path``: CF NetCDF (netCDF4 or HDF5 flavour) or GRIB (needs the optional ``cfgrib``).  Variables u, v
    (m/s) and t (K, or degC converted) on pressure (hPa or Pa), latitude, longitude (degrees) and time.
    ``method``: "linear" (multilinear in t, ln p, lat, lon) or "smooth" (C2 cubic B-spline on the same axes).
    ``out_of_domain``: "raise" (:class:`~mh370nlp.errors.WeatherDomainError`) or "clamp" (with a
    :class:`WeatherDomainWarning`) for numeric evaluation outside the grid.

    Every fault of the file raises :class:`~mh370nlp.errors.DataFileError` naming the file.
    """
    path = Path(path)
    _check_options(method, out_of_domain)
    digest = _sha256(path)
    ds = _read_dataset(path)
    return WeatherGrid.from_dataset(ds, path=path, sha256=digest, method=method, out_of_domain=out_of_domain)


def _check_options(method: str, out_of_domain: str) -> None:
    if method not in METHODS:
        raise ValueError(f"weather method must be one of {METHODS}, not {method!r}")
    if out_of_domain not in POLICIES:
        raise ValueError(f"weather out_of_domain must be one of {POLICIES}, not {out_of_domain!r}")


def _sha256(path: Path) -> str:
    if not path.exists():
        raise DataFileError(path, "file not found")
    if not path.is_file():
        raise DataFileError(path, "not a file")
    h = hashlib.sha256()
    try:
        with path.open("rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except OSError as exc:
        raise DataFileError(path, f"cannot read: {exc.strerror or exc}") from None
    return h.hexdigest()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _importable(module: str) -> bool:
    try:
        importlib.import_module(module)
    except Exception:  # a broken optional backend (e.g. a missing shared library) counts as absent
        return False
    return True


def _read_dataset(path: Path) -> xr.Dataset:
    """Read the whole file into memory (weather grids are small) and close it."""
    with path.open("rb") as f:
        head = f.read(1024)
    if head.startswith(b"GRIB") or (path.suffix.lower() in _GRIB_SUFFIXES and b"GRIB" in head):
        try:
            importlib.import_module("cfgrib")
        except Exception as exc:  # cfgrib also fails to import when the ecCodes library is missing
            raise DataFileError(
                path, f"reading GRIB needs cfgrib ({_first_line(exc)}): pip install mh370nlp[grib]"
            ) from None
        engines = [("cfgrib", dict(_CFGRIB_KWARGS))]
    elif head.startswith(_HDF5_MAGIC):
        # h5netcdf reads through h5py (or pyfive); it alone is not enough.
        candidates = [("netcdf4", ("netCDF4",)), ("h5netcdf", ("h5netcdf", "h5py"))]
        engines = [(e, None) for e, mods in candidates if all(_importable(m) for m in mods)]
    elif head.startswith(b"CDF"):
        engines = [(e, None) for e, m in (("netcdf4", "netCDF4"), ("scipy", "scipy.io")) if _importable(m)]
    else:
        raise DataFileError(path, "not a NetCDF or GRIB file (unrecognised file signature)")
    if not engines:
        raise DataFileError(path, "no NetCDF engine installed: pip install netCDF4 or h5netcdf")
    engine, kwargs = engines[0]
    try:
        with xr.open_dataset(path, engine=engine, backend_kwargs=kwargs) as ds:
            return ds.load()
    except Exception as exc:
        if engine == "cfgrib" and "cannot be indexed by dimension 'valid_time'" in str(exc):
            raise DataFileError(path, _duplicate_valid_time(str(exc))) from None
        raise DataFileError(path, f"cannot read with engine {engine}: {_first_line(exc)}") from None


def _duplicate_valid_time(cfgrib_message: str) -> str:
    """Our message for cfgrib's refusal of two reference times for one valid time."""
    text = " ".join(cfgrib_message.split())  # cfgrib's message spans lines; the values are on the second
    # cfgrib gives the times in s since 1970.
    m = re.search(r"two 'time' distinct values \((-?\d+), (-?\d+)\) for 'valid_time' value (-?\d+)", text)
    if m is None:
        detail = f"cfgrib: {text}"
    else:
        t_ref1, t_ref2, t_valid = (str(np.datetime64(int(x), "s")) + "Z" for x in m.groups())
        detail = f"valid time {t_valid} from reference times {t_ref1} and {t_ref2}"
    return f"GRIB messages from different forecasts share a valid time ({detail}); keep one per valid time"


def _units(da: xr.DataArray) -> str | None:
    u = da.attrs.get("units")
    return None if u is None else str(u)


def _unit_key(units: str) -> str:
    return "".join(units.split()).lower()


def _find_var(ds: xr.Dataset, key: str, path: Path) -> str:
    for name in _VAR_NAMES[key]:
        if name in ds.data_vars:
            return name
    for name, da in ds.data_vars.items():
        if da.attrs.get("standard_name") == _VAR_STANDARD_NAME[key]:
            return str(name)
    names = ", ".join(_VAR_NAMES[key])
    raise DataFileError(path, f"no variable for {_VAR_STANDARD_NAME[key]} (looked for {names} or its standard_name)")


def _find_coord(ds: xr.Dataset, axis: str, path: Path) -> str:
    for name in _COORD_NAMES[axis]:
        if name in ds.variables:
            return name
    for name, da in ds.variables.items():
        if da.attrs.get("standard_name") == _COORD_STANDARD_NAME[axis] and name not in ds.data_vars:
            return str(name)
    names = ", ".join(_COORD_NAMES[axis])
    raise DataFileError(path, f"no {axis} coordinate (looked for {names})")


def _check_axis(values: np.ndarray, axis: str, name: str, path: Path, *, min_size: int) -> None:
    if values.size < min_size:
        raise DataFileError(path, f"{axis} coordinate '{name}' has {values.size} value(s); need {min_size}")
    if not np.all(np.isfinite(values)):
        raise DataFileError(path, f"{axis} coordinate '{name}' has non-finite values")
    d = np.diff(values)
    if np.any(d == 0.0):
        dup = values[1:][d == 0.0][0]
        raise DataFileError(path, f"{axis} coordinate '{name}' has duplicate value {dup:g}")
    if not (np.all(d > 0.0) or np.all(d < 0.0)):
        raise DataFileError(path, f"{axis} coordinate '{name}' is not monotonic")


def _normalise(ds: xr.Dataset, path: Path) -> dict[str, Any]:
    """Arrays on ascending (time, pressure, lat, lon) axes in s, hPa, deg, m/s, K; plus notes on conversions."""
    notes: list[str] = []
    var = {key: _find_var(ds, key, path) for key in ("u", "v", "t")}
    coord = {axis: _find_coord(ds, axis, path) for axis in AXES}

    # Squeeze singleton dimensions (ERA5 "number", "expver"), but keep a 1-long time axis.
    keep = {ds[c].dims[0] for c in coord.values() if ds[c].ndim == 1}
    drop = [d for d, n in ds.sizes.items() if n == 1 and d not in keep]
    if drop:
        ds = ds.squeeze(dim=drop)
    for axis, name in coord.items():
        if ds[name].ndim == 0 and axis == "time":
            # A single analysis (e.g. one cfgrib message set) carries time as a scalar coordinate.
            ds = ds.expand_dims(name)
        elif ds[name].ndim != 1:
            raise DataFileError(path, f"{axis} coordinate '{name}' has dims {ds[name].dims}; need one dimension")
    dims = {axis: ds[name].dims[0] for axis, name in coord.items()}
    if len(set(dims.values())) != 4:
        raise DataFileError(path, f"coordinates share dimensions: {dims}")

    axes: dict[str, np.ndarray] = {}
    tc = ds[coord["time"]]
    if not np.issubdtype(tc.dtype, np.datetime64):
        raise DataFileError(path, f"time coordinate '{coord['time']}' is not a date-time (dtype {tc.dtype})")
    axes["time"] = datetime64_to_seconds(tc.values)
    for axis in ("pressure", "latitude", "longitude"):
        c = ds[coord[axis]]
        if not np.issubdtype(c.dtype, np.number):
            raise DataFileError(path, f"{axis} coordinate '{coord[axis]}' is not numeric (dtype {c.dtype})")
        axes[axis] = np.asarray(c.values, dtype=float)

    p_units = _units(ds[coord["pressure"]])
    p_key = _unit_key(p_units) if p_units is not None else _UNITLESS_PRESSURE.get(coord["pressure"])
    if p_key in _PA_UNITS:
        axes["pressure"] = axes["pressure"] / 100.0
        notes.append(f"pressure '{coord['pressure']}' converted from Pa to hPa")
    elif p_key not in _HPA_UNITS:
        fault = "has no units attribute" if p_units is None else f"has unknown units {p_units!r}"
        raise DataFileError(path, f"pressure coordinate '{coord['pressure']}' {fault} (need hPa or Pa)")
    for axis in ("latitude", "longitude"):
        u = _units(ds[coord[axis]])
        if u is not None and not _unit_key(u).startswith(("deg", "°")):
            raise DataFileError(path, f"{axis} coordinate '{coord[axis]}' has units {u!r}; need degrees")

    for axis in AXES:
        _check_axis(axes[axis], axis, coord[axis], path, min_size=1 if axis == "time" else 2)
    if np.any(np.abs(axes["latitude"]) > 90.0):
        raise DataFileError(path, f"latitude coordinate '{coord['latitude']}' has values beyond +-90 deg")
    if np.any(axes["pressure"] <= 0.0):
        raise DataFileError(path, f"pressure coordinate '{coord['pressure']}' has non-positive values")

    order = [dims[a] for a in AXES]
    fields: dict[str, np.ndarray] = {}
    for key, name in var.items():
        da = ds[name]
        missing = [d for d in order if d not in da.dims]
        if missing:
            raise DataFileError(path, f"variable '{name}' lacks dimension(s) {', '.join(missing)}")
        extra = [d for d in da.dims if d not in order]
        if extra:
            d = extra[0]
            raise DataFileError(path, f"variable '{name}' has an extra dimension '{d}' of size {da.sizes[d]}")
        if not np.issubdtype(da.dtype, np.number):
            raise DataFileError(path, f"variable '{name}' is not numeric (dtype {da.dtype})")
        values = np.asarray(da.transpose(*order).values, dtype=float)
        n_bad = int(np.count_nonzero(~np.isfinite(values)))
        if n_bad:
            raise DataFileError(path, f"variable '{name}' has {n_bad} NaN/non-finite value(s) of {values.size}")
        units = _units(da)
        ukey = None if units is None else _unit_key(units)
        if key in ("u", "v"):
            if ukey not in _WIND_UNITS:
                fault = "has no units attribute" if units is None else f"has units {units!r}"
                raise DataFileError(path, f"wind variable '{name}' {fault}; need m s-1")
        elif ukey in _CELSIUS_UNITS:
            values = values + ZERO_C_K
            notes.append(f"temperature '{name}' converted from {units} to K")
        elif ukey not in _KELVIN_UNITS:
            fault = "has no units attribute" if units is None else f"has units {units!r}"
            raise DataFileError(path, f"temperature variable '{name}' {fault}; need K or degC")
        fields[key] = values
    if np.any(fields["t"] <= 0.0):
        raise DataFileError(path, f"temperature variable '{var['t']}' has values <= 0 K")

    # Sort every axis ascending (GFS/ERA5 store latitude north to south and pressure top-down or bottom-up).
    for i, axis in enumerate(AXES):
        idx = np.argsort(axes[axis])
        if np.any(idx != np.arange(idx.size)):
            axes[axis] = axes[axis][idx]
            for key in fields:
                fields[key] = np.take(fields[key], idx, axis=i)
            if idx[0] != 0:
                notes.append(f"{axis} sorted ascending")
    return {
        "times_s": axes["time"],
        "pressures_hpa": axes["pressure"],
        "lats_deg": axes["latitude"],
        "lons_deg": axes["longitude"],
        "u_ms": fields["u"],
        "v_ms": fields["v"],
        "t_k": fields["t"],
        "notes": tuple(notes),
    }


def _frozen(a: Any) -> np.ndarray:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


# ----------------------------------------------------------------------------------------------- the grid


@dataclass(frozen=True, eq=False, repr=False)
class WeatherGrid:
    """Winds and temperature on a regular (time, pressure, latitude, longitude) grid, all axes ascending.

    Attributes (read-only): ``path``; ``sha256`` (hex digest of the file bytes); ``times_s`` (s after
    2014-03-07T00Z); ``pressures_hpa`` (hPa); ``lats_deg``, ``lons_deg`` (deg); ``u_ms``, ``v_ms`` (m/s) and
    ``t_k`` (K) of shape (time, pressure, lat, lon); ``method`` ("linear" or "smooth"); ``out_of_domain``
    ("raise" or "clamp"); ``notes`` (conversions applied on reading); ``winds_off`` (see :meth:`without_wind`).
    """

    path: Path
    sha256: str
    times_s: np.ndarray
    pressures_hpa: np.ndarray
    lats_deg: np.ndarray
    lons_deg: np.ndarray
    u_ms: np.ndarray
    v_ms: np.ndarray
    t_k: np.ndarray
    method: str = "linear"
    out_of_domain: str = "raise"
    notes: tuple[str, ...] = ()
    winds_off: bool = False
    # Interpolants and the dataset view, built on first use; shared by copies that differ only in policy.
    _cache: dict = field(default_factory=dict, init=False, compare=False)

    def __post_init__(self) -> None:
        _check_options(self.method, self.out_of_domain)
        set_ = object.__setattr__  # frozen: normalise the fields once, here
        set_(self, "path", Path(self.path))
        for name in ("times_s", "pressures_hpa", "lats_deg", "lons_deg", "u_ms", "v_ms", "t_k"):
            set_(self, name, _frozen(getattr(self, name)))
        set_(self, "notes", tuple(self.notes))
        shape = self.shape
        for name in ("u_ms", "v_ms", "t_k"):
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, grid is {shape}")
        for name, x in zip(AXES, self._axes_values(), strict=True):
            if x.ndim != 1 or x.size < (1 if name == "time" else 2) or np.any(np.diff(x) <= 0.0):
                raise ValueError(f"{name} axis must be 1-D and strictly ascending")

    @classmethod
    def from_dataset(
        cls,
        ds: xr.Dataset,
        *,
        path: str | Path = "<dataset>",
        sha256: str = "",
        method: str = "linear",
        out_of_domain: str = "raise",
    ) -> WeatherGrid:
        """Check and normalise an in-memory :class:`xarray.Dataset` as :func:`open_weather` does a file.

        ``path`` only labels messages; faults raise :class:`~mh370nlp.errors.DataFileError` with it.
        """
        path = Path(path)
        return cls(path=path, sha256=sha256, method=method, out_of_domain=out_of_domain, **_normalise(ds, path))

    # --- description

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(n_time, n_pressure, n_lat, n_lon)."""
        return (self.times_s.size, self.pressures_hpa.size, self.lats_deg.size, self.lons_deg.size)

    def _axes_values(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (self.times_s, self.pressures_hpa, self.lats_deg, self.lons_deg)

    def __repr__(self) -> str:
        nt, npr, nla, nlo = self.shape
        t0, t1 = (format_utc(t, ms=False) for t in (self.times_s[0], self.times_s[-1]))
        extra = ", winds off" if self.winds_off else ""
        return (
            f"WeatherGrid({self.path.name!r}, {nt} times x {npr} levels x {nla} lat x {nlo} lon, "
            f"time {t0}..{t1}, {self.pressures_hpa[0]:g}..{self.pressures_hpa[-1]:g} hPa, "
            f"lat {self.lats_deg[0]:g}..{self.lats_deg[-1]:g} deg, "
            f"lon {self.lons_deg[0]:g}..{self.lons_deg[-1]:g} deg, "
            f"method={self.method}, out_of_domain={self.out_of_domain}{extra})"
        )

    @property
    def dataset(self) -> xr.Dataset:
        """The grid as an :class:`xarray.Dataset`: u, v (m s-1), t (K) on (time, pressure [hPa], latitude,
        longitude), with a ``time_s`` coordinate in s after 2014-03-07T00Z."""
        if "dataset" not in self._cache:
            epoch = np.datetime64("2014-03-07T00:00:00", "ns")
            times = epoch + np.round(self.times_s * 1e9).astype("int64").astype("timedelta64[ns]")
            dims = AXES
            self._cache["dataset"] = xr.Dataset(
                {
                    "u": (dims, self.u_ms, {"units": "m s-1", "standard_name": "eastward_wind"}),
                    "v": (dims, self.v_ms, {"units": "m s-1", "standard_name": "northward_wind"}),
                    "t": (dims, self.t_k, {"units": "K", "standard_name": "air_temperature"}),
                },
                coords={
                    "time": ("time", times),
                    "time_s": ("time", self.times_s, {"units": "s since 2014-03-07T00:00:00Z"}),
                    "pressure": ("pressure", self.pressures_hpa, {"units": "hPa"}),
                    "latitude": ("latitude", self.lats_deg, {"units": "degrees_north"}),
                    "longitude": ("longitude", self.lons_deg, {"units": "degrees_east"}),
                },
                attrs={"source": str(self.path), "sha256": self.sha256, "method": self.method},
            )
        return self._cache["dataset"]

    # --- copies

    def with_policy(self, out_of_domain: str) -> WeatherGrid:
        """A copy with another out-of-domain policy ("raise" or "clamp"); interpolants are shared."""
        new = replace(self, out_of_domain=out_of_domain)
        object.__setattr__(new, "_cache", self._cache)  # the interpolants do not depend on the policy
        return new

    def without_wind(self) -> WeatherGrid:
        """A copy whose u and v are zero everywhere, temperature kept (for "winds switched off" runs)."""
        zero = np.zeros(self.shape)
        return replace(self, u_ms=zero, v_ms=zero, winds_off=True)

    # --- domain

    def check_domain(self, t_s: Any, p_hpa: Any, lat_deg: Any, lon_deg: Any) -> None:
        """Apply the out-of-domain policy to numeric points (s, hPa, deg, deg; broadcast) without
        interpolating: return None if all lie inside, else raise :class:`WeatherDomainError` ("raise") or
        warn with :class:`WeatherDomainWarning` ("clamp")."""
        self._apply_policy(t_s, p_hpa, lat_deg, lon_deg, stacklevel=3)

    def _apply_policy(self, t_s, p_hpa, lat_deg, lon_deg, *, stacklevel: int) -> list[np.ndarray]:
        """Broadcast the points, enforce the policy and return them clipped to the grid box."""
        pts = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (t_s, p_hpa, lat_deg, lon_deg)))
        n = pts[0].size
        clipped, outside = [], []
        any_bad = np.zeros(pts[0].shape, dtype=bool)
        for axis, x, grid in zip(AXES, pts, self._axes_values(), strict=True):
            lo, hi = float(grid[0]), float(grid[-1])
            # Rounding-level excursions (1e-9 of the axis scale) are not "outside": clip them quietly.
            tol = 1e-9 * max(1.0, abs(lo), abs(hi))
            excess = np.maximum(lo - x, x - hi)
            bad = excess > tol
            if np.any(bad):
                worst = np.flatnonzero(bad)[np.argmax(excess[bad])]
                outside.append((axis, int(np.count_nonzero(bad)), float(x.flat[worst]), lo, hi))
                any_bad |= bad
            clipped.append(np.clip(x, lo, hi))
        if not outside:
            return clipped
        name = self.path.name
        if self.out_of_domain == "raise":
            axis, k, value, lo, hi = outside[0]
            msg = f"weather {name}: {_describe(axis, value)} outside grid [{lo:g}, {hi:g}] {_AXIS_UNIT[axis]}"
            if n > 1:
                msg += f" ({k} of {n} points)"
            if len(outside) > 1:
                msg += "; also outside in " + ", ".join(o[0] for o in outside[1:])
            err = WeatherDomainError(msg)
            err.axis, err.value, err.bounds = axis, value, (lo, hi)
            raise err
        per_axis = ", ".join(f"{o[0]}: {o[1]}" for o in outside)
        warnings.warn(
            f"weather {name}: clamped {int(np.count_nonzero(any_bad))} of {n} points to the grid edge ({per_axis})",
            WeatherDomainWarning,
            stacklevel=stacklevel,
        )
        return clipped

    # --- evaluation

    def uvt(self, t_s: Any, p_hpa: Any, lat_deg: Any, lon_deg: Any) -> tuple[Any, Any, Any]:
        """Wind east (m/s), wind north (m/s) and air temperature (K) at time ``t_s`` (s after
        2014-03-07T00Z), pressure ``p_hpa`` (hPa), ``lat_deg``, ``lon_deg`` (deg).

        NumPy inputs broadcast and give arrays, with the out-of-domain policy applied.  CasADi SX/MX scalars
        give symbolic expressions, each input clamped to the grid box.
        """
        return self._uvt(t_s, p_hpa, lat_deg, lon_deg, stacklevel=4)

    def uvt_fl(self, t_s: Any, fl: Any, lat_deg: Any, lon_deg: Any) -> tuple[Any, Any, Any]:
        """As :meth:`uvt`, at flight level ``fl`` (hundreds of ft of ISA pressure altitude)."""
        return self._uvt(t_s, isa_pressure_hpa_from_fl(fl), lat_deg, lon_deg, stacklevel=4)

    def _uvt(self, t_s, p_hpa, lat_deg, lon_deg, *, stacklevel: int):
        # stacklevel: frames from the warnings.warn call up to the user's line.
        if ops.is_symbolic(t_s, p_hpa, lat_deg, lon_deg):
            if not any(isinstance(a, (ca.SX, ca.MX)) for a in (t_s, p_hpa, lat_deg, lon_deg)):
                # Numeric CasADi (DM) inputs: still numbers, so the policy applies.
                dm = [np.asarray(ca.DM(a).full()) for a in (t_s, p_hpa, lat_deg, lon_deg)]
                self._apply_policy(*dm, stacklevel=stacklevel)
            u, v, t = self.casadi_function()(t_s, p_hpa, lat_deg, lon_deg)
            return u, v, t
        pts = self._apply_policy(t_s, p_hpa, lat_deg, lon_deg, stacklevel=stacklevel)
        return self._eval_numeric(pts)

    def casadi_function(self) -> ca.Function:
        """``weather(t_s, p_hpa, lat_deg, lon_deg) -> (u_ms, v_ms, t_k)`` with scalar inputs, each clamped to
        the grid box (no extrapolation).  Built once per grid and cached."""
        if "function" not in self._cache:
            self._cache["function"] = self._build_function()
        return self._cache["function"]

    def _interpolation_axes(self) -> list[np.ndarray]:
        # A single analysis has no time axis to interpolate along (its time is enforced by the policy).
        axes = [np.log(self.pressures_hpa), self.lats_deg, self.lons_deg]
        return ([self.times_s] if self.times_s.size > 1 else []) + axes

    def _stacked_values(self) -> np.ndarray:
        """(3, *grid) values on the interpolation axes: u, v, T first."""
        v = np.stack([self.u_ms, self.v_ms, self.t_k])
        return v if self.times_s.size > 1 else v[:, 0]

    def _build_function(self) -> ca.Function:
        axes = self._interpolation_axes()
        values = self._stacked_values()
        if self.method == "linear":
            # CasADi wants the values flattened with the output index fastest, then axis 0, 1, ... ('F' order).
            lookup = ca.interpolant("weather_table", "linear", [list(a) for a in axes], values.ravel(order="F"))
        else:
            lookup = _bspline_lookup(axes, values)
        names = ["t_s", "p_hpa", "lat_deg", "lon_deg"]
        sym = [ca.SX.sym(n) for n in names]
        # Clamp every input: casadi interpolants extrapolate linearly outside the grid.
        t, p, lat, lon = (ca.fmin(ca.fmax(x, g[0]), g[-1]) for x, g in zip(sym, self._axes_values(), strict=True))
        args = ([t] if self.times_s.size > 1 else []) + [ca.log(p), lat, lon]
        out = lookup(ca.vertcat(*args))
        return ca.Function("weather", sym, [out[0], out[1], out[2]], names, ["u_ms", "v_ms", "t_k"])

    def _eval_numeric(self, pts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        shape = pts[0].shape
        flat = np.stack([x.ravel() for x in pts])
        # A NaN input gives NaN out, as NumPy does; the clamp (C fmax/fmin) would map it to the grid edge.
        ok = ~np.any(np.isnan(flat), axis=0)
        out = np.full((3, flat.shape[1]), np.nan)
        if np.any(ok):
            out[:, ok] = self._interpolate(flat[:, ok])
        return out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape)

    def _interpolate(self, pts: np.ndarray) -> np.ndarray:
        """(3, n) values at (4, n) points inside the grid box (t s, p hPa, lat deg, lon deg)."""
        if self.method == "smooth":
            # The very same CasADi function as the symbolic side, evaluated on 1 x n rows (CasADi maps it).
            res = self.casadi_function()(*(ca.DM(x.reshape(1, -1)) for x in pts))
            return np.vstack([np.asarray(r.full()) for r in res])
        if "rgi" not in self._cache:
            # Points arrive clipped to the box, so out-of-bounds here would be a bug: let scipy raise.
            self._cache["rgi"] = RegularGridInterpolator(
                tuple(self._interpolation_axes()), np.moveaxis(self._stacked_values(), 0, -1), bounds_error=True
            )
        cols = [np.log(pts[1]), pts[2], pts[3]]
        if self.times_s.size > 1:
            cols.insert(0, pts[0])
        return self._cache["rgi"](np.stack(cols, axis=-1)).T


def _describe(axis: str, value: float) -> str:
    if axis == "time":
        return f"time {value:.0f} s ({format_utc(value, ms=False)})"
    return f"{axis} {value:.2f} {_AXIS_UNIT[axis]}"


def _bspline_lookup(axes: list[np.ndarray], values: np.ndarray) -> ca.Function:
    """Tensor-product not-a-knot cubic B-spline through every node, as a CasADi function of the stacked axes.

    This is the spline ``ca.interpolant(..., "bspline", ...)`` fits, but ``ca.interpolant`` solves one large
    sparse system for all coefficients (minutes for the shipped 29k-node grid).  The tensor-product
    structure lets us fit axis by axis with 1-D solves (milliseconds) and hand the coefficients to
    ``ca.Function.bspline``.
    """
    coeffs, knots, degree = values, [], []
    for ax, grid in enumerate(axes):
        k = min(3, grid.size - 1)  # an axis with fewer than 4 nodes gets the highest degree it supports
        spline = make_interp_spline(grid, coeffs, k=k, axis=ax + 1)
        coeffs = np.moveaxis(spline.c, 0, ax + 1)
        knots.append([float(x) for x in spline.t])
        degree.append(k)
    spline_fn = ca.Function.bspline("weather_spline", knots, coeffs.ravel(order="F").tolist(), degree, 3, {})
    # The BSpline node has no SX evaluation; an MX wrapper that is never inlined becomes a call node in SX.
    x = ca.MX.sym("x", len(axes))
    return ca.Function("weather_table", [x], [spline_fn(x)], {"never_inline": True})
