"""Build once, plan many: the terrain map, its traversability layer and search graph saved as a
directory that ``plan``, ``benchmark`` and the library load in place of a cloud.

Format (version :data:`FORMAT_VERSION`), plain arrays and JSON, nothing that runs code when
opened (``np.load(..., allow_pickle=False)``):

- ``manifest.json``: the format and its version; the source cloud (path, size, modification
  time, SHA-256) and how it was read (units, outliers, segmentation mode or its own labels,
  seed); the configuration sections the map depends on (``segmentation``, ``terrain``,
  ``vehicle``, ``planner.footprint_margin_m``) and their hash; the frame (offset, metres per
  unit, CRS); the scalars of each part; for every array its file, dtype, shape and SHA-256;
  the map's summary.
- ``arrays/<part>.<name>.npy``: one ``.npy`` per array (memory-mappable with
  ``np.load(mmap_mode="r")``), local metres.

:func:`load_saved_map` refuses, with the reason: a directory that is not a saved map, another
format version, a missing, truncated or changed array (checksums), a configuration that
differs from the one the map was built with (the fields named), and a source cloud that has
changed since (its hash) when it is still where it was.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._atomic import atomic_path
from .config import TacticalConfig
from .errors import TacticalError

__all__ = ["SavedMap", "save_map", "save_map_early", "load_saved_map", "is_saved_map", "map_key", "FORMAT_VERSION", "MANIFEST",
           "StaleMapError"]

FORMAT = "ompl_tactical terrain map"
FORMAT_VERSION = 4
#: Version 1 also held every node's obstacle distance (``nodes.obstacle_distance``), which no
#: planner reads; a version 1 map loads with it, a version 2 map computes it if asked. Versions
#: 1 and 2 also held the mesh's vertices and incenters, which are the nodes' two parts (the
#: vertices first): version 3 stores the nodes once and the number of vertices; and the graph's
#: undirected edges and the one of each directed edge, which version 3 numbers from the CSR and
#: ``graph.first`` when the edge costs are first asked for (0.7 GB less on a 2 km map). Versions
#: 1-3 also held the graph's edge lengths, which no planner reads (``SearchGraph.edge_lengths``
#: computes them from the nodes and the CSR when asked): version 4 does not (0.35 GB less on a 2
#: km map, 0.9 GB on a 100 M point one).
READS_VERSIONS = (1, 2, 3, 4)
MANIFEST = "manifest.json"


class StaleMapError(TacticalError, ValueError):
    """A saved map does not match the configuration or the source cloud it is used with."""


@dataclass(eq=False)
class SavedMap:
    """A loaded map: the terrain map, the planner built on it, the output frame and the manifest."""

    tmap: object
    planner: object
    frame: object
    manifest: dict
    directory: Path
    load_s: float = 0.0

    @property
    def source(self) -> str:
        return self.manifest["source"]["path"]

    @property
    def is_builtin(self) -> bool:
        """The map of the built-in world (whose r0 and goal are the defaults of ``plan``)."""
        return self.source.startswith("builtin world")


def is_saved_map(path: str | os.PathLike) -> bool:
    """True when ``path`` is a directory holding a saved map's manifest."""
    p = Path(path)
    return p.is_dir() and (p / MANIFEST).is_file()


def map_key(config: TacticalConfig, world: bool = False) -> dict:
    """The configuration a map depends on (what a change of would make it stale); ``world``: the
    built-in world's section too (the map of the built-in world is built from it)."""
    key = {"segmentation": dataclasses.asdict(config.segmentation), "terrain": dataclasses.asdict(config.terrain),
           "vehicle": dataclasses.asdict(config.vehicle),
           "planner": {"footprint_margin_m": config.planner.footprint_margin_m}}
    if world:
        key["world"] = dataclasses.asdict(config.world)
    return key


def _hash(data: bytes | str) -> str:
    return hashlib.sha256(data if isinstance(data, bytes) else data.encode()).hexdigest()


def _file_sha256(path: Path, stop: threading.Event | None = None) -> str | None:
    """The file's SHA-256 (hex); None if ``stop`` was set before it was done (checked every MB)."""
    digest, block = hashlib.sha256(), bytearray(1 << 20)
    view = memoryview(block)
    with path.open("rb", buffering=0) as fh:
        while n := fh.readinto(block):
            digest.update(view[:n])  # hashlib and the read release the GIL
            if stop is not None and stop.is_set():
                return None
    return digest.hexdigest()


def source_record(source: str, stop: threading.Event | None = None) -> dict | None:
    """What a map records of its ``source`` (path, size, modification time, SHA-256; the path
    alone for the built-in world or a cloud in memory), for :func:`save_map`. ``terrain``
    takes it in a thread while it reads the file (0.9 s of hashing for a 10 M point LAS);
    None if ``stop`` was set first."""
    p = Path(source)
    if not p.is_file():  # the built-in world, a cloud in memory
        return {"path": source}
    st = p.stat()
    sha = _file_sha256(p, stop)
    if sha is None:
        return None
    return {"path": str(p.resolve()), "size": st.st_size, "mtime_ns": st.st_mtime_ns, "sha256": sha}


def _nodes_are_mesh(tmap) -> bool:
    """The nodes are the mesh's vertices, then its incenters (what :func:`build_terrain_map`
    builds: views of them, so the check is a comparison of pointers)."""
    m, nodes = tmap.mesh, tmap.nodes
    nv = len(m.vertices)
    if nodes.shape != (nv + len(m.incenters), 3) or m.vertices.shape[1:] != (3,):
        return False
    if all(a.__array_interface__["data"] == b.__array_interface__["data"] and a.strides == b.strides
           and a.shape == b.shape for a, b in ((m.vertices, nodes[:nv]), (m.incenters, nodes[nv:]))):
        return True  # the same memory, read the same way
    return np.array_equal(m.vertices, nodes[:nv]) and np.array_equal(m.incenters, nodes[nv:])


#: The voxel map's arrays (all but its origin), which the search graph does not read.
_VOXEL_ARRAYS = ("height", "ground", "occupied", "unexplored", "terrain_count", "terrain_xy", "void")


def _parts(tmap, planner) -> dict[str, dict]:
    v, m, layer, g = tmap.voxels, tmap.mesh, planner.layer, planner.graph
    return {
        "voxels": {"origin": v.origin, **{name: getattr(v, name) for name in _VOXEL_ARRAYS}},
        # the vertices and incenters are the nodes' two parts, stored once (unless they are not)
        "mesh": {"triangles": m.triangles, "normals": m.normals} if _nodes_are_mesh(tmap) else
                {"vertices": m.vertices, "triangles": m.triangles, "normals": m.normals, "incenters": m.incenters},
        "nodes": {"positions": tmap.nodes, "kind": tmap.node_kind, "obstacle_points": tmap.distance.points,
                  "offset": tmap.offset},
        "layer": {"ground": layer.ground, "known": layer.known, "cell_ok": layer.cell_ok,
                  "clearance": layer.clearance, "footprint": layer.footprint, "d2": layer.d2},
        "graph": {"indptr": g.indptr, "indices": g.indices, "node_valid": g.node_valid,
                  "first": g.first_counts()},  # the pairs are numbered from these when needed
    }


def _write_array(directory: Path, key: str, value) -> dict:
    """Write ``arrays/<key>.npy``; its manifest entry (the checksum is added afterwards)."""
    a = np.ascontiguousarray(value)
    rel = f"arrays/{key}.npy"
    with atomic_path(directory / rel) as tmp:
        np.save(tmp, a, allow_pickle=False)
    return {"file": rel, "dtype": a.dtype.str, "shape": list(a.shape)}


def save_map_early(directory: str | Path, tmap) -> dict[str, dict]:
    """Write the arrays of the saved map that building the search graph does not read (the voxel
    map, the mesh's normals: 0.9 GB of a 100 M point map) and put copy-on-write maps of the
    written files in their place in ``tmap``, so that a process building a large map does not
    hold them while it builds the graph (they are read back from the page cache when next used:
    the figure, the mesh file). Returns their manifest entries, for :func:`save_map`'s ``written``."""
    directory = Path(directory)
    v, mesh = tmap.voxels, tmap.mesh
    items = {**{f"voxels.{k}": getattr(v, k) for k in _VOXEL_ARRAYS}, "mesh.normals": mesh.normals}
    written = {key: _write_array(directory, key, value) for key, value in items.items()}
    mapped = {key: np.load(directory / meta["file"], allow_pickle=False, mmap_mode="c") for key, meta in written.items()}
    tmap.voxels = dataclasses.replace(v, **{k: mapped[f"voxels.{k}"] for k in _VOXEL_ARRAYS})
    mesh.normals = mapped["mesh.normals"]
    return written


def save_map(directory: str | Path, tmap, planner, config: TacticalConfig, frame, source: str,
             read_options: dict | None = None, source_info: dict | None = None,
             written: dict[str, dict] | None = None) -> Path:
    """Write the saved map of ``tmap`` and its ``planner`` (a
    :class:`~ompl_tactical.planning.TacticalPlanner`) into ``directory``; returns the manifest path.
    ``source_info``: :func:`source_record` of ``source`` taken beforehand (else taken here);
    ``written``: what :func:`save_map_early` wrote already (not written again)."""
    directory = Path(directory)
    written = written or {}
    arrays: dict[str, dict] = {}
    for part, items in _parts(tmap, planner).items():
        for name, value in items.items():
            key = f"{part}.{name}"
            arrays[key] = dict(written[key]) if key in written else _write_array(directory, key, value)
    for meta, digest in zip(arrays.values(), _file_digests([directory / m["file"] for m in arrays.values()])):
        meta["sha256"] = digest
    key = map_key(config, world=source.startswith("builtin world"))
    manifest = {
        "format": FORMAT, "version": FORMAT_VERSION,
        "source": source_info if source_info is not None else source_record(source), "read": read_options or {},
        "config": key, "config_sha256": _hash(json.dumps(key, sort_keys=True)),
        "frame": {"offset": [float(x) for x in frame.offset], "unit_scale": frame.unit_scale, "crs": frame.crs,
                  "units": "local metres; native = local / unit_scale + offset"},
        "scalars": {"cell_m": tmap.voxels.cell_m, "mesh_vertices": len(tmap.mesh.vertices), "unit_scale": tmap.unit_scale, "cap_m": tmap.distance.cap_m,
                    "obstacle_voxel_m": tmap.obstacle_voxel_m, "unseen_rule": tmap.unseen_rule,
                    "obstacle_distance_mode": tmap.obstacle_distance_mode, "max_grade": planner.layer.max_grade},
        "arrays": arrays,
        "summary": dict(tmap.summary(), graph_nodes=planner.graph.n_nodes, graph_edges=planner.graph.n_edges),
    }
    path = directory / MANIFEST
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(manifest, indent=1))
    return path


def _read_manifest(directory: Path) -> dict:
    path = directory / MANIFEST
    if not path.is_file():
        raise TacticalError(f"{directory}: not a saved terrain map (no {MANIFEST}); write one with "
                            "`ompl-tactical terrain CLOUD --out DIR`")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TacticalError(f"{path}: not a readable manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise TacticalError(f"{path}: not a saved terrain map's manifest (format {manifest.get('format')!r})"
                            if isinstance(manifest, dict) else f"{path}: not a saved terrain map's manifest")
    if manifest.get("version") not in READS_VERSIONS:
        raise TacticalError(f"{path}: format version {manifest.get('version')!r}; this ompl_tactical reads versions "
                            f"{', '.join(map(str, READS_VERSIONS))}: rebuild the map with `ompl-tactical terrain`")
    return manifest


def _differences(saved, now, prefix: str = "") -> list[str]:
    if isinstance(saved, dict) and isinstance(now, dict):
        out = []
        for k in sorted(set(saved) | set(now)):
            out += _differences(saved.get(k), now.get(k), f"{prefix}{k}.")
        return out
    return [] if saved == now else [f"{prefix[:-1]} = {saved!r} in the map, {now!r} now"]


def _check_fresh(manifest: dict, config: TacticalConfig | None, directory: Path, check_source: bool) -> None:
    if config is not None:
        now = map_key(config, world="world" in manifest["config"])
        diff = _differences(manifest["config"], json.loads(json.dumps(now)))
        if diff:
            raise StaleMapError(f"{directory}: built with another configuration ({'; '.join(diff[:4])}"
                                f"{'; ...' if len(diff) > 4 else ''}): rebuild it with `ompl-tactical terrain`")
    src = manifest["source"]
    if check_source and "sha256" in src and Path(src["path"]).is_file():
        p = Path(src["path"])
        st = p.stat()
        if (st.st_size, st.st_mtime_ns) != (src["size"], src["mtime_ns"]) and _file_sha256(p) != src["sha256"]:
            raise StaleMapError(f"{directory}: its source {p} has changed since the map was built (SHA-256 differs): "
                                "rebuild it with `ompl-tactical terrain`")


def _file_digests(paths: list[Path]) -> list[str]:
    """SHA-256 of each file, one thread per core (hashlib releases the GIL): most of loading a
    large map is its checksums (3 GB for a 2 km map)."""
    from concurrent.futures import ThreadPoolExecutor

    from ._parallel import core_count

    with ThreadPoolExecutor(max_workers=max(1, min(core_count(), len(paths)))) as pool:
        return list(pool.map(_file_sha256, paths))


def _load_arrays(directory: Path, manifest: dict) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {}
    paths = [directory / meta["file"] for meta in manifest["arrays"].values()]
    for path in paths:
        if not path.is_file():
            raise TacticalError(f"{path}: missing from the saved map")
    digests = _file_digests(paths) if paths else []
    for (key, meta), path, digest in zip(manifest["arrays"].items(), paths, digests):
        if digest != meta["sha256"]:
            raise TacticalError(f"{path}: checksum mismatch (the file was changed or truncated since the map was "
                                "saved): rebuild the map")
        try:
            # copy-on-write maps of the files just hashed (so in the page cache): nothing is copied
            # until written, and the arrays stay writable (numba compiles one kernel for both)
            a = np.load(path, allow_pickle=False, mmap_mode="c")
        except (ValueError, OSError, EOFError) as exc:
            raise TacticalError(f"{path}: not a readable array ({exc})") from None
        if a.dtype.str != meta["dtype"] or list(a.shape) != meta["shape"]:
            raise TacticalError(f"{path}: {a.dtype.str} {list(a.shape)}, the manifest says {meta['dtype']} "
                                f"{meta['shape']}")
        part, name = key.split(".", 1)
        out.setdefault(part, {})[name] = a
    return out


def load_saved_map(directory: str | Path, config: TacticalConfig | None = None, check_source: bool = True) -> SavedMap:
    """Load a saved map (module docstring); ``config`` (its map sections) must be the one it was
    built with, else :class:`StaleMapError` names the fields that differ."""
    import time

    from .geo import OutputFrame
    from .planning import TacticalPlanner
    from .planning.graph import SearchGraph
    from .terrain.mesh import TerrainMesh
    from .terrain.obstacle_distance import ObstacleDistance
    from .terrain.terrain_map import TerrainMap
    from .terrain.traversability import TraversabilityMap
    from .terrain.voxel_map import VoxelMap

    t0 = time.perf_counter()
    directory = Path(directory)
    manifest = _read_manifest(directory)
    _check_fresh(manifest, config, directory, check_source)
    a = _load_arrays(directory, manifest)
    s = manifest["scalars"]
    try:
        v, m, n, lay, g = a["voxels"], a["mesh"], a["nodes"], a["layer"], a["graph"]
        voxels = VoxelMap(origin=v["origin"], cell_m=float(s["cell_m"]), height=v["height"], ground=v["ground"],
                          occupied=v["occupied"], unexplored=v["unexplored"], terrain_count=v["terrain_count"],
                          terrain_xy=v["terrain_xy"], void=v["void"])
        if "vertices" in m:  # versions 1 and 2
            vertices, incenters = m["vertices"], m["incenters"]
        else:
            nv = int(s["mesh_vertices"])
            if not 0 <= nv <= len(n["positions"]) or len(n["positions"]) - nv != len(m["triangles"]):
                raise TacticalError(f"{directory / MANIFEST}: {nv} mesh vertices and {len(m['triangles'])} "
                                    f"triangles do not make its {len(n['positions'])} nodes")
            vertices, incenters = n["positions"][:nv], n["positions"][nv:]
        tmap = TerrainMap(voxels=voxels, mesh=TerrainMesh(vertices, m["triangles"], m["normals"], incenters),
                          nodes=n["positions"], node_kind=n["kind"], node_distance=n.get("obstacle_distance"),
                          distance=ObstacleDistance(n["obstacle_points"], float(s["cap_m"])), offset=n["offset"],
                          unit_scale=float(s["unit_scale"]), obstacle_voxel_m=float(s["obstacle_voxel_m"]),
                          unseen_rule=s["unseen_rule"], obstacle_distance_mode=s["obstacle_distance_mode"])
        layer = TraversabilityMap(voxels.grid, lay["ground"], lay["known"], lay["cell_ok"], lay["clearance"],
                                  lay["footprint"], lay["d2"], float(s["max_grade"]))
        edges = {"first": g["first"]} if "first" in g else {"pairs": g["pairs"], "pair_of_edge": g["pair_of_edge"]}
        graph = SearchGraph(positions=tmap.nodes, indptr=g["indptr"], indices=g["indices"], lengths=g.get("lengths"),
                            node_valid=g["node_valid"], layer=layer, **edges)
    except KeyError as exc:
        raise TacticalError(f"{directory / MANIFEST}: the saved map lacks {exc}") from None
    cfg = config or TacticalConfig()
    planner = TacticalPlanner(tmap, cfg.vehicle, cfg.planner, graph=graph)
    f = manifest["frame"]
    frame = OutputFrame(f["offset"], float(f["unit_scale"]), f["crs"], manifest["source"]["path"])
    return SavedMap(tmap, planner, frame, manifest, directory, time.perf_counter() - t0)
