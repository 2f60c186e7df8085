"""Linear units: names accepted on the command line and those declared in LAS files.

LAS files declare their CRS either as an OGC WKT VLR (``UNIT["foot",0.3048]``) or as
GeoTIFF keys (ProjLinearUnitsGeoKey 3076, VerticalUnitsGeoKey 4099, EPSG unit codes).
"""

from __future__ import annotations

import re

from ..errors import CloudFormatError

__all__ = ["UNIT_NAMES", "parse_units", "las_declared_units"]

US_SURVEY_FOOT_M = 1200.0 / 3937.0

#: Accepted ``--units`` names and their size in metres.
UNIT_NAMES: dict[str, float] = {
    "m": 1.0,
    "metre": 1.0,
    "meter": 1.0,
    "ft": 0.3048,
    "foot": 0.3048,
    "us-ft": US_SURVEY_FOOT_M,
    "us-foot": US_SURVEY_FOOT_M,
}

#: EPSG linear unit codes used by GeoTIFF keys.
EPSG_LINEAR_UNITS: dict[int, tuple[str, float]] = {
    9001: ("metre", 1.0),
    9002: ("international foot", 0.3048),
    9003: ("US survey foot", US_SURVEY_FOOT_M),
    9030: ("nautical mile", 1852.0),
    9036: ("kilometre", 1000.0),
}

PROJ_LINEAR_UNITS_KEY = 3076
VERTICAL_UNITS_KEY = 4099


#: The plausible range of a linear unit, metres per unit (1 mm .. 10 km).
MIN_UNIT_M, MAX_UNIT_M = 1e-3, 1e4


def parse_units(text: str) -> float:
    """Metres per unit for a ``--units`` value: a name in :data:`UNIT_NAMES` or a number."""
    key = text.strip().lower()
    if key in UNIT_NAMES:
        return UNIT_NAMES[key]
    try:
        value = float(key)
    except ValueError:
        raise CloudFormatError(
            f"`units` must be one of {', '.join(sorted(UNIT_NAMES))} or metres per unit, got {text!r}"
        ) from None
    if not (MIN_UNIT_M <= value <= MAX_UNIT_M):
        raise CloudFormatError(f"`units` must be between {MIN_UNIT_M:g} and {MAX_UNIT_M:g} metres per unit "
                               f"(1 mm .. 10 km), got {text!r}")
    return value


def _wkt_linear_unit(wkt: str) -> tuple[str, float] | None:
    """The linear unit of a WKT string: the UNIT closing the PROJCS (else the first non-angular)."""
    units = re.findall(r'UNIT\[\s*"([^"]+)"\s*,\s*([0-9.eE+-]+)', wkt)
    linear = [(n, float(v)) for n, v in units if "degree" not in n.lower() and "radian" not in n.lower()
              and "grad" not in n.lower()]
    if not linear:
        return None
    return linear[0]


def las_declared_units(header) -> tuple[float, str] | None:
    """Metres per unit declared in a laspy header's VLRs, with a description, or None.

    Horizontal units are read from the WKT VLR if present, else from GeoTIFF key 3076.
    """
    for vlr in list(header.vlrs) + list(getattr(header, "evlrs", None) or []):
        kind = type(vlr).__name__
        if kind == "WktCoordinateSystemVlr":
            wkt = vlr.string if isinstance(vlr.string, str) else vlr.string.decode(errors="replace")
            found = _wkt_linear_unit(wkt)
            if found:
                return found[1], f"WKT UNIT[\"{found[0]}\",{found[1]}]"
    for vlr in header.vlrs:
        if type(vlr).__name__ == "GeoKeyDirectoryVlr":
            keys = {k.id: k for k in vlr.geo_keys}
            key = keys.get(PROJ_LINEAR_UNITS_KEY)
            if key is not None and key.tiff_tag_location == 0:
                code = int(key.value_offset)
                if code in EPSG_LINEAR_UNITS:
                    name, size = EPSG_LINEAR_UNITS[code]
                    return size, f"GeoTIFF key {PROJ_LINEAR_UNITS_KEY} = EPSG {code} ({name})"
    return None
