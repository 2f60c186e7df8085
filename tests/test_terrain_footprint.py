import numpy as np
import pytest

from ompl_tactical.config import VehicleConfig
from ompl_tactical.pointcloud import prepare_cloud
from ompl_tactical.terrain import build_terrain_map
from ompl_tactical.terrain._traversability_kernels import heading_bin
from ompl_tactical.terrain.footprint import HEADING_BINS, FootprintGrid

pytest.importorskip("fcl")


@pytest.fixture(scope="module")
def wall_map():
    """Flat ground 0..40 m; a 2 m thick wall filling x in [29, 31] for y in [5, 35]."""
    rng = np.random.default_rng(0)
    g = rng.uniform([0, 0], [40, 40], (30000, 2))
    ground = np.column_stack([g, np.zeros(len(g))])
    wall = np.column_stack([rng.uniform(29.0, 31.0, 20000), rng.uniform(5, 35, 20000), rng.uniform(0.3, 1.5, 20000)])
    labels = np.r_[np.zeros(len(ground)), np.ones(len(wall))].astype(np.int8)
    return build_terrain_map(prepare_cloud(np.vstack([ground, wall]), labels), labels)


def test_heading_bins():
    assert heading_bin(1.0, 0.0, HEADING_BINS) == 0
    assert heading_bin(-1.0, 0.0, HEADING_BINS) == 0  # a half turn is the same box
    assert heading_bin(0.0, 1.0, HEADING_BINS) == HEADING_BINS // 2
    assert heading_bin(1.0, 1e-9, HEADING_BINS) == heading_bin(1.0, -1e-9, HEADING_BINS) == 0


def test_fcl_box_depends_on_heading_near_a_wall(wall_map):
    fg = FootprintGrid.build(wall_map, VehicleConfig(length_m=3.0, width_m=2.0))
    assert fg.fcl_checks > 0 and fg.band_cells > 0
    r, c, _ = wall_map.voxels.grid.index(np.array([[27.5, 20.0]]))  # 1.5 m from the wall face
    along_x, along_y = fg.valid[r[0], c[0], 0], fg.valid[r[0], c[0], HEADING_BINS // 2]
    assert along_y and not along_x  # parallel to the wall it fits; nose-on, 1.5 m half length hits
    far = wall_map.voxels.grid.index(np.array([[10.5, 20.5]]))
    assert fg.valid[far[0][0], far[1][0]].all()
    inside = wall_map.voxels.grid.index(np.array([[30.0, 20.0]]))
    assert not fg.valid[inside[0][0], inside[1][0]].any()
    # a smaller vehicle fits nose-on at the same spot
    small = FootprintGrid.build(wall_map, VehicleConfig(length_m=2.0, width_m=1.6, height_m=1.5))
    assert small.valid[r[0], c[0], 0]


def test_canopy_above_the_box_does_not_block():
    rng = np.random.default_rng(1)
    g = rng.uniform([0, 0], [30, 30], (20000, 2))
    ground = np.column_stack([g, np.zeros(len(g))])
    trunk = np.column_stack([rng.uniform(14.9, 15.1, 500), rng.uniform(14.9, 15.1, 500), rng.uniform(0.3, 3, 500)])
    crown = np.column_stack([rng.uniform(12, 18, 3000), rng.uniform(12, 18, 3000), rng.uniform(3.0, 5.0, 3000)])
    pts = np.vstack([ground, trunk, crown])
    labels = np.r_[np.zeros(len(ground)), np.ones(3500)].astype(np.int8)
    tmap = build_terrain_map(prepare_cloud(pts, labels), labels)
    fg = FootprintGrid.build(tmap, VehicleConfig())
    r, c, _ = tmap.voxels.grid.index(np.array([[17.5, 15.5], [12.5, 15.5]]))
    assert fg.valid[r, c].any(axis=1).all()  # under the crown, next to the trunk, the box fits
    rt, ct, _ = tmap.voxels.grid.index(np.array([[15.0, 15.0]]))
    assert not fg.valid[rt[0], ct[0]].any()


def test_ctrl_c_inside_an_fcl_callback_is_an_interrupt(wall_map, monkeypatch, capfd):
    """Regression (found by the Ctrl-C test at a random moment of `benchmark`): a SIGINT landing
    in FCL's collision callback was swallowed by its Cython wrapper, printed as a traceback, and
    the build went on. Deferred, it stops the build as a KeyboardInterrupt with nothing printed."""
    import os
    import signal

    import fcl

    real = fcl.defaultCollisionCallback
    calls = [0]

    def interrupted(*args):
        calls[0] += 1
        if calls[0] == 5:
            os.kill(os.getpid(), signal.SIGINT)
        return real(*args)

    monkeypatch.setattr(fcl, "defaultCollisionCallback", interrupted)
    with pytest.raises(KeyboardInterrupt):
        FootprintGrid.build(wall_map, VehicleConfig(length_m=3.0, width_m=2.0))
    stopped_at = calls[0]
    calls[0] = 10**9  # past the trigger: a whole build, counted from 10**9
    FootprintGrid.build(wall_map, VehicleConfig(length_m=3.0, width_m=2.0))
    whole = calls[0] - 10**9
    assert 5 <= stopped_at < whole / 2, (stopped_at, whole)  # stopped soon after the signal
    assert "Traceback" not in capfd.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_signal_recorded_in_the_last_cell_is_raised_as_its_own_handler_would(monkeypatch):
    """After the deferral ends (the build's last cell), a recorded SIGTERM still goes to the handler
    it replaced (the CLI's: exit 143), not a generic KeyboardInterrupt."""
    import signal

    from ompl_tactical._signals import DeferredSignals

    class Term(Exception):
        pass

    def on_term(signum, frame):
        raise Term

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        with DeferredSignals() as deferred:
            signal.raise_signal(signal.SIGTERM)  # recorded, not raised
        assert signal.getsignal(signal.SIGTERM) is on_term
        with pytest.raises(Term):
            deferred.raise_if_any()
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_box_poses_are_rotations_along_the_terrain_normal_and_heading():
    """The vectorised poses of the FCL box: proper rotations, body z the terrain normal, body x
    the heading bin's direction projected on the terrain plane; no pose where the normal is unknown."""
    from ompl_tactical.terrain.footprint import _box_poses

    rng = np.random.default_rng(5)
    n = rng.normal([0, 0, 1], 0.3, (200, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    n[7] = np.nan
    angles = np.arange(8) * np.pi / 8
    rots, centres, ok = _box_poses(rng.uniform(0, 50, (200, 2)), rng.uniform(0, 5, 200), n, angles, 0.9)
    assert not ok[7] and ok.sum() == 199
    R = rots[ok]
    eye = np.einsum("kbji,kbjl->kbil", R, R)
    assert np.allclose(eye, np.eye(3), atol=1e-12) and np.allclose(np.linalg.det(R), 1.0)
    assert np.allclose(R[:, :, :, 2], n[ok][:, None, :])
    fwd = np.stack([np.cos(angles), np.sin(angles), np.zeros(8)], 1)
    x = R[:, :, :, 0]
    assert (np.einsum("kbi,bi->kb", x, fwd) > 0).all()  # forward, and in the plane of the heading and the normal
    coplanar = np.linalg.det(np.stack([x, np.broadcast_to(fwd, x.shape), R[:, :, :, 2]], axis=3))
    assert np.allclose(coplanar, 0.0, atol=1e-12)
