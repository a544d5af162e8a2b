"""Risk field units (paper Section II-B, Table I).

A unit is one restriction of the risk field: a geometry in the field's local
metric coordinates [m] with its own 2x2 symmetric positive-definite repulsion
matrix ``A`` [m^2]. Supported geometry kinds:

- ``Point``; ``LineString`` (a chain of the paper's Line units); ``Polygon``
  (outer ring plus holes; zero repulsion inside the filled area, holes count as
  outside); ``Rectangle`` (two opposite corners, axis-aligned, as in the
  authors' own RGeoJSON files); ``Ellipse`` (centre ``c`` and shape matrix ``S``:
  the filled region ``||S^-1 (x - c)|| <= 1``, as in the authors' files);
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
from skyroute.common.validate import as_point

__all__ = ["ELLIPSE_SIDES", "UNIT_KINDS", "Unit", "influence_radius", "validate_repulsion", "validate_shape"]

UNIT_KINDS = (
    "Point",
    "LineString",
    "Polygon",
    "Rectangle",
    "Ellipse",
    "MultiPoint",
    "MultiLineString",
    "MultiPolygon",
    "GeometryCollection",
)


def _matrix_2x2(value: ArrayLike, what: str) -> NDArray[np.float64]:
    """``value`` as a finite 2x2 float array (a scalar ``s`` means ``s I``), or raise."""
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
    return arr


def validate_repulsion(value: ArrayLike, *, what: str = "repulsion") -> NDArray[np.float64]:
    """Return ``value`` as a read-only 2x2 SPD float array, or raise.

    A scalar ``a`` means the isotropic matrix ``a I``.

    Raises
    ------
    InvalidInputError
        If the matrix is not 2x2, not finite, not symmetric or not positive definite.
    """
    arr = _matrix_2x2(value, what)
    if not math.isclose(arr[0, 1], arr[1, 0], rel_tol=1e-9, abs_tol=1e-12):
        raise InvalidInputError(f"{what} must be symmetric, got {value!r}")
    a, b, c = arr[0, 0], arr[0, 1], arr[1, 1]
    if not (a > 0 and a * c - b * b > 0):
        raise InvalidInputError(f"{what} must be positive definite, got {value!r}")
    arr[1, 0] = arr[0, 1]
    arr.setflags(write=False)
    return arr


ELLIPSE_SIDES = 64
"""Sides of the polygon that stands for an Ellipse unit in shapely-based checks.

The polygon circumscribes the ellipse (it contains it, and is at most
``1 / cos(pi / 64) - 1 = 0.12 %`` larger along any ray from the centre), so a
shapely collision or clearance check against it is conservative; the risk field
and the decomposition use the exact ellipse."""


def validate_shape(value: ArrayLike, *, what: str = "shape") -> NDArray[np.float64]:
    """Return ``value`` as a read-only invertible 2x2 float array, or raise.

    The shape matrix ``S`` of an Ellipse unit maps the unit disk onto the
    ellipse (centred at the origin): the filled region is ``||S^-1 (x - c)|| <= 1``.
    Any invertible matrix is accepted (it need not be symmetric); a scalar ``s``
    means ``s I`` (a circle of radius ``s`` [m]).

    Raises
    ------
    InvalidInputError
        If the matrix is not 2x2, not finite, or singular (condition number
        above 1e12).
    """
    arr = _matrix_2x2(value, what)
    sv = np.linalg.svd(arr, compute_uv=False)
    if not (sv[-1] > 0 and sv[0] <= 1e12 * sv[-1]):
        raise InvalidInputError(
            f"{what} must be an invertible matrix (a non-degenerate ellipse), got {value!r}"
        )
    arr.setflags(write=False)
    return arr


def _ellipse_polygon(center: tuple[float, float], shape: NDArray[np.float64]) -> shapely.Polygon:
    """The :data:`ELLIPSE_SIDES`-gon circumscribing the ellipse ``c + S * disk``."""
    theta = np.arange(ELLIPSE_SIDES) * (2.0 * math.pi / ELLIPSE_SIDES)
    r = 1.0 / math.cos(math.pi / ELLIPSE_SIDES)
    disk = r * np.vstack([np.cos(theta), np.sin(theta)])
    pts = (shape @ disk).T + np.asarray(center, dtype=np.float64)
    return shapely.Polygon(pts)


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
    center, shape
        For an ``Ellipse`` unit only (build it with :meth:`ellipse`): the centre
        ``c`` [m] and the shape matrix ``S`` [m] of the filled region
        ``||S^-1 (x - c)|| <= 1``. Its ``geometry`` is then the polygon
        circumscribing the ellipse (see :data:`ELLIPSE_SIDES`), used by
        shapely-based checks; the field uses the exact ellipse. ``None`` for
        every other kind.

    Notes
    -----
    Repulsion vector of an Ellipse unit (the authors' RGeoJSON dialect): zero
    inside the ellipse, and outside the radial offset from its boundary,
    ``xbar = (x - c) (1 - 1 / ||S^-1 (x - c)||)``: the vector from the point
    where the ray from the centre through ``x`` leaves the ellipse. It is the
    nearest-point vector only for a circle.
    """

    geometry: shapely.Geometry
    repulsion: NDArray[np.float64]
    kind: str = ""
    properties: Mapping[str, Any] = field(default_factory=dict)
    center: tuple[float, float] | None = None
    shape: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.geometry, shapely.Geometry):
            raise InvalidInputError(f"geometry must be a shapely geometry, got {self.geometry!r}")
        if self.geometry.is_empty:
            raise InvalidInputError("geometry must not be empty")
        object.__setattr__(self, "repulsion", validate_repulsion(self.repulsion))
        kind = self.kind or self.geometry.geom_type
        if kind not in UNIT_KINDS:
            raise InvalidInputError(f"unit kind must be one of {UNIT_KINDS}, got {kind!r}")
        if kind in ("Rectangle", "Ellipse") and self.geometry.geom_type != "Polygon":
            raise InvalidInputError(f"a {kind} unit needs a Polygon geometry, got {self.geometry.geom_type}")
        if kind == "Ellipse":
            if self.center is None or self.shape is None:
                raise InvalidInputError("an Ellipse unit needs a center and a shape (use Unit.ellipse)")
            c = as_point(self.center, "Ellipse center")
            center = (float(c[0]), float(c[1]))
            shape = validate_shape(self.shape)
            object.__setattr__(self, "center", center)
            object.__setattr__(self, "shape", shape)
            # the geometry is derived from (center, shape), whatever was passed
            object.__setattr__(self, "geometry", _ellipse_polygon(center, shape))  # type: ignore[arg-type]
        elif self.center is not None or self.shape is not None:
            raise InvalidInputError(f"center and shape are for Ellipse units only, not {kind!r}")
        if kind not in ("Rectangle", "Ellipse") and kind != self.geometry.geom_type:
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

    @classmethod
    def ellipse(
        cls,
        center: tuple[float, float],
        shape: ArrayLike,
        repulsion: ArrayLike,
        *,
        properties: Mapping[str, Any] | None = None,
    ) -> Unit:
        """An Ellipse unit: the filled region ``||S^-1 (x - c)|| <= 1`` [m].

        Parameters
        ----------
        center
            The centre ``c`` (x, y) [m].
        shape
            The shape matrix ``S`` [m] (invertible 2x2; a scalar ``s`` is a circle
            of radius ``s``), which maps the unit disk onto the ellipse.
        repulsion
            The repulsion matrix ``A`` [m^2].
        properties
            Free-form properties.

        Examples
        --------
        >>> from skyroute import RiskField, Unit
        >>> field = RiskField([Unit.ellipse((0.0, 0.0), [[2.0, 0.0], [0.0, 1.0]], 1.0)])
        >>> float(field.risk([1.9, 0.0]))           # inside: risk 1
        1.0
        >>> round(float(field.risk([3.0, 0.0])), 6)  # 1 m beyond the tip: exp(-1)
        0.367879
        """
        shape_arr = validate_shape(shape)
        c = as_point(center, "Ellipse center")
        cxy = (float(c[0]), float(c[1]))
        return cls(
            _ellipse_polygon(cxy, shape_arr),
            np.asarray(repulsion, dtype=float),
            "Ellipse",
            properties or {},
            center=cxy,
            shape=shape_arr,
        )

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
