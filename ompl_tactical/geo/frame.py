"""The output frame: the input cloud's own coordinates, units and CRS.

Every stage works in a local metric frame (:class:`~ompl_tactical.pointcloud.PointCloud`):
``local = (native - offset) * unit_scale``. Outputs go back to the input's frame
(``native = local / unit_scale + offset``) and, where the cloud declared one, carry its CRS:
the OGC WKT of a LAS file's WKT VLR, else the EPSG code of its GeoTIFF keys
(ProjectedCSTypeGeoKey 3072, GeographicTypeGeoKey 2048). Reading the CRS needs no library;
identifying it as an EPSG code and transforming to WGS84 (for GPX) need pyproj
(``pip install 'ompl_tactical[geo]'``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import OutputError
from ..pointcloud.units import UNIT_NAMES, US_SURVEY_FOOT_M

__all__ = ["OutputFrame", "crs_of_las_header", "unit_symbol", "GEO_EXTRA"]

#: What to install for the georeferenced outputs that need a library.
GEO_EXTRA = "pip install 'ompl_tactical[geo]'"

PROJECTED_CS_KEY = 3072
GEOGRAPHIC_TYPE_KEY = 2048
USER_DEFINED = 32767


def crs_of_las_header(header) -> str | None:
    """The CRS a laspy header declares, as OGC WKT or ``"EPSG:<code>"``, or None."""
    if header is None:
        return None
    for vlr in list(header.vlrs) + list(getattr(header, "evlrs", None) or []):
        if type(vlr).__name__ == "WktCoordinateSystemVlr":
            wkt = vlr.string if isinstance(vlr.string, str) else vlr.string.decode(errors="replace")
            wkt = wkt.strip("\x00 \n")
            if wkt:
                return wkt
    for vlr in header.vlrs:
        if type(vlr).__name__ == "GeoKeyDirectoryVlr":
            keys = {k.id: k for k in vlr.geo_keys}
            for key_id in (PROJECTED_CS_KEY, GEOGRAPHIC_TYPE_KEY):
                key = keys.get(key_id)
                if key is not None and key.tiff_tag_location == 0 and 0 < int(key.value_offset) < USER_DEFINED:
                    return f"EPSG:{int(key.value_offset)}"
    return None


def unit_symbol(unit_scale: float) -> str:
    """A short name of a linear unit given in metres per unit: ``m``, ``ft``, ``US ft`` or ``x m``."""
    if unit_scale == 1.0:
        return "m"
    if unit_scale == UNIT_NAMES["ft"]:
        return "ft"
    if unit_scale == US_SURVEY_FOOT_M:
        return "US ft"
    return f"{unit_scale:g} m"


@dataclass(frozen=True, eq=False)
class OutputFrame:
    """The frame outputs are written in: ``native = local / unit_scale + offset``, with the CRS.

    Attributes
    ----------
    offset : (3,) float64, native units
    unit_scale : float, metres per native unit
    crs : str or None — OGC WKT or ``"EPSG:<code>"``; None when the input declared none
        (the built-in world, a PLY file): outputs are then in a local engineering frame.
    source : str — where the cloud came from
    """

    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    unit_scale: float = 1.0
    crs: str | None = None
    source: str = "<memory>"

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", np.asarray(self.offset, np.float64).reshape(3))

    @classmethod
    def of_cloud(cls, cloud) -> OutputFrame:
        """The frame of a :class:`~ompl_tactical.pointcloud.PointCloud` (its CRS from its LAS header)."""
        return cls(cloud.offset, cloud.unit_scale, crs_of_las_header(cloud.las_header), cloud.source)

    @property
    def unit(self) -> str:
        return unit_symbol(self.unit_scale)

    @property
    def is_local(self) -> bool:
        """True when native and local coordinates are the same numbers (metres, no offset)."""
        return self.unit_scale == 1.0 and not np.any(self.offset)

    def to_native(self, local: np.ndarray) -> np.ndarray:
        """(N, 2|3) local metres -> the input's frame and units."""
        local = np.asarray(local, np.float64)
        k = local.shape[-1]
        return local / self.unit_scale + self.offset[:k]

    def to_local(self, native: np.ndarray) -> np.ndarray:
        """(N, 2|3) input-frame coordinates -> local metres."""
        native = np.asarray(native, np.float64)
        k = native.shape[-1]
        return (native - self.offset[:k]) * self.unit_scale

    from_native = to_local  # PointCloud's name for it

    # -- what needs pyproj --------------------------------------------------------------
    def pyproj_crs(self):
        """The CRS as a ``pyproj.CRS``; :class:`OutputError` when there is none or pyproj is missing."""
        if self.crs is None:
            raise OutputError(f"{self.source} declares no CRS: its outputs are in a local frame")
        try:
            import pyproj
        except ImportError:
            raise OutputError(f"georeferencing needs pyproj: {GEO_EXTRA}") from None
        try:
            return pyproj.CRS.from_user_input(self.crs)
        except pyproj.exceptions.CRSError as exc:
            raise OutputError(f"the CRS declared by {self.source} is not understood by PROJ ({exc})") from None

    def epsg(self) -> int | None:
        """The CRS's EPSG code when PROJ identifies one (with confidence >= 70 %), else None."""
        if self.crs is None:
            return None
        if self.crs.upper().startswith("EPSG:"):
            return int(self.crs.split(":")[1])
        try:
            return self.pyproj_crs().to_epsg(min_confidence=70)
        except OutputError:
            return None

    def crs_name(self) -> str | None:
        """A readable name of the CRS (PROJ's, else the WKT's first quoted name), or None."""
        if self.crs is None:
            return None
        try:
            return self.pyproj_crs().name
        except OutputError:
            head = self.crs.split('"')
            return head[1] if len(head) > 2 else self.crs

    def to_wgs84(self, native: np.ndarray) -> np.ndarray:
        """(N, 2|3) input-frame coordinates -> (N, 2) longitude, latitude in degrees (EPSG:4326)."""
        import pyproj

        transformer = pyproj.Transformer.from_crs(self.pyproj_crs(), "EPSG:4326", always_xy=True)
        native = np.asarray(native, np.float64)
        lon, lat = transformer.transform(native[:, 0], native[:, 1])
        out = np.column_stack([lon, lat])
        if not np.isfinite(out).all():
            raise OutputError(f"PROJ could not transform the coordinates of {self.source} to WGS84 "
                              "(outside the CRS's area of use?)")
        return out
