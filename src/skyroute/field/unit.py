"""Risk field units (paper Section II-B, Table I).

A unit is one restriction of the risk field: a geometry in the field's local
metric coordinates [m] with its own 2x2 symmetric positive-definite repulsion
matrix ``A`` [m^2]. Supported geometry kinds:

- ``Point``; ``LineString`` (a chain of the paper's Line units); ``Polygon``
  (outer ring plus holes; zero repulsion inside the filled area, holes count as
  outside); ``Rectangle`` (two opposite corners, axis-aligned, as in the
  authors' own RGeoJSON files);
- ``MultiPoint``, ``MultiLineString``, ``MultiPolygon`` and
  ``GeometryCollection``: the paper's *Collection*, in which the sub-unit with
  the smallest Mahalanobis distance decides.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError

__all__ = ["UNIT_KINDS", "Unit", "influence_radius", "validate_repulsion"]

UNIT_KINDS = (
    "Point",
    "LineString",
    "Polygon",
    "Rectangle",
    "MultiPoint",
    "MultiLineString",
    "MultiPolygon",
    "GeometryCollection",
)


def validate_repulsion(value: ArrayLike, *, what: str = "repulsion") -> NDArray[np.float64]:
    """Return ``value`` as a read-only 2x2 SPD float array, or raise.

    A scalar ``a`` means the isotropic matrix ``a I``.

    Raises
    ------
    InvalidInputError
        If the matrix is not 2x2, not finite, not symmetric or not positive definite.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{what} must be a 2x2 matrix of numbers, got {value!r}") from exc
    if arr.ndim == 0:
        arr = float(arr) * np.eye(2)
    if arr.shape != (2, 2):
        raise InvalidInputError(f"{what} must be a 2x2 matrix, got shape {arr.shape} ({value!r})")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{what} must be finite, got {value!r}")
    if not math.isclose(arr[0, 1], arr[1, 0], rel_tol=1e-9, abs_tol=1e-12):
        raise InvalidInputError(f"{what} must be symmetric, got {value!r}")
    a, b, c = arr[0, 0], arr[0, 1], arr[1, 1]
    if not (a > 0 and a * c - b * b > 0):
        raise InvalidInputError(f"{what} must be positive definite, got {value!r}")
    arr[1, 0] = arr[0, 1]
    arr.setflags(write=False)
    return arr


def influence_radius(repulsion: NDArray[np.float64], tolerance: float) -> float:
    """Euclidean distance [m] beyond which a unit's risk is below ``tolerance``.

    Because ``d~^2 = xbar^T A^-1 xbar >= |xbar|^2 / lambda_max(A)``, every point
    farther than ``sqrt(lambda_max(A) * ln(1/tolerance))`` from the unit's
    geometry has ``sigma = exp(-d~^2) < tolerance``. ``tolerance = 0`` gives an
    infinite radius.
    """
    if tolerance <= 0:
        return math.inf
    if tolerance >= 1:
        return 0.0
    lam_max = float(np.linalg.eigvalsh(repulsion)[-1])
    return math.sqrt(lam_max * math.log(1.0 / tolerance))


@dataclass(frozen=True, eq=False)
class Unit:
    """One risk field unit.

    Parameters
    ----------
    geometry
        A shapely geometry in the field's local metric coordinates [m]. For a
        ``Rectangle`` unit it is the axis-aligned box polygon.
    repulsion
        The repulsion matrix ``A`` [m^2] (2x2 SPD; a scalar means ``a I``).
    kind
        One of :data:`UNIT_KINDS`; defaults to the geometry's type.
    properties
        Free-form properties (kept read-only).
    """

    geometry: shapely.Geometry
    repulsion: NDArray[np.float64]
    kind: str = ""
    properties: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.geometry, shapely.Geometry):
            raise InvalidInputError(f"geometry must be a shapely geometry, got {self.geometry!r}")
        if self.geometry.is_empty:
            raise InvalidInputError("geometry must not be empty")
        object.__setattr__(self, "repulsion", validate_repulsion(self.repulsion))
        kind = self.kind or self.geometry.geom_type
        if kind not in UNIT_KINDS:
            raise InvalidInputError(f"unit kind must be one of {UNIT_KINDS}, got {kind!r}")
        if kind == "Rectangle" and self.geometry.geom_type != "Polygon":
            raise InvalidInputError(
                f"a Rectangle unit needs a Polygon geometry, got {self.geometry.geom_type}"
            )
        if kind != "Rectangle" and kind != self.geometry.geom_type:
            raise InvalidInputError(
                f"unit kind {kind!r} does not match geometry type {self.geometry.geom_type!r}"
            )
        coords = shapely.get_coordinates(self.geometry)
        if not np.all(np.isfinite(coords)):
            raise InvalidInputError("geometry coordinates must be finite")
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "properties", MappingProxyType(dict(self.properties)))

    @classmethod
    def rectangle(
        cls,
        corner1: tuple[float, float],
        corner2: tuple[float, float],
        repulsion: ArrayLike,
        *,
        properties: Mapping[str, Any] | None = None,
    ) -> Unit:
        """An axis-aligned Rectangle unit from two opposite corners [m]."""
        (x1, y1), (x2, y2) = corner1, corner2
        if x1 == x2 or y1 == y2:
            raise InvalidInputError(
                f"Rectangle corners must differ in x and y, got {corner1!r} and {corner2!r}"
            )
        box = shapely.box(min(x1, x2), min(y1, y2), max(x1, x2), max(y1, y2))
        return cls(box, np.asarray(repulsion, dtype=float), "Rectangle", properties or {})

    @property
    def inverse_repulsion(self) -> NDArray[np.float64]:
        """``A^-1`` [1/m^2]."""
        return np.asarray(np.linalg.inv(self.repulsion), dtype=np.float64)

    def __repr__(self) -> str:
        a = self.repulsion
        return (
            f"Unit(kind={self.kind!r}, bounds={tuple(round(v, 3) for v in self.geometry.bounds)}, "
            f"A=[[{a[0, 0]:g}, {a[0, 1]:g}], [{a[1, 0]:g}, {a[1, 1]:g}]])"
        )
