"""The package as users meet it: the public API, the command's entry points, the packaged
configuration, and the architecture's rules (no import cycles, no upward imports)."""

from __future__ import annotations

import ast
import importlib
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import ompl_tactical

PKG = Path(ompl_tactical.__file__).resolve().parent

#: Layers, lowest first: a module may import its own subpackage and lower layers only.
LAYERS = [
    {"errors", "status", "_version", "_viewshed_kernels", "_arrays", "_memory", "_yaml"},
    {"_parallel"},
    {"_atomic", "_quiet", "_progress", "_polyline", "_signals", "_viewshed"},
    {"config"},
    {"pointcloud"},
    {"terrain", "world", "geo"},
    {"planning"},
    {"attitude"},
    {"trajectory"},
    {"saved_map"},
    {"pipeline"},
    {"guidance", "ompl_plugin"},
    {"table_i"},
    {"plots", "view"},
    {"sweep"},
    {"cli"},
    {"__init__", "__main__"},
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _modules() -> dict[str, Path]:
    return {".".join(p.relative_to(PKG.parent).with_suffix("").parts): p for p in PKG.rglob("*.py")}


def _imports(name: str, path: Path) -> set[str]:
    """ompl_tactical modules imported anywhere in a module (top level or inside functions)."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base[: len(base) - node.level + 1] + (node.module.split(".") if node.module else [])
            else:
                parts = (node.module or "").split(".")
            if parts and parts[0] == "ompl_tactical":
                mod = ".".join(parts)
                out.add(mod)
                for alias in node.names:  # `from . import x` names a module
                    if f"{mod}.{alias.name}" in _ALL:
                        out.add(f"{mod}.{alias.name}")
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("ompl_tactical")}
    return out


_ALL = _modules()


def _unit(mod: str) -> str:
    """The layer unit of a module: its top-level subpackage or module under ompl_tactical."""
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_no_upward_imports():
    bad = []
    for name, path in _ALL.items():
        u = _unit(name)
        for imp in _imports(name, path):
            v = _unit(imp)
            if v != u and RANK[v] >= RANK[u]:
                bad.append(f"{name} imports {imp} ({u} is layer {RANK[u]}, {v} layer {RANK[v]})")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    names = sorted(_ALL)
    index = {n: i for i, n in enumerate(names)}
    edges = []
    for name, path in _ALL.items():
        for imp in _imports(name, path):
            target = imp if imp in index else f"{imp}.__init__" if f"{imp}.__init__" in index else None
            # a package's __init__ importing its own modules is how packages work, not a cycle
            if target and not (name.endswith("__init__") and target.startswith(name[: -len("__init__")])):
                edges.append((index[name], index[target]))
    rows, cols = zip(*edges)
    g = coo_matrix(([1] * len(edges), (rows, cols)), shape=(len(names), len(names)))
    n, comp = connected_components(g, directed=True, connection="strong")
    cycles = [[names[i] for i in range(len(names)) if comp[i] == c] for c in range(n)]
    cycles = [c for c in cycles if len(c) > 1]
    assert not cycles, cycles


def test_public_names_are_documented_and_private_modules_are_underscored():
    missing, leaked = [], []
    for name in sorted(_ALL):
        if "._" in name and not name.endswith("__init__") and not name.endswith("__main__"):
            continue  # private module
        mod = importlib.import_module(name.removesuffix(".__init__"))
        for attr in getattr(mod, "__all__", []):
            if attr.startswith("_") and attr != "__version__":
                leaked.append(f"{name}.{attr}")
            obj = getattr(mod, attr)
            if inspect.isclass(obj):  # its own docstring, not an inherited or dataclass-made one
                doc = obj.__dict__.get("__doc__") or ""
                if not doc.strip() or doc.startswith(f"{obj.__name__}("):
                    missing.append(f"{name}.{attr}")
            elif inspect.isfunction(obj) and not inspect.getdoc(obj):
                missing.append(f"{name}.{attr}")
    assert not leaked, leaked
    assert not missing, "\n".join(missing)


def test_top_level_api_gives_the_nouns():
    for noun in ("read_cloud", "segment_cloud", "build_terrain_map", "TacticalPlanner", "plan", "mission_config",
                 "load_config", "build_trajectory", "TerrainProblem", "GuidanceLoop", "TacticalError",
                 "PlanStatus", "DriveStatus", "TraversabilityMap"):
        assert noun in ompl_tactical.__all__
        assert getattr(ompl_tactical, noun) is not None
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        ompl_tactical.nope  # noqa: B018


def test_import_is_quiet_and_light():
    code = (
        "import sys, time; t = time.perf_counter(); import ompl_tactical; dt = time.perf_counter() - t;"
        "heavy = [m for m in ('open3d', 'ompl', 'fcl', 'matplotlib', 'laspy', 'scipy', 'numba') if m in sys.modules];"
        "print(repr(heavy), dt < 1.0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stderr == ""
    assert out.stdout.strip() == "[] True"


def test_help_and_version_import_nothing_heavy():
    code = (
        "import sys, contextlib, io\n"
        "from ompl_tactical.cli.main import main\n"
        "for argv in (['--help'], ['--version'], ['benchmark', '--help']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()):\n"
        "        try:\n"
        "            main(argv)\n"
        "        except SystemExit:\n"
        "            pass\n"
        "print(sorted(m for m in ('ompl', 'numba', 'open3d', 'fcl', 'matplotlib') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_version_and_python_m():
    out = subprocess.run([sys.executable, "-m", "ompl_tactical", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"ompl-tactical {ompl_tactical.__version__}"
    out = subprocess.run([sys.executable, "-m", "ompl_tactical", "plan", "nope.ply", "--mission", "mission1",
                          "--out", "x"], capture_output=True, text=True)
    assert out.returncode == 2 and "nope.ply" in out.stderr and "Traceback" not in out.stderr


def test_packaged_configs_and_markers():
    from ompl_tactical.config import (
        DEFAULT_CONFIG_PATH,
        MISSIONS_DIR,
        TacticalConfig,
        load_config,
    )

    assert DEFAULT_CONFIG_PATH.is_file() and DEFAULT_CONFIG_PATH.parent.parent == PKG
    assert load_config(DEFAULT_CONFIG_PATH) == TacticalConfig()
    assert sorted(p.stem for p in MISSIONS_DIR.glob("*.yaml")) == sorted(
        ["covert", "mission1", "mission2", "mission3", "mission4", "mission5", "reckless", "tactical"])
    assert (PKG / "py.typed").is_file()


@pytest.mark.slow
def test_wheel_ships_configs_and_loads_them(tmp_path):
    """Built as a wheel and installed elsewhere, the package finds its own configuration."""
    root = PKG.parent
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(root)],
                   check=True, capture_output=True)
    wheel = next(tmp_path.glob("ompl_tactical-*.whl"))
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    code = ("import ompl_tactical.config as c, ompl_tactical.planning as p;"
            "assert c.load_config(c.DEFAULT_CONFIG_PATH) == c.TacticalConfig();"
            "assert p.mission_config('mission5').planner.mu2 == 0.9;"
            "assert p.mission_config(c.MISSIONS_DIR / 'mission5.yaml').planner.mu2 == 0.9;"
            "print(c.__file__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().startswith(str(target))



def test_stage_bar_names_each_stage_on_a_terminal_and_is_silent_otherwise(monkeypatch):
    import io

    from ompl_tactical._progress import StageBar

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    for stream, shown in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        with StageBar("terrain", ["read", "segment", "graph"]) as bar:
            bar.stage("read")
            bar.stage("segment")
            bar.detail("tile 2 of 5")
            bar.stage("graph")
        text = stream.getvalue()
        assert ("terrain: segment" in text and "2/3" in text) is shown, text
        assert ("terrain: segment (tile 2 of 5)" in text) is shown, text
        assert set(bar.peak_rss_gb) == {"read", "segment", "graph"}  # a detail is no stage of its own


_OPEN3D_WARNS = "o3d.io.read_point_cloud('missing.xyzzy')"  # Open3D warns: unknown file extension


@pytest.mark.parametrize("imported_before", [False, True])
def test_open3d_quiet_silences_open3d_whenever_it_is_imported(imported_before):
    """The CLI's Open3D quieting no longer imports Open3D (~1 s that ``plan`` on a saved map does
    not need): imported inside the block, Open3D is quiet at once, and its level is put back after."""
    code = (
        "import sys\n"
        f"{'import open3d' if imported_before else ''}\n"
        "from ompl_tactical._quiet import open3d_quiet\n"
        "with open3d_quiet():\n"
        "    print('open3d' in sys.modules, flush=True)\n"
        "    import open3d as o3d\n"
        f"    {_OPEN3D_WARNS}\n"
        "    inside = o3d.utility.get_verbosity_level()\n"
        "print(inside == o3d.utility.VerbosityLevel.Error, "
        "o3d.utility.get_verbosity_level() == o3d.utility.VerbosityLevel.Info)\n"
        "print(sum(type(f).__name__ == '_QuietWhenImported' for f in sys.meta_path))\n"
        f"{_OPEN3D_WARNS}\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:3] == [str(imported_before), "True True", "0"]
    # quiet inside the block; the same call after it warns (the level was put back)
    assert (out.stdout + out.stderr).count("unknown file extension") == 1, out  # Open3D prints on stdout


def test_open3d_quiet_verbose_leaves_open3d_as_it_is():
    code = ("from ompl_tactical._quiet import open3d_quiet\n"
            "with open3d_quiet(verbose=True):\n"
            "    import open3d as o3d\n"
            f"    {_OPEN3D_WARNS}\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "unknown file extension" in out.stdout + out.stderr, out
