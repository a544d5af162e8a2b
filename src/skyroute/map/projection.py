"""Local metric projection of a map: WGS84 (lon, lat) <-> local (x, y) [m].

Every map is planned in a flat local frame centred on the map: an azimuthal
equidistant projection (PROJ ``aeqd``) on the WGS84 ellipsoid, with x pointing
east and y pointing north, in metres. Distances measured from the centre are
exact; distances between two points within 5 km of the centre are within
0.001 % of the geodesic distance (the scale error across the radial direction
grows as ``c^2 / 6`` with ``c`` the angular distance from the centre), far
inside the 0.1 % this project asks for.

Axis order is an explicit choice: every array holds (lon, lat) or (x, y)
columns, in that order (pyproj ``always_xy=True``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyproj
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_xy

__all__ = ["LocalProjection"]

_KIND = "aeqd"


@dataclass(frozen=True)
class LocalProjection:
    """Azimuthal equidistant projection centred on a map, in metres.

    Build it with :meth:`from_center`; the two pyproj transformers are created
    once and reused for every array call. Instances are immutable, hashable,
    compare by their centre, pickle by their centre, and serialise to a small
    dict (:meth:`to_dict` / :meth:`from_dict`) or a PROJ string
    (:attr:`proj_string`).

    Parameters
    ----------
    lon_0, lat_0
        Centre of the projection, WGS84 longitude and latitude [degrees]. The
        centre maps to local (0, 0).

    Examples
    --------
    >>> proj = LocalProjection.from_center(24.9441, 60.1717)
    >>> proj.to_local([24.9441, 60.1717]).round(6).tolist()
    [0.0, 0.0]
    >>> x, y = proj.to_local([24.9441, 60.1807])     # 0.009 degrees north
    >>> round(float(x), 3), round(float(y), 1)
    (0.0, 1002.7)
    >>> LocalProjection.from_dict(proj.to_dict()) == proj
    True
    """

    lon_0: float
    lat_0: float
    _forward: pyproj.Transformer = field(init=False, repr=False, compare=False)
    _inverse: pyproj.Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        problems = []
        for name, value, limit in (("lon_0", self.lon_0, 180.0), ("lat_0", self.lat_0, 90.0)):
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                problems.append(f"{name} must be a number, got {value!r}")
            elif not (math.isfinite(value) and -limit <= value <= limit):
                problems.append(f"{name} must be in [-{limit:g}, {limit:g}] degrees, got {value!r}")
        if problems:
            raise InvalidInputError("invalid projection centre", problems=problems)
        object.__setattr__(self, "lon_0", float(self.lon_0))
        object.__setattr__(self, "lat_0", float(self.lat_0))
        crs = pyproj.CRS.from_proj4(self.proj_string)
        geographic = pyproj.CRS.from_epsg(4326)
        object.__setattr__(self, "_forward", pyproj.Transformer.from_crs(geographic, crs, always_xy=True))
        object.__setattr__(self, "_inverse", pyproj.Transformer.from_crs(crs, geographic, always_xy=True))

    # -- construction ---------------------------------------------------------
    @classmethod
    def from_center(cls, lon: float, lat: float) -> LocalProjection:
        """The projection centred on (``lon``, ``lat``) [degrees, WGS84].

        Raises
        ------
        InvalidInputError
            If ``lon`` is not in [-180, 180] or ``lat`` not in [-90, 90].
        """
        return cls(lon, lat)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LocalProjection:
        """Rebuild a projection saved with :meth:`to_dict`.

        Raises
        ------
        InvalidInputError
            If ``data`` is not a mapping with ``kind == "aeqd"`` and numeric
            ``lon_0`` and ``lat_0``.
        """
        if not isinstance(data, Mapping):
            raise InvalidInputError(f"a saved projection must be a mapping, got {data!r}")
        kind = data.get("kind", _KIND)
        if kind != _KIND:
            raise InvalidInputError(f"projection kind must be {_KIND!r}, got {kind!r}")
        missing = [k for k in ("lon_0", "lat_0") if k not in data]
        if missing:
            raise InvalidInputError(f"a saved projection needs {missing}, got keys {sorted(data)}")
        return cls(data["lon_0"], data["lat_0"])

    def to_dict(self) -> dict[str, Any]:
        """A small JSON-serialisable description (kind, centre, datum, PROJ string)."""
        return {
            "kind": _KIND,
            "lon_0": self.lon_0,
            "lat_0": self.lat_0,
            "datum": "WGS84",
            "units": "m",
            "proj": self.proj_string,
        }

    def __reduce__(self) -> tuple[Any, tuple[float, float]]:
        return (type(self), (self.lon_0, self.lat_0))

    # -- properties -----------------------------------------------------------
    @property
    def proj_string(self) -> str:
        """The PROJ definition of the local CRS."""
        return (
            f"+proj=aeqd +lat_0={self.lat_0!r} +lon_0={self.lon_0!r} +x_0=0 +y_0=0 "
            "+datum=WGS84 +units=m +no_defs +type=crs"
        )

    @property
    def crs(self) -> pyproj.CRS:
        """The local CRS as a :class:`pyproj.CRS`."""
        return pyproj.CRS.from_proj4(self.proj_string)

    @property
    def center(self) -> tuple[float, float]:
        """(lon, lat) of the centre [degrees, WGS84]."""
        return (self.lon_0, self.lat_0)

    # -- arrays ---------------------------------------------------------------
    def to_local(self, lonlat: ArrayLike) -> NDArray[np.float64]:
        """Project WGS84 (lon, lat) [degrees] to local (x east, y north) [m].

        Parameters
        ----------
        lonlat
            An (N, 2) array of (lon, lat), or a single (2,) point.

        Returns
        -------
        numpy.ndarray
            (N, 2) or (2,) local coordinates [m], matching the input's shape.

        Raises
        ------
        InvalidInputError
            If the shape is wrong, a value is not finite, or a longitude is
            outside [-180, 180] or a latitude outside [-90, 90].
        """
        arr, single = as_xy(lonlat, "lonlat")
        bad = (np.abs(arr[:, 0]) > 180.0) | (np.abs(arr[:, 1]) > 90.0)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InvalidInputError(
                f"lonlat must hold (lon, lat) with lon in [-180, 180] and lat in [-90, 90]; "
                f"row {row} is {arr[row].tolist()!r}"
            )
        out = self.forward_coords(arr)
        return out[0] if single else out

    def to_lonlat(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Unproject local (x, y) [m] to WGS84 (lon, lat) [degrees].

        Parameters
        ----------
        xy
            An (N, 2) array of local coordinates [m], or a single (2,) point.

        Returns
        -------
        numpy.ndarray
            (N, 2) or (2,) (lon, lat) [degrees], matching the input's shape.
        """
        arr, single = as_xy(xy, "xy")
        out = self.inverse_coords(arr)
        return out[0] if single else out

    def forward_coords(self, lonlat: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 2) lon/lat [degrees] to (N, 2) local [m], without validation.

        This is the form :func:`shapely.transform` takes, for projecting whole
        geometry arrays at once.
        """
        if len(lonlat) == 0:
            return np.empty((0, 2))
        x, y = self._forward.transform(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([x, y])

    def inverse_coords(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 2) local [m] to (N, 2) lon/lat [degrees], without validation."""
        if len(xy) == 0:
            return np.empty((0, 2))
        lon, lat = self._inverse.transform(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])

    def project_geometries(self, geometries: Any, *, inverse: bool = False) -> Any:
        """Project shapely geometries (one, or an array) between lon/lat and local metres.

        Parameters
        ----------
        geometries
            A shapely geometry or an array of them, in WGS84 (lon, lat)
            [degrees] (or in local metres with ``inverse=True``). Z values are
            dropped.
        inverse
            Project from local metres back to lon/lat.

        Returns
        -------
        shapely.Geometry or numpy.ndarray
            The projected geometries, same shape as the input.
        """
        func = self.inverse_coords if inverse else self.forward_coords
        return shapely.transform(geometries, func, include_z=False)

    def __repr__(self) -> str:
        return f"LocalProjection.from_center({self.lon_0!r}, {self.lat_0!r})"
