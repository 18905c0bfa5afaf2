"""Winds and temperature from a gridded analysis: reading, checking, interpolating (NumPy and CasADi).

:func:`open_weather` reads a file into a :class:`WeatherGrid`; :meth:`WeatherGrid.uvt` evaluates it.
"""

from .grid import WeatherDomainWarning, WeatherGrid
from .reading import open_weather

__all__ = ["WeatherDomainWarning", "WeatherGrid", "open_weather"]
