"""Read PLY, PCD, XYZ/TXT/CSV, NPY and LAS/LAZ files into a :class:`PointCloud`.

Every reader ends in :func:`prepare_cloud`, which drops non-finite rows, rejects clouds
that cannot hold terrain (empty, a single point, collinear, a vertical plane), converts
to metres and recentres coordinates far from the origin.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from .._arrays import column_max, column_min
from ..errors import CloudContentError, CloudFileNotFoundError, CloudFormatError
from .cloud import OBSTACLE, TERRAIN, UNLABELLED, PointCloud
from .units import MAX_UNIT_M, MIN_UNIT_M, las_declared_units, parse_units

__all__ = ["read_cloud", "prepare_cloud", "SUPPORTED_EXTENSIONS", "RECENTRE_THRESHOLD"]

log = logging.getLogger(__name__)

SUPPORTED_EXTENSIONS = (".ply", ".pcd", ".xyz", ".txt", ".csv", ".npy", ".las", ".laz")

#: Inputs whose coordinates exceed this magnitude (native units) are recentred.
RECENTRE_THRESHOLD = 1.0e4

#: ASPRS classification codes read as terrain; every other class is an obstacle.
LAS_TERRAIN_CLASSES = (2,)


#: Declared linear units outside this range (metres per unit) are refused.
#: LAS quantisation coarser than this (metres) is reported.
COARSE_QUANTUM_M = 0.1


def read_cloud(path: str | Path, units: str | None = None) -> PointCloud:
    """Read a point cloud file.

    Parameters
    ----------
    path : path-like
        A ``.ply``, ``.pcd``, ``.xyz``, ``.txt``, ``.csv``, ``.npy``, ``.las`` or ``.laz`` file.
    units : str, optional
        Override of the file's linear unit (``m``, ``ft``, ``us-ft`` or metres per unit).
        By default LAS/LAZ files use the unit their CRS declares, other formats metres.

    Returns
    -------
    PointCloud
        In metres, recentred when far from the origin; ``notes`` says what was done.
    """
    if not isinstance(path, (str, Path)):
        raise CloudFormatError(f"`path` must be a file path, got {path!r}")
    path = Path(path)
    ext = path.suffix.lower()
    if path.is_dir():  # (a directory named like a file, too)
        raise CloudFormatError(
            f"{path}: a directory, not a point-cloud file (expected one of {', '.join(SUPPORTED_EXTENSIONS)}; "
            "where a saved terrain map is taken, it is the --out directory of `terrain`, with a manifest.json)"
        )
    if ext not in SUPPORTED_EXTENSIONS:
        raise CloudFormatError(
            f"{path}: unknown point-cloud extension {ext or '(none)'!r}; expected one of "
            f"{', '.join(SUPPORTED_EXTENSIONS)}"
        )
    if not path.exists():
        raise CloudFileNotFoundError(f"{path}: no such file")
    if not path.is_file():
        raise CloudFormatError(f"{path}: not a regular file")
    if units:
        parse_units(units)  # a bad --units is refused before the file is read
    header = None
    if ext in (".las", ".laz"):
        xyz, labels, header = _read_las(path)
    elif ext in (".ply", ".pcd"):
        xyz, labels = _read_open3d(path, ext)
    elif ext == ".npy":
        xyz, labels = _read_npy(path)
    else:
        xyz, labels = _read_text(path)
    scale, notes = unit_scale_of(path, header, units)
    return prepare_cloud(xyz, labels, unit_scale=scale, source=str(path), notes=notes,
                         las_header=header, in_place=True)


def unit_scale_of(path: Path, header, units: str | None = None) -> tuple[float, list[str]]:
    """(metres per unit, notes) of a file read from ``path``: ``units`` (a ``--units`` value) if
    given, else the unit the LAS/LAZ ``header`` declares, else metres."""
    notes: list[str] = []
    declared = las_declared_units(header) if header is not None else None
    if units:
        scale = parse_units(units)
        notes.append(f"units set by --units: {scale:g} m per unit")
    elif declared is not None:
        scale = declared[0]
        if not (MIN_UNIT_M <= scale <= MAX_UNIT_M):
            raise CloudFormatError(
                f"{path}: the file declares a linear unit of {scale:g} m ({declared[1]}), outside "
                f"[{MIN_UNIT_M:g}, {MAX_UNIT_M:g}] m: not a usable length unit; pass --units (m, ft, "
                "us-ft or metres per unit) to say what the coordinates are in"
            )
        notes.append(f"units from the file ({declared[1]}): x{scale:g} to metres")
    else:
        scale = 1.0
        if path.suffix.lower() in (".las", ".laz"):
            notes.append("no linear unit declared in the file: assuming metres")
    if header is not None:
        step_m = float(np.max(header.scales)) * scale
        if step_m > COARSE_QUANTUM_M:
            notes.append(f"warning: the LAS scale factors {list(header.scales)} quantise coordinates to "
                         f"{step_m:g} m steps, coarser than {COARSE_QUANTUM_M:g} m: heights and cells "
                         "will be blocky")
    return scale, notes


def recentring_offset(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(3,) the offset :func:`prepare_cloud` subtracts from native coordinates with per-axis
    bounds ``lo``, ``hi``: their rounded middle when the cloud lies far from the origin, else 0."""
    if max(float(np.max(hi)), -float(np.min(lo))) > RECENTRE_THRESHOLD:
        return np.round((np.asarray(lo, np.float64) + np.asarray(hi, np.float64)) / 2.0)
    return np.zeros(3)


def prepare_cloud(
    xyz: np.ndarray,
    labels: np.ndarray | None = None,
    *,
    unit_scale: float = 1.0,
    source: str = "<memory>",
    notes: list[str] | None = None,
    las_header=None,
    recentre: bool = True,
    in_place: bool = False,
) -> PointCloud:
    """Validate raw native coordinates and build a metric, recentred :class:`PointCloud`.

    ``in_place``: ``xyz`` (float64) becomes the cloud's points, recentred and scaled where it is,
    with no second array of the cloud's size (the readers pass arrays of their own); otherwise
    the caller's array is left as it was."""
    notes = list(notes or [])
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise CloudFormatError(f"{source}: expected (N, 3) coordinates, got shape {xyz.shape}")
    if xyz.shape[0] == 0:
        raise CloudContentError(f"{source}: the cloud is empty (0 points)")
    moments = _moments(xyz)
    n_bad = moments[0]
    if n_bad:
        if n_bad == xyz.shape[0]:
            raise CloudContentError(f"{source}: all {n_bad} points have NaN or infinite coordinates")
        finite = np.isfinite(xyz).all(axis=1)
        xyz = xyz[finite]
        labels = None if labels is None else labels[finite]
        notes.append(f"dropped {n_bad} points with NaN or infinite coordinates")
        log.warning("%s: dropped %d non-finite points", source, n_bad)
        moments = _moments(xyz)
    _, lo, hi, total, cross = moments
    _check_geometry(xyz.shape[0], source, lo, hi, total, cross)
    offset = recentring_offset(lo, hi) if recentre else np.zeros(3)
    if offset.any():
        notes.append(
            "recentred: subtracted offset (%.0f, %.0f, %.0f) in native units" % tuple(offset)
        )
    if in_place and xyz.dtype == np.float64 and xyz.flags.writeable and xyz.flags.c_contiguous:
        points = xyz
        if offset.any():
            points -= offset
    else:
        points = xyz - offset  # one new array: the caller's is not changed
    if unit_scale != 1.0:
        points *= unit_scale
    return PointCloud(points=points, labels=labels, offset=offset, unit_scale=float(unit_scale),
                      source=source, notes=tuple(notes), las_header=las_header)


#: Coordinates beyond this (in the file's units) are corruption: Earth's circumference is
#: 4e7 m, 1.3e8 ft; a LAS file's scaled integers reach ~2e9 x scale.
MAX_COORDINATE = 1e10


def _moments(xyz: np.ndarray):
    """(rows with a NaN or inf, per-axis minimum, maximum, the sum and the sum of outer products
    of the finite rows less some centre; None for all but the first when there are non-finite
    rows): one numba pass for large clouds (10 M points: 0.1 s against 0.8 s), else numpy, in
    chunks of a million rows about a first estimate of the mean, with no temporary the size of
    the cloud."""
    n = xyz.shape[0]
    if n >= MOMENTS_KERNEL_POINTS:
        from ._cloud_kernels import finite_moments

        bad, lo, hi, _, total, cross = finite_moments(xyz)
        return int(bad), lo, hi, total, cross
    finite = np.isfinite(xyz).all(axis=1)
    bad = int(n - np.count_nonzero(finite))
    if bad:
        return bad, None, None, None, None
    lo, hi = column_min(xyz), column_max(xyz)
    if max(float(hi.max()), -float(lo.min())) > MAX_COORDINATE:  # refused on its bounds: no sums to overflow
        return 0, lo, hi, None, None
    step = 1_000_000
    centre = xyz[:: max(1, n // step)].mean(axis=0)
    total = np.zeros(3)
    cross = np.zeros((3, 3))
    for i in range(0, n, step):
        c = xyz[i:i + step] - centre
        total += c.sum(axis=0)
        cross += c.T @ c
    return 0, lo, hi, total, cross


#: Clouds at least this large get their bounds and moments from one numba pass (numpy takes
#: 0.09 s a million points, the pass 0.01 s, but the first numba function a process loads costs
#: ~0.3 s, which a command that segments pays anyway).
MOMENTS_KERNEL_POINTS = 1_000_000


def _check_geometry(n: int, source: str, lo: np.ndarray, hi: np.ndarray, total: np.ndarray | None,
                    cross: np.ndarray | None) -> None:
    """Reject clouds that cannot describe terrain: one point, a line, a vertical plane.

    ``lo``, ``hi``: the per-axis bounds; ``total`` and ``cross``: the sum and the sum of outer
    products of the ``n`` points less some centre (:func:`_moments`; None past MAX_COORDINATE)."""
    if n < 3:
        raise CloudContentError(f"{source}: {n} point(s) is too few; at least 3 are needed for a surface")
    biggest = max(float(hi.max()), -float(lo.min()))
    if biggest > MAX_COORDINATE:
        raise CloudContentError(f"{source}: a coordinate of magnitude {biggest:.3g} is no position on Earth in "
                                f"any unit (at most {MAX_COORDINATE:.0e}); is the file corrupt?")
    mean = total / n
    cov = cross / n - np.outer(mean, mean)
    evals, evecs = np.linalg.eigh(cov)  # ascending
    span = float(np.sqrt(max(evals[2], 0.0)))
    if span == 0.0:
        raise CloudContentError(f"{source}: all {n} points are identical")
    if np.sqrt(max(evals[1], 0.0)) < 1e-6 * span:
        raise CloudContentError(f"{source}: all {n} points are collinear; no surface to plan on")
    if np.sqrt(max(evals[0], 0.0)) < 1e-6 * span:
        normal = evecs[:, 0]
        if abs(normal[2]) < 0.1:  # plane within ~6 degrees of vertical
            raise CloudContentError(
                f"{source}: all points lie in one vertical plane (normal "
                f"{normal[0]:.2f}, {normal[1]:.2f}, {normal[2]:.2f}); no terrain can be seen"
            )


#: Smallest point record length (bytes) of each LAS point data format (LAS 1.4 R15, Table 7 ff.).
_LAS_MIN_RECORD = {0: 20, 1: 28, 2: 26, 3: 34, 4: 57, 5: 63, 6: 30, 7: 36, 8: 38, 9: 59, 10: 67}


def _check_las_header(path: Path) -> None:
    """Check a LAS/LAZ public header and its VLR chain against the file size before laspy reads it.

    laspy trusts the header: a VLR count of 0xFFFFFFFF or random bytes after ``LASF``
    made it loop or allocate for minutes. Checked: signature, version, header size,
    point data offset, every VLR fitting before the point data, point format and record
    length, and (uncompressed) the declared point count against the bytes present.
    """
    import struct

    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(375)
        if len(head) < 227 or head[:4] != b"LASF":
            raise CloudFormatError(f"{path}: not a LAS/LAZ file (no LASF signature and 227-byte header)")
        major, minor = head[24], head[25]
        hsize, offset, n_vlr = struct.unpack_from("<HII", head, 94)
        fmt_id, rec_len, legacy_n = struct.unpack_from("<BHI", head, 104)
        if major != 1 or minor > 4:
            raise CloudFormatError(f"{path}: LAS version {major}.{minor} is not 1.0-1.4 (corrupt header?)")
        if not (227 <= hsize <= 375 + 1024) or hsize > size:
            raise CloudFormatError(f"{path}: LAS header size {hsize} bytes is not valid (227..{min(size, 1399)})")
        if not (hsize <= offset <= size):
            raise CloudFormatError(f"{path}: LAS point data offset {offset} lies outside [{hsize}, {size}] "
                                   "(the header size and the file size)")
        if n_vlr > (offset - hsize) // 54:
            raise CloudFormatError(f"{path}: the LAS header declares {n_vlr} VLRs, but only "
                                   f"{(offset - hsize) // 54} fit before the point data at byte {offset}")
        pos = hsize
        laszip_vlr = None
        for k in range(n_vlr):
            fh.seek(pos + 2)  # reserved (2), user id (16), record id (2), then the record length
            raw = fh.read(20)
            if len(raw) < 20:
                raise CloudFormatError(f"{path}: truncated LAS: VLR {k} header ends the file")
            user, record_id, length = raw[:16].rstrip(b"\0"), *struct.unpack("<HH", raw[16:20])
            if user == b"laszip encoded" and record_id == 22204:
                laszip_vlr = (pos + 54, length)
            pos += 54 + length
            if pos > offset:
                raise CloudFormatError(f"{path}: LAS VLR {k} ends at byte {pos}, past the point data at {offset}")
    compressed = bool(fmt_id & 0x80) or bool(fmt_id & 0x40)
    fmt = fmt_id & 0x3F
    if fmt not in _LAS_MIN_RECORD:
        raise CloudFormatError(f"{path}: LAS point data format {fmt} is not 0-10")
    if rec_len < _LAS_MIN_RECORD[fmt]:
        raise CloudFormatError(f"{path}: LAS point records of {rec_len} bytes are shorter than format {fmt}'s "
                               f"{_LAS_MIN_RECORD[fmt]}")
    n = legacy_n
    if minor >= 4 and len(head) >= 255:
        n = max(n, struct.unpack_from("<Q", head, 247)[0])
    if not compressed and path.suffix.lower() == ".las" and n * rec_len > size - offset:
        raise CloudFormatError(f"{path}: truncated LAS: the header declares {n} points of {rec_len} bytes "
                               f"({n * rec_len} bytes) but {size - offset} bytes follow the header")
    if compressed and n > 0:
        _check_laz_layout(path, size, offset, n, rec_len, laszip_vlr)


def _check_laz_layout(path: Path, size: int, offset: int, n: int, rec_len: int, vlr) -> None:
    """Check a LAZ file's LASzip VLR and chunk table before the decompressor sees them.

    lazrs aborts the whole process (a Rust allocation failure, a segmentation fault) on a
    chunk table that points outside the file or a truncated one, rather than raising. Checked:
    the LASzip VLR's length, item sizes (they add up to the point record) and chunk size;
    the chunk table's offset (first 8 bytes of the point data, or the file's last 8 when it
    was written at the end) within the file, its version 0 and its chunk count.
    """
    import struct

    if vlr is None:
        raise CloudFormatError(f"{path}: compressed LAS points but no LASzip VLR (laszip encoded, 22204)")
    start, length = vlr
    with path.open("rb") as fh:
        fh.seek(start)
        body = fh.read(length)
        if length < 34 or len(body) < length:
            raise CloudFormatError(f"{path}: the LASzip VLR is {length} bytes, too short for its fields")
        chunk_size = struct.unpack_from("<I", body, 12)[0]
        n_items = struct.unpack_from("<H", body, 32)[0]
        if length != 34 + 6 * n_items:
            raise CloudFormatError(f"{path}: the LASzip VLR declares {n_items} items but is {length} bytes "
                                   f"(expected {34 + 6 * n_items})")
        item_bytes = sum(struct.unpack_from("<H", body, 34 + 6 * i + 2)[0] for i in range(n_items))
        if item_bytes != rec_len:
            raise CloudFormatError(f"{path}: the LASzip items add up to {item_bytes} bytes per point, the "
                                   f"header says {rec_len}")
        fh.seek(offset)
        raw = fh.read(8)
        if len(raw) < 8:
            raise CloudFormatError(f"{path}: truncated LAZ: no chunk table offset after the header")
        table = struct.unpack("<q", raw)[0]
        if table == -1:  # written at the end: the offset is in the file's last 8 bytes
            fh.seek(size - 8)
            table = struct.unpack("<q", fh.read(8))[0]
        if not (offset + 8 <= table <= size - 8):
            raise CloudFormatError(f"{path}: the LAZ chunk table offset {table} lies outside the file's "
                                   f"compressed points [{offset + 8}, {size - 8}] (truncated or corrupt)")
        fh.seek(table)
        version, n_chunks = struct.unpack("<II", fh.read(8))
    fixed = chunk_size not in (0, 0xFFFFFFFF)
    most = -(-n // chunk_size) if fixed else n
    if version != 0 or not (1 <= n_chunks <= most):
        raise CloudFormatError(f"{path}: the LAZ chunk table (version {version}, {n_chunks} chunks) does not "
                               f"fit {n} points in chunks of {chunk_size if fixed else 'variable size'} (corrupt)")


#: Points decoded at a time from a LAS/LAZ file (laspy's chunk iterator).
LAS_CHUNK_POINTS = 250_000


def _read_las(path: Path):
    """Coordinates, labels and header of a LAS/LAZ file, read in chunks of
    :data:`LAS_CHUNK_POINTS`: the points go straight into one (N, 3) float64 array and one class
    array, so beside them only one chunk of decoded records is held (laspy.read holds every
    record, then its coordinates were copied out)."""
    import laspy

    _check_las_header(path)
    try:
        with laspy.open(str(path)) as reader:
            hdr = reader.header
            scales = np.asarray(hdr.scales, dtype=np.float64)
            if not (np.all(np.isfinite(scales)) and np.all(scales > 0)):
                raise CloudFormatError(f"{path}: the LAS header's scale factors {scales.tolist()} must be finite "
                                       "and > 0")
            offsets = np.asarray(hdr.offsets, dtype=np.float64)
            n = int(hdr.point_count)
            xyz = np.empty((n, 3))
            cls = np.empty(n, np.uint8)
            i = 0
            for chunk in reader.chunk_iterator(LAS_CHUNK_POINTS):
                k = min(len(chunk), n - i)
                _scaled_coordinates(chunk, k, scales, offsets, xyz[i:i + k])
                cls[i:i + k] = np.asarray(chunk.classification)[:k]
                i += k
    except CloudFormatError:
        raise
    except Exception as exc:  # laspy raises several types for bad files
        raise CloudFormatError(f"{path}: cannot read as LAS/LAZ ({_first_line(exc)})") from None
    if i < n:  # fewer records than the header declares
        xyz, cls = xyz[:i], cls[:i]
    is_terrain = np.zeros(256, bool)  # a lookup over the class values, not np.isin twice over the cloud
    is_terrain[list(LAS_TERRAIN_CLASSES)] = True
    terrain = is_terrain[cls]
    labels = None
    if terrain.any():
        labels = np.where(terrain, np.int8(TERRAIN), np.int8(OBSTACLE))  # int8 straight away
    return xyz, labels, hdr


def _scaled_coordinates(chunk, k: int, scales: np.ndarray, offsets: np.ndarray, out: np.ndarray) -> None:
    """``out`` (k, 3) = the first ``k`` records' ``float64(X) * scale + offset`` per axis, written
    in place (no temporaries the size of the cloud)."""
    for d, raw in enumerate((chunk.X, chunk.Y, chunk.Z)):
        np.multiply(np.asarray(raw)[:k], scales[d], out=out[:, d], casting="unsafe")
        out[:, d] += offsets[d]


def las_chunks(path: str | Path, chunk_points: int = LAS_CHUNK_POINTS):
    """(header, chunks) of a LAS/LAZ file: ``chunks`` yields (k, 3) float64 native coordinates,
    ``X * scale + offset`` as :func:`read_cloud` computes them, ``chunk_points`` records at a
    time, so a file is read without holding all of it (the tiled terrain map). The header is
    checked first; a file laspy cannot decode raises :class:`CloudFormatError` naming it."""
    import laspy

    path = Path(path)
    _check_las_header(path)
    try:
        with laspy.open(str(path)) as reader:  # the header now; the file is opened again for the chunks
            hdr = reader.header
    except Exception as exc:  # laspy raises several types for bad files
        raise CloudFormatError(f"{path}: cannot read as LAS/LAZ ({_first_line(exc)})") from None
    scales = np.asarray(hdr.scales, dtype=np.float64)
    if not (np.all(np.isfinite(scales)) and np.all(scales > 0)):
        raise CloudFormatError(f"{path}: the LAS header's scale factors {scales.tolist()} must be finite and > 0")
    offsets = np.asarray(hdr.offsets, dtype=np.float64)

    def chunks():
        n, i = int(hdr.point_count), 0
        try:
            with laspy.open(str(path)) as reader:
                for chunk in reader.chunk_iterator(chunk_points):
                    k = min(len(chunk), n - i)
                    xyz = np.empty((k, 3))
                    _scaled_coordinates(chunk, k, scales, offsets, xyz)
                    i += k
                    yield xyz
        except CloudFormatError:
            raise
        except Exception as exc:
            raise CloudFormatError(f"{path}: cannot read as LAS/LAZ ({_first_line(exc)})") from None

    return hdr, chunks()


def _read_open3d(path: Path, ext: str):
    import open3d as o3d

    with path.open("rb") as fh:
        magic = fh.read(64)
    if ext == ".ply" and not magic.startswith(b"ply"):
        raise CloudFormatError(f"{path}: not a PLY file (missing 'ply' magic line)")
    if ext == ".pcd" and not any(k in magic for k in (b"VERSION", b"FIELDS", b"# .PCD")):
        raise CloudFormatError(f"{path}: not a PCD file (missing PCD header)")
    if ext == ".ply":
        _check_ply_layout(path)
    else:
        _check_pcd_header(path)
    from .._quiet import open3d_quiet, silence_stderr_fd

    with open3d_quiet(), silence_stderr_fd():
        pc = o3d.t.io.read_point_cloud(str(path))
    if "positions" not in pc.point or pc.point["positions"].shape[0] == 0:
        raise CloudFormatError(f"{path}: Open3D read no points (corrupt, truncated or empty {ext[1:].upper()})")
    with np.errstate(invalid="ignore", over="ignore"):  # corrupt bodies: non-finite rows are dropped later
        xyz = pc.point["positions"].numpy().astype(np.float64)
    labels = None
    for key in ("label", "labels", "classification"):
        if key in pc.point:
            raw = pc.point[key].numpy().reshape(-1)
            labels = _labels_from_values(raw, path, key)
            break
    return xyz, labels


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2,
              "uint16": 2, "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4,
              "double": 8, "float64": 8}


def _check_ply_layout(path: Path) -> None:
    """Check a PLY header names x, y, z and the body holds every vertex it declares.

    Open3D returns garbage coordinates, not an error, for a truncated PLY file.
    """
    with path.open("rb") as fh:
        head = fh.read(65536)
    end = head.find(b"end_header")
    if end < 0:
        raise CloudFormatError(f"{path}: PLY header has no end_header line (corrupt or truncated)")
    body_start = head.index(b"\n", end) + 1 if b"\n" in head[end:] else len(head)
    lines = head[:end].decode("ascii", errors="replace").splitlines()
    fmt, n_vertex, props, in_vertex, first_element = "", 0, [], False, None
    for line in lines:
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "format" and len(tok) > 1:
            fmt = tok[1]
        elif tok[0] == "element" and len(tok) >= 3:
            in_vertex = tok[1] == "vertex"
            first_element = first_element or tok[1]
            if in_vertex:
                n_vertex = int(tok[2]) if tok[2].isdigit() else -1
        elif tok[0] == "property" and in_vertex:
            if tok[1] == "list":
                props.append((tok[-1], None))
            else:
                props.append((tok[-1], _PLY_SIZES.get(tok[1])))
    names = [n for n, _ in props]
    missing = [c for c in ("x", "y", "z") if c not in names]
    if n_vertex < 0:
        count = next((ln.split()[2] for ln in lines if ln.split()[:2] == ["element", "vertex"]), "?")
        raise CloudFormatError(f"{path}: PLY `element vertex` count must be an integer >= 0, got {count!r}")
    if missing:
        raise CloudFormatError(f"{path}: PLY vertices must have properties x, y, z; missing {missing}")
    if n_vertex == 0:
        raise CloudContentError(f"{path}: the cloud is empty (0 points)")
    size = path.stat().st_size
    if fmt.startswith("binary") and first_element == "vertex" and all(s for _, s in props):
        need = body_start + n_vertex * sum(s for _, s in props)
        if size < need:
            raise CloudFormatError(f"{path}: truncated PLY: the header declares {n_vertex} vertices "
                                   f"({need} bytes) but the file has {size} bytes")
    elif fmt == "ascii" and first_element == "vertex":
        with path.open("rb") as fh:
            fh.seek(body_start)
            rows = sum(1 for line in fh if line.strip())
        if rows < n_vertex:
            raise CloudFormatError(f"{path}: truncated PLY: the header declares {n_vertex} vertices, "
                                   f"the body has {rows} rows")


_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")


def _check_pcd_header(path: Path) -> None:
    """Check a PCD header (FIELDS/SIZE/TYPE/COUNT/WIDTH/HEIGHT/POINTS/DATA) against the file size.

    Open3D trusts the header: ``FIELDS x y z`` over random bytes made it allocate 24 GB.
    """
    with path.open("rb") as fh:
        head = fh.read(65536)
    meta: dict[str, list[str]] = {}
    body_start = None
    pos = 0
    for number, raw in enumerate(head.split(b"\n"), start=1):
        line = raw.decode("ascii", errors="replace").strip()
        pos += len(raw) + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        if key not in _PCD_KEYS:
            raise CloudFormatError(f"{path}: PCD header line {number} ({raw[:24]!r}) does not start with one of "
                                   f"{', '.join(_PCD_KEYS)} (a header must end with DATA)")
        meta[key] = vals
        if key == "DATA":
            body_start = pos
            break
    if body_start is None:
        raise CloudFormatError(f"{path}: PCD header has no DATA line (corrupt or truncated)")
    fields = meta.get("FIELDS", [])
    if not all(c in fields for c in ("x", "y", "z")):
        raise CloudFormatError(f"{path}: PCD FIELDS must include x, y, z, got {fields}")
    n = len(fields)
    sizes, types = meta.get("SIZE", []), meta.get("TYPE", [])
    counts = meta.get("COUNT", ["1"] * n)
    for name, vals, ok in (("SIZE", sizes, {"1", "2", "4", "8"}), ("TYPE", types, {"I", "U", "F"})):
        if len(vals) != n or not set(vals) <= ok:
            raise CloudFormatError(f"{path}: PCD {name} must give one of {sorted(ok)} per field ({n}), got {vals}")
    if len(counts) != n or not all(c.isdigit() and int(c) >= 1 for c in counts):
        raise CloudFormatError(f"{path}: PCD COUNT must give an integer >= 1 per field ({n}), got {counts}")
    dims = {}
    for key in ("WIDTH", "HEIGHT", "POINTS"):
        vals = meta.get(key)
        if vals is not None and (len(vals) != 1 or not vals[0].isdigit()):
            raise CloudFormatError(f"{path}: PCD {key} must be one integer >= 0, got {vals}")
        dims[key] = int(vals[0]) if vals else None
    if dims["WIDTH"] is None or dims["HEIGHT"] is None:
        raise CloudFormatError(f"{path}: PCD header needs WIDTH and HEIGHT")
    points = dims["POINTS"] if dims["POINTS"] is not None else dims["WIDTH"] * dims["HEIGHT"]
    if points != dims["WIDTH"] * dims["HEIGHT"]:
        raise CloudFormatError(f"{path}: PCD POINTS {points} is not WIDTH x HEIGHT = "
                               f"{dims['WIDTH'] * dims['HEIGHT']}")
    if points == 0:
        raise CloudContentError(f"{path}: the cloud is empty (0 points)")
    data = (meta["DATA"] or [""])[0]
    row = sum(int(sz) * int(c) for sz, c in zip(sizes, counts))
    body = path.stat().st_size - body_start
    if data == "binary":
        if body < points * row:
            raise CloudFormatError(f"{path}: truncated PCD: the header declares {points} points of {row} bytes "
                                   f"({points * row} bytes) but {body} bytes follow it")
    elif data == "binary_compressed":
        import struct

        with path.open("rb") as fh:
            fh.seek(body_start)
            raw = fh.read(8)
        if len(raw) < 8:
            raise CloudFormatError(f"{path}: truncated PCD: no compressed block after the header")
        packed, unpacked = struct.unpack("<II", raw)
        if packed > body - 8 or unpacked != points * row:
            raise CloudFormatError(f"{path}: PCD compressed block of {packed} -> {unpacked} bytes does not fit "
                                   f"the file ({body - 8} bytes) or {points} points of {row} bytes")
    elif data == "ascii":
        if body < points * (2 * n - 1):  # a digit and a separator per value at the least
            raise CloudFormatError(f"{path}: truncated PCD: {points} points of {n} values cannot fit in "
                                   f"{body} bytes")
    else:
        raise CloudFormatError(f"{path}: PCD DATA must be ascii, binary or binary_compressed, got {data!r}")


def _labels_from_values(raw: np.ndarray, path: Path, column: str) -> np.ndarray:
    vals = np.asarray(raw)
    if not np.all(np.isfinite(vals)):
        vals = np.where(np.isfinite(vals), vals, UNLABELLED)
    vals = vals.astype(np.int64)
    bad = ~np.isin(vals, (TERRAIN, OBSTACLE, UNLABELLED))
    if bad.any():
        raise CloudFormatError(
            f"{path}: column `{column}` must hold 0 (terrain), 1 (obstacle) or -1, "
            f"got {int(vals[bad][0])}"
        )
    return vals.astype(np.int8)


def _read_npy(path: Path):
    try:
        arr = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise CloudFormatError(f"{path}: cannot read as NPY ({_first_line(exc)})") from None
    if arr.dtype.names:
        names = arr.dtype.names
        if not {"x", "y", "z"} <= set(names):
            raise CloudFormatError(f"{path}: structured NPY needs fields x, y, z, got {names}")
        xyz = np.column_stack([arr["x"], arr["y"], arr["z"]]).astype(np.float64)
        labels = _labels_from_values(arr["label"], path, "label") if "label" in names else None
        return xyz, labels
    if arr.ndim != 2 or arr.shape[1] not in (3, 4):
        raise CloudFormatError(f"{path}: NPY array must have shape (N, 3) or (N, 4) [x, y, z, label], "
                               f"got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number):
        raise CloudFormatError(f"{path}: NPY array must be numeric, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    labels = _labels_from_values(arr[:, 3], path, "column 4") if arr.shape[1] == 4 else None
    return arr[:, :3], labels


def _read_text(path: Path):
    """XYZ/TXT/CSV: whitespace or comma separated; an optional header row names the columns.

    Columns are x, y, z and, only when a header names it ``label`` or ``classification``,
    a label column; other columns are ignored.
    """
    try:
        with path.open("r", encoding="utf-8") as fh:
            first = ""
            for line in fh:
                if line.strip() and not line.lstrip().startswith("#"):
                    first = line
                    break
    except UnicodeDecodeError:
        raise CloudFormatError(f"{path}: not a text point cloud (binary content)") from None
    if not first:
        raise CloudContentError(f"{path}: the cloud is empty (0 points)")
    delimiter = "," if "," in first else None
    tokens = [t.strip().lower() for t in (first.split(",") if delimiter else first.split())]
    header = not _is_number(tokens[0])
    label_col = None
    cols = (0, 1, 2)
    if header:
        try:
            cols = tuple(tokens.index(c) for c in ("x", "y", "z"))
        except ValueError:
            raise CloudFormatError(f"{path}: header must name columns x, y, z, got {tokens}") from None
        for name in ("label", "classification"):
            if name in tokens:
                label_col = tokens.index(name)
    elif len(tokens) < 3:
        raise CloudFormatError(f"{path}: each row needs at least 3 numbers (x y z), got {len(tokens)}")
    usecols = cols + ((label_col,) if label_col is not None else ())
    try:
        data = np.loadtxt(path, delimiter=delimiter, skiprows=1 if header else 0, usecols=usecols,
                          comments="#", ndmin=2, dtype=np.float64)
    except ValueError as exc:
        raise CloudFormatError(f"{path}: unreadable row ({_first_line(exc)})") from None
    if data.shape[0] == 0:
        raise CloudContentError(f"{path}: the cloud is empty (0 points)")
    labels = _labels_from_values(data[:, 3], path, "label") if label_col is not None else None
    return data[:, :3], labels


def _is_number(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:200]
