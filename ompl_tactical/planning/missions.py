"""The paper's Table I missions and the Section II-C presets, as planner configurations.

The packaged ``configs/missions/*.yaml`` (:data:`~ompl_tactical.config.MISSIONS_DIR`) hold
the same values (a test checks they agree); a name given to ``--mission`` resolves
here, a path is loaded as a YAML configuration laid over the base configuration.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..config import TacticalConfig, load_config
from ..errors import ConfigError

__all__ = ["TABLE_I", "PRESETS", "COVERT", "mission_config", "TABLE_I_LENGTHS_M"]

#: Table I: (mu1, mu2, mu3) per mission.
TABLE_I: dict[str, tuple[float, float, float]] = {
    "mission1": (2.00, 0.00, 2.00),
    "mission2": (1.50, 0.25, 1.00),
    "mission3": (0.10, 0.50, 0.50),
    "mission4": (0.50, 0.60, 0.10),
    "mission5": (1.00, 0.90, 0.70),
}

#: The path lengths Table I reports, metres.
TABLE_I_LENGTHS_M = {"mission1": 456.0, "mission2": 507.0, "mission3": 492.0, "mission4": 509.0,
                     "mission5": 516.0}

#: Named presets inside the ranges of Section II-C.
PRESETS: dict[str, tuple[float, float, float]] = {
    "reckless": (2.0, 0.2, 1.5),  # mu1 in (1, inf), mu2 in [0, 0.5], mu3 in (0.7, inf)
    "tactical": (0.5, 0.8, 0.3),  # mu1 in (0, 1), mu2 in (0.5, 1], mu3 in (0, 0.7)
}

#: Missions with the exposure term (issue 16): (mu1, mu2, mu3, mu4). ``covert`` is mission 1's
#: cost (length: mu2 = 0, kappa = 1) plus 20 x the visibility prior. On the built-in world
#: (vantage prior, 20 evaluation seeds, three prior seeds) mission 5's kappa made the paths more
#: exposed (it coasts cover, and cover edges are what vantage points overlook: 1.12x mission 1's
#: share) and with it the exposure term gained 2-3 %; on length alone, weights 5-30 gave
#: 0.93-0.99x mission 1's share at 1.01-1.05x its length, their means over prior seeds within
#: 0.004 of each other; online (a coarser, partial prior) 20 gave 0.96x, 10 1.00x (README).
COVERT: dict[str, tuple[float, float, float, float]] = {
    "covert": (2.0, 0.0, 2.0, 20.0),
}


def mission_config(mission: str | Path, base: TacticalConfig | None = None) -> TacticalConfig:
    """A full configuration for a mission name (``mission1``..``mission5``, ``reckless``,
    ``tactical``, ``covert``) or a YAML file; both keep ``base``'s other fields (a file overrides
    only what it sets)."""
    base = base or TacticalConfig()
    if not isinstance(mission, (str, Path)):
        raise ConfigError(f"`mission` must be a mission name or a YAML file path, got {mission!r}")
    key = str(mission)
    table = {**{k: (*v, 0.0) for k, v in {**TABLE_I, **PRESETS}.items()}, **COVERT}
    if key in table:  # a named mission is its own cost: the paper's (mu4 = 0) or the covert preset's
        mu1, mu2, mu3, mu4 = table[key]
        return replace(base, name=key, planner=replace(base.planner, mu1=mu1, mu2=mu2, mu3=mu3, mu4=mu4))
    path = Path(mission)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise ConfigError(f"`mission` must be a YAML file or one of {', '.join(table)}, got {key!r}")
    cfg = load_config(path, base=replace(base, name=""))
    _require_mu(path)
    return cfg if cfg.name else replace(cfg, name=path.stem)


def _require_mu(path: Path) -> None:
    """A mission file must set kappa's three parameters itself, not inherit defaults."""
    from .._yaml import load_yaml

    data = load_yaml(path.read_text()) or {}  # read (and checked) once already by load_config
    planner = data.get("planner") if isinstance(data, dict) else None
    missing = [k for k in ("mu1", "mu2", "mu3") if not isinstance(planner, dict) or k not in planner]
    if missing:
        raise ConfigError(f"{path}: mission files must set {', '.join('planner.' + k for k in missing)}")


