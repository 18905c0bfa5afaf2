"""Weather grid: reading, normalisation, interpolation (NumPy and CasADi) and the out-of-domain policy.

Independent references: the file's own node values, ``xarray.Dataset.interp`` (scipy) in log-pressure, and
CasADi's own ``ca.interpolant(..., "bspline")`` on a small sub-grid.
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import xarray as xr

from mh370nlp.core.errors import WeatherDomainError
from mh370nlp.core.timebase import datetime64_to_seconds
from mh370nlp.models.atmosphere import isa_pressure_hpa_from_fl
from mh370nlp.weather import WeatherDomainWarning, WeatherGrid, open_weather

from .conftest import WEATHER_NC as GDAS

if not GDAS.exists():  # a missing data set is a failure, not a skip: CI must see it
    raise RuntimeError(f"shipped weather file not found at {GDAS}")


@pytest.fixture(scope="module")
def grid() -> WeatherGrid:
    return open_weather(GDAS)


@pytest.fixture(scope="module")
def smooth() -> WeatherGrid:
    return open_weather(GDAS, method="smooth")


@pytest.fixture(scope="module")
def raw() -> xr.Dataset:
    with xr.open_dataset(GDAS) as ds:
        return ds.load()


def interior_points(grid: WeatherGrid, n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Uniform random points strictly inside the grid box: s, hPa (uniform in ln p), deg, deg."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(grid.times_s[0], grid.times_s[-1], n)
    p = np.exp(rng.uniform(np.log(grid.pressures_hpa[0]), np.log(grid.pressures_hpa[-1]), n))
    lat = rng.uniform(grid.lats_deg[0], grid.lats_deg[-1], n)
    lon = rng.uniform(grid.lons_deg[0], grid.lons_deg[-1], n)
    return t, p, lat, lon


def casadi_rows(fn: ca.Function, *pts: np.ndarray) -> tuple[np.ndarray, ...]:
    """Evaluate a scalar-input CasADi function on 1 x n rows (CasADi maps it over the columns)."""
    out = fn(*(ca.DM(np.asarray(x, dtype=float).reshape(1, -1)) for x in pts))
    return tuple(np.asarray(o.full()).ravel() for o in out)


def symbolic_function(grid: WeatherGrid) -> ca.Function:
    """A function built from ``grid.uvt`` on SX symbols (the path an NLP takes)."""
    x = [ca.SX.sym(n) for n in ("t", "p", "lat", "lon")]
    return ca.Function("f", x, list(grid.uvt(*x)))


def all_nodes(grid: WeatherGrid) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    idx = np.meshgrid(*(np.arange(n) for n in grid.shape), indexing="ij")
    axes = (grid.times_s, grid.pressures_hpa, grid.lats_deg, grid.lons_deg)
    pts = tuple(a[i].ravel() for a, i in zip(axes, idx, strict=True))
    return pts, (grid.u_ms.ravel(), grid.v_ms.ravel(), grid.t_k.ravel())


def write_variant(ds: xr.Dataset, path: Path) -> Path:
    ds.to_netcdf(path)
    return path


# ----------------------------------------------------------------------------------------------- facts


def test_shipped_grid_facts(grid):
    assert grid.shape == (4, 5, 56, 26)
    np.testing.assert_array_equal(grid.times_s, [64800.0, 75600.0, 86400.0, 97200.0])
    np.testing.assert_array_equal(grid.pressures_hpa, [150.0, 200.0, 250.0, 300.0, 350.0])
    np.testing.assert_array_equal(grid.lats_deg, np.arange(-40.0, 15.5, 1.0))
    np.testing.assert_array_equal(grid.lons_deg, np.arange(80.0, 105.5, 1.0))
    assert grid.u_ms.shape == grid.v_ms.shape == grid.t_k.shape == (4, 5, 56, 26)
    assert grid.sha256 == hashlib.sha256(GDAS.read_bytes()).hexdigest()
    assert grid.path == GDAS
    # Upper-air temperatures between 150 and 350 hPa in the tropics/subtropics: roughly 200-250 K.
    assert 190.0 < grid.t_k.min() < grid.t_k.max() < 260.0


def test_arrays_follow_file_after_sorting(grid, raw):
    # File order: latitude 15 -> -40, pressure 350 -> 150; the grid is ascending on both.
    u = raw["u"].sel(time="2014-03-08T00:00", isobaricInhPa=250.0, latitude=-20.0, longitude=95.0).item()
    t = raw["t"].sel(time="2014-03-07T21:00", isobaricInhPa=350.0, latitude=15.0, longitude=80.0).item()
    assert grid.u_ms[2, 2, 20, 15] == u
    assert grid.t_k[1, 4, 55, 0] == t
    assert grid.notes == ("pressure sorted ascending", "latitude sorted ascending")


def test_grid_is_read_only(grid):
    with pytest.raises(AttributeError):
        grid.method = "smooth"
    with pytest.raises(ValueError):
        grid.u_ms[0, 0, 0, 0] = 1.0


def test_repr_names_file_shape_and_ranges(grid):
    r = repr(grid)
    assert r.startswith("WeatherGrid('gdas1_20140307T18_20140308T03.nc'")
    for part in ("4 times x 5 levels x 56 lat x 26 lon", "2014-03-07T18:00:00Z..2014-03-08T03:00:00Z"):
        assert part in r
    for part in ("150..350 hPa", "lat -40..15 deg", "lon 80..105 deg", "method=linear", "out_of_domain=raise"):
        assert part in r
    assert "\n" not in r


def test_dataset_view(grid, raw):
    ds = grid.dataset
    assert ds["u"].dims == ("time", "pressure", "latitude", "longitude")
    assert ds["u"].attrs["units"] == "m s-1" and ds["t"].attrs["units"] == "K"
    np.testing.assert_array_equal(ds["time"].values, raw["time"].values)
    np.testing.assert_array_equal(ds["time_s"].values, grid.times_s)
    np.testing.assert_array_equal(ds["v"].values, grid.v_ms)
    back = raw.sortby(["latitude", "isobaricInhPa"])
    np.testing.assert_array_equal(ds["t"].values, back["t"].values)


# ----------------------------------------------------------------------------------------------- nodes


def test_numpy_linear_reproduces_every_node(grid):
    pts, ref = all_nodes(grid)
    got = grid.uvt(*pts)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_array_equal(g, r)


def test_casadi_linear_reproduces_nodes_incl_corners(grid):
    pts, ref = all_nodes(grid)
    rng = np.random.default_rng(1)
    pick = rng.choice(pts[0].size, 3000, replace=False)
    nt, npr, nla, nlo = grid.shape
    corners = [
        np.ravel_multi_index((i, j, k, m), grid.shape)
        for i in (0, nt - 1)
        for j in (0, npr - 1)
        for k in (0, nla - 1)
        for m in (0, nlo - 1)
    ]
    pick = np.concatenate([corners, pick])
    got = casadi_rows(grid.casadi_function(), *(x[pick] for x in pts))
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_array_equal(g, r[pick])
    # Corners through SX and MX expressions too, the way an NLP sees them.
    for sym in (ca.SX, ca.MX):
        x = [sym.sym(n) for n in ("t", "p", "lat", "lon")]
        f = ca.Function("f", x, list(grid.uvt(*x)))
        got = casadi_rows(f, *(x[corners] for x in pts))
        for g, r in zip(got, ref, strict=True):
            np.testing.assert_array_equal(g, r[corners])


# ----------------------------------------------------------------------------------------------- between nodes


def test_linear_matches_xarray_interp_in_log_pressure(grid, raw):
    # Independent reference: scipy via xarray, on the file as shipped (descending lat and pressure).
    ref_ds = raw.assign_coords(
        lnp=("isobaricInhPa", np.log(raw["isobaricInhPa"].values)),
        time_s=("time", datetime64_to_seconds(raw["time"].values)),
    ).swap_dims(isobaricInhPa="lnp", time="time_s")
    t, p, lat, lon = interior_points(grid, 600, seed=2)
    # Half the times exactly between analyses (e.g. 19:30Z), the other half random.
    t[:300] = grid.times_s[:-1].repeat(100) + 5400.0
    ref = ref_ds.interp(
        time_s=xr.DataArray(t, dims="pt"),
        lnp=xr.DataArray(np.log(p), dims="pt"),
        latitude=xr.DataArray(lat, dims="pt"),
        longitude=xr.DataArray(lon, dims="pt"),
        method="linear",
    )
    u, v, tk = grid.uvt(t, p, lat, lon)
    np.testing.assert_allclose(u, ref["u"].values, rtol=0, atol=1e-6)
    np.testing.assert_allclose(v, ref["v"].values, rtol=0, atol=1e-6)
    np.testing.assert_allclose(tk, ref["t"].values, rtol=0, atol=1e-6)
    # Not a trivial match: the field does vary between the points.
    assert np.ptp(u) > 10.0 and np.ptp(tk) > 10.0


def test_linear_is_linear_in_log_pressure_not_pressure(grid):
    # Halfway in ln p between 200 and 250 hPa is sqrt(200*250) hPa; the value there is the mean of the levels.
    u, _, _ = grid.uvt(75600.0, np.sqrt(200.0 * 250.0), -20.0, 95.0)
    assert u == pytest.approx(0.5 * (grid.u_ms[1, 1, 20, 15] + grid.u_ms[1, 2, 20, 15]), abs=1e-12)


def test_numpy_and_casadi_linear_agree(grid):
    pts = interior_points(grid, 2000, seed=3)
    num = grid.uvt(*pts)
    sym = casadi_rows(symbolic_function(grid), *pts)
    for a, b in zip(num, sym, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_numpy_broadcasts(grid):
    lat = np.linspace(-30.0, 10.0, 7)[:, None]
    lon = np.linspace(85.0, 100.0, 5)[None, :]
    u, v, t = grid.uvt(80000.0, 250.0, lat, lon)
    assert u.shape == v.shape == t.shape == (7, 5)
    u1, _, _ = grid.uvt(80000.0, 250.0, lat[3, 0], lon[0, 2])
    assert u[3, 2] == u1


def test_nan_input_gives_nan(grid, smooth):
    for g in (grid, smooth):
        u, v, t = g.uvt(np.array([80000.0, np.nan, 80000.0]), 250.0, np.array([-20.0, -20.0, np.nan]), 95.0)
        assert np.isfinite(u[0]) and np.all(np.isnan(u[1:])) and np.all(np.isnan(t[1:]))


def test_casadi_dm_input_is_numeric(grid):
    u, _, _ = grid.uvt(ca.DM(75600.0), 250.0, -20.0, 95.0)
    assert isinstance(u, ca.DM) and float(u) == grid.u_ms[1, 2, 20, 15]
    with pytest.raises(WeatherDomainError, match="latitude"):
        grid.uvt(ca.DM(75600.0), 250.0, -42.0, 95.0)  # DM holds numbers, so the policy applies


def test_uvt_fl_uses_isa_pressure(grid):
    fl = np.array([300.0, 340.0, 370.0])
    t, lat, lon = np.full(3, 80000.0), np.array([-10.0, -25.5, 3.2]), np.array([90.0, 93.3, 101.0])
    a = grid.uvt_fl(t, fl, lat, lon)
    b = grid.uvt(t, isa_pressure_hpa_from_fl(fl), lat, lon)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    # FL340 is 250.0 hPa in the ISA (to 0.05 hPa), so it sits on the 250 hPa analysis.
    assert isa_pressure_hpa_from_fl(340.0) == pytest.approx(250.0, abs=0.05)
    x = ca.SX.sym("fl")
    f = ca.Function("f", [x], list(grid.uvt_fl(80000.0, x, -25.5, 93.3)))
    assert [float(o) for o in f(340.0)] == pytest.approx([o[1] for o in a], abs=1e-9)


# ----------------------------------------------------------------------------------------------- smooth


def test_smooth_reproduces_nodes(smooth):
    pts, ref = all_nodes(smooth)
    got = smooth.uvt(*pts)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g, r, rtol=0, atol=1e-8)


def test_smooth_numpy_and_casadi_agree(smooth):
    pts = interior_points(smooth, 1000, seed=4)
    num = smooth.uvt(*pts)
    sym = casadi_rows(symbolic_function(smooth), *pts)
    for a, b in zip(num, sym, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_smooth_has_curvature_linear_has_none(grid, smooth):
    lat = ca.SX.sym("lat")
    pts = interior_points(grid, 50, seed=5)

    def d2u_dlat2(g: WeatherGrid) -> np.ndarray:
        u = g.uvt(pts[0][0], pts[1][0], lat, pts[3][0])[0]
        h = ca.Function("h", [lat], [ca.hessian(u, lat)[0]])
        return np.asarray(h(ca.DM(pts[2].reshape(1, -1))).full()).ravel()

    assert np.all(d2u_dlat2(grid) == 0.0)
    curv = d2u_dlat2(smooth)
    assert np.max(np.abs(curv)) > 0.01  # m/s per deg^2; the jet varies on a few-degree scale


def test_smooth_is_casadi_bspline_interpolant(raw):
    # Our axis-by-axis fit is the not-a-knot spline that ca.interpolant("bspline") fits in one big solve
    # (too slow for the whole grid); compare on a small sub-grid.
    sub = raw.isel(latitude=slice(20, 25), longitude=slice(10, 14))
    g = WeatherGrid.from_dataset(sub, path="sub.nc", method="smooth")
    axes = [g.times_s, np.log(g.pressures_hpa), g.lats_deg, g.lons_deg]
    values = np.stack([g.u_ms, g.v_ms, g.t_k]).ravel(order="F")
    ref = ca.interpolant("ref", "bspline", [list(a) for a in axes], values)
    pts = interior_points(g, 300, seed=6)
    got = g.uvt(*pts)
    want = np.asarray(ref(ca.DM(np.vstack([pts[0], np.log(pts[1]), pts[2], pts[3]]))).full())
    for k in range(3):
        np.testing.assert_allclose(got[k], want[k], rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------------------------- domain


def test_inside_points_pass_check(grid):
    assert grid.check_domain(grid.times_s, 250.0, grid.lats_deg[[0, -1, 0, -1]], grid.lons_deg[[0, 0, -1, -1]]) is None


@pytest.mark.parametrize(
    ("point", "axis", "text"),
    [
        ((75600.0, 250.0, -41.2, 95.0), "latitude", "latitude -41.20 deg outside grid [-40, 15]"),
        ((75600.0, 250.0, 16.0, 95.0), "latitude", "latitude 16.00 deg outside grid [-40, 15]"),
        ((75600.0, 250.0, 0.0, 105.5), "longitude", "longitude 105.50 deg outside grid [80, 105]"),
        ((75600.0, 400.0, 0.0, 95.0), "pressure", "pressure 400.00 hPa outside grid [150, 350]"),
        ((60000.0, 250.0, 0.0, 95.0), "time", "time 60000 s (2014-03-07T16:40:00Z) outside grid [64800, 97200]"),
    ],
)
def test_raise_policy_names_file_axis_value(grid, point, axis, text):
    with pytest.raises(WeatherDomainError) as info:
        grid.uvt(*point)
    msg = str(info.value)
    assert msg.startswith("weather gdas1_20140307T18_20140308T03.nc: ")
    assert text in msg and "\n" not in msg
    assert info.value.axis == axis
    with pytest.raises(WeatherDomainError, match=axis):
        grid.check_domain(*point)


def test_raise_reports_worst_point_and_count(grid):
    lat = np.array([-39.0, -40.5, -42.0, 0.0])
    with pytest.raises(WeatherDomainError, match=r"latitude -42.00 deg outside .* \(2 of 4 points\)"):
        grid.uvt(75600.0, 250.0, lat, 95.0)


def test_clamp_policy_warns_and_uses_edge_value(grid):
    clamp = grid.with_policy("clamp")
    assert clamp.out_of_domain == "clamp" and grid.out_of_domain == "raise"
    assert clamp.casadi_function() is grid.casadi_function()
    with pytest.warns(WeatherDomainWarning, match=r"clamped 2 of 3 points .*latitude: 2, longitude: 1") as rec:
        u, v, t = clamp.uvt(75600.0, 250.0, np.array([-41.2, -10.0, 20.0]), np.array([95.0, 95.0, 110.0]))
    assert len(rec) == 1 and "gdas1_20140307T18_20140308T03.nc" in str(rec[0].message)
    assert rec[0].filename == __file__  # the warning points at the caller
    assert u[0] == grid.u_ms[1, 2, 0, 15] and t[0] == grid.t_k[1, 2, 0, 15]  # lat -40, lon 95
    assert v[2] == grid.v_ms[1, 2, 55, 25]  # lat 15, lon 105
    with pytest.warns(WeatherDomainWarning, match="time: 1, pressure: 1"):
        assert clamp.check_domain(100000.0, 100.0, 0.0, 95.0) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        clamp.uvt(75600.0, 250.0, -40.0, 95.0)  # on the edge is inside: no warning


def test_symbolic_path_always_clamps(grid):
    f = symbolic_function(grid)
    outside = [float(o) for o in f(100000.0, 500.0, -45.0, 70.0)]
    edge = [grid.u_ms[-1, -1, 0, 0], grid.v_ms[-1, -1, 0, 0], grid.t_k[-1, -1, 0, 0]]
    assert outside == pytest.approx(edge, abs=1e-12)
    # The raw casadi interpolant would extrapolate linearly; here the gradient outside is zero.
    lat = ca.SX.sym("lat")
    g = ca.Function("g", [lat], [ca.gradient(grid.uvt(80000.0, 250.0, lat, 95.0)[0], lat)])
    assert float(g(-45.0)) == 0.0 and float(g(-20.5)) != 0.0


def test_without_wind(grid):
    calm = grid.without_wind()
    assert calm.winds_off and "winds off" in repr(calm)
    pts = interior_points(grid, 200, seed=7)
    u, v, t = calm.uvt(*pts)
    assert np.all(u == 0.0) and np.all(v == 0.0)
    np.testing.assert_array_equal(t, grid.uvt(*pts)[2])
    cu, cv, ct = casadi_rows(calm.casadi_function(), *pts)
    assert np.all(cu == 0.0) and np.all(cv == 0.0)
    np.testing.assert_allclose(ct, t, rtol=0, atol=1e-9)
    assert np.any(grid.uvt(*pts)[0] != 0.0)  # the original keeps its winds


# ----------------------------------------------------------------------------------------------- other layouts


@pytest.fixture(scope="module")
def probe(grid):
    return interior_points(grid, 300, seed=8)


def assert_same_values(a: WeatherGrid, b: WeatherGrid, pts) -> None:
    for x, y in zip(a.uvt(*pts), b.uvt(*pts), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


def test_cfgrib_layout_uses_valid_time(tmp_path, raw, grid, probe):
    # cfgrib: "time" is the reference time, "step" the lead, "valid_time" = time + step is what counts.
    ref = raw["time"].values - np.timedelta64(3, "h")
    g_ds = raw.assign_coords(time=ref, step=np.timedelta64(3, "h"), valid_time=("time", raw["time"].values))
    g = open_weather(write_variant(g_ds, tmp_path / "cfgrib.nc"))
    np.testing.assert_array_equal(g.times_s, grid.times_s)
    assert_same_values(g, grid, probe)


def test_era5_naming(tmp_path, raw, grid, probe):
    era5 = raw.rename(isobaricInhPa="pressure_level", time="valid_time")
    era5 = era5.expand_dims(number=[0]).expand_dims(expver=["0001"])  # CDS singleton dims
    g = open_weather(write_variant(era5, tmp_path / "era5.nc"))
    assert g.shape == grid.shape
    assert_same_values(g, grid, probe)


def test_alternate_names_and_pa(tmp_path, raw, grid, probe):
    alt = raw.rename(isobaricInhPa="plev", latitude="lat", longitude="lon")
    alt = alt.assign_coords(plev=alt["plev"] * 100.0)
    alt["plev"].attrs["units"] = "Pa"
    g = open_weather(write_variant(alt, tmp_path / "alt.nc"))
    np.testing.assert_array_equal(g.pressures_hpa, grid.pressures_hpa)
    assert "pressure 'plev' converted from Pa to hPa" in g.notes
    assert_same_values(g, grid, probe)


def test_transposed_and_reordered_axes(tmp_path, raw, grid, probe):
    # Dimensions in another order, latitude ascending, longitude descending, pressure ascending.
    v = raw.transpose("longitude", "latitude", "time", "isobaricInhPa")
    v = v.sortby("latitude").sortby("longitude", ascending=False).sortby("isobaricInhPa", ascending=True)
    g = open_weather(write_variant(v, tmp_path / "transposed.nc"))
    assert_same_values(g, grid, probe)
    np.testing.assert_array_equal(g.u_ms, grid.u_ms)


def test_celsius_temperature_converted(tmp_path, raw, grid, probe):
    c = raw.copy()
    c["t"] = raw["t"].astype("float64") - 273.15
    c["t"].attrs["units"] = "degC"
    g = open_weather(write_variant(c, tmp_path / "celsius.nc"))
    np.testing.assert_allclose(g.uvt(*probe)[2], grid.uvt(*probe)[2], rtol=0, atol=1e-9)
    assert "temperature 't' converted from degC to K" in g.notes


@pytest.mark.parametrize("units", ["m s**-1", "m/s", "m s-1"])
def test_wind_unit_spellings(tmp_path, raw, units):
    d = raw.copy()
    for name in ("u", "v"):
        d[name].attrs["units"] = units
    assert open_weather(write_variant(d, tmp_path / "w.nc")).shape == (4, 5, 56, 26)


def test_single_time_step(tmp_path, raw, grid):
    one = write_variant(raw.isel(time=[1]), tmp_path / "one.nc")
    scalar = write_variant(raw.isel(time=1), tmp_path / "scalar.nc")  # time as a scalar coordinate
    for path in (one, scalar):
        g = open_weather(path)
        np.testing.assert_array_equal(g.times_s, [75600.0])
        pts = interior_points(grid, 100, seed=9)[1:]
        for a, b in zip(g.uvt(75600.0, *pts), grid.uvt(75600.0, *pts), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        sym = casadi_rows(g.casadi_function(), np.full(100, 75600.0), *pts)
        np.testing.assert_allclose(sym[0], grid.uvt(75600.0, *pts)[0], rtol=0, atol=1e-9)
        with pytest.raises(WeatherDomainError, match=r"time 75660 s .* outside grid \[75600, 75600\]"):
            g.uvt(75660.0, 250.0, 0.0, 95.0)
    assert open_weather(one, method="smooth").uvt(75600.0, 250.0, -20.0, 95.0)[0] == pytest.approx(
        grid.u_ms[1, 2, 20, 15], abs=1e-9
    )
