import numpy as np
import pytest

from ompl_tactical.config import VehicleConfig
from ompl_tactical.pointcloud import prepare_cloud
from ompl_tactical.terrain import build_terrain_map
from ompl_tactical.terrain._traversability_kernels import heading_bin
from ompl_tactical.terrain.footprint import HEADING_BINS, FootprintGrid, voxel_objects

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


def _rough_map(seed: int):
    """Tilted, bumpy ground with walls, poles and boulders of random sizes and places."""
    rng = np.random.default_rng(seed)
    g = rng.uniform([0, 0], [40, 40], (25000, 2))
    tilt = rng.uniform(-0.3, 0.3, 2)
    z = g @ tilt + 0.3 * np.sin(g[:, 0] / 3.0) * np.cos(g[:, 1] / 4.0)
    ground = np.column_stack([g, z])
    parts = []
    for _ in range(12):
        c = rng.uniform(5, 35, 2)
        ext = rng.uniform([0.1, 0.1], [4.0, 1.0]) if rng.random() < 0.5 else rng.uniform(0.1, 0.6, 2)
        xy = rng.uniform(c - ext, c + ext, (1500, 2))
        parts.append(np.column_stack([xy, xy @ tilt + rng.uniform(0.3, rng.uniform(0.5, 3.0), len(xy))]))
    obs = np.vstack(parts)
    labels = np.r_[np.zeros(len(ground)), np.ones(len(obs))].astype(np.int8)
    return build_terrain_map(prepare_cloud(np.vstack([ground, obs]), labels), labels)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_voxel_bounds_give_the_table_fcl_gives(seed):
    """The numba bounds (face axes, inscribed ball) decide most band poses without FCL and
    never differently: the table equals FCL asked about every pose, on tilted, bumpy ground
    with walls, poles and boulders, for two vehicles and a margin."""
    tmap = _rough_map(seed)
    for vehicle, margin in ((VehicleConfig(), 0.0), (VehicleConfig(length_m=4.5, width_m=2.4, height_m=2.2), 0.3)):
        fast = FootprintGrid.build(tmap, vehicle, margin)
        every = FootprintGrid.build(tmap, vehicle, margin, bounds=False)
        assert every.fcl_checks == fast.fcl_checks + fast.bound_decided > 0
        assert fast.bound_decided > 0.8 * every.fcl_checks  # the bounds do most of the work
        assert np.array_equal(fast.valid, every.valid)
        assert 0 < every.valid.sum() < every.valid.size


@pytest.mark.parametrize("seed", [0, 1])
def test_fcl_sees_every_voxel_that_can_touch_an_asked_pose(monkeypatch, seed):
    """FCL is given only the voxels whose bounding ball meets the box's about an asked pose: the
    same table as with every obstacle voxel registered (tilted, bumpy ground; walls, poles and
    boulders up to 3 m high, whose tops the 3-D test leaves out)."""
    from ompl_tactical.terrain import footprint

    tmap = _rough_map(seed)
    counts = []
    real = footprint.voxel_objects
    monkeypatch.setattr(footprint, "voxel_objects", lambda c, v: counts.append(len(c)) or real(c, v))
    for vehicle in (VehicleConfig(), VehicleConfig(length_m=4.5, width_m=2.4, height_m=2.2)):
        near = FootprintGrid.build(tmap, vehicle, bounds=False)
        with monkeypatch.context() as m:
            m.setattr(footprint, "_near_band", lambda points, centres, radius: np.ones(len(points), bool))
            every = FootprintGrid.build(tmap, vehicle, bounds=False)
        assert np.array_equal(near.valid, every.valid) and near.fcl_checks == every.fcl_checks > 0
        assert 0 < counts[-2] < counts[-1] == len(tmap.distance.points)


def test_box_verdicts_agree_with_fcl_pair_by_pair():
    """Each decided (pose, voxel) verdict of the kernel is FCL's own answer for that pair."""
    import fcl

    from ompl_tactical.terrain._footprint_kernels import (
        COLLIDES,
        FREE,
        box_verdicts,
        voxel_buckets,
    )
    from ompl_tactical.terrain.footprint import _box_poses

    rng = np.random.default_rng(3)
    half, side = np.array([1.5, 1.0, 0.775]), 0.25
    n = rng.normal([0, 0, 1], 0.2, (1, 3))
    n /= np.linalg.norm(n)
    rots, centre, _ = _box_poses(np.zeros((1, 2)), np.zeros(1), n, np.array([rng.uniform(0, np.pi)]), 0.0)
    box = fcl.CollisionObject(fcl.Box(*(2 * half)), fcl.Transform(rots[0, 0], centre[0]))
    seen = {FREE: 0, COLLIDES: 0}
    for p in rng.uniform(-2.2, 2.2, (3000, 3)):
        pts = p[None, :]
        order, starts = voxel_buckets(pts, -3.0, -3.0, 6.0, 1, 1)
        out = np.full((1, 1), -1, np.int8)
        box_verdicts(np.zeros(1, np.int64), rots, centre, half, pts, order, starts, -3.0, -3.0, 6.0, 1, 1, side,
                     1e-6, out)
        if out[0, 0] in seen:
            cube = fcl.CollisionObject(fcl.Box(side, side, side), fcl.Transform(p))
            result = fcl.CollisionResult()
            hit = fcl.collide(box, cube, fcl.CollisionRequest(), result) > 0
            assert hit == (out[0, 0] == COLLIDES), p
            seen[out[0, 0]] += 1
    assert seen[FREE] > 100 and seen[COLLIDES] > 100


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
    with pytest.raises(KeyboardInterrupt):  # every pose to FCL: the bounds leave it too few to stop in
        FootprintGrid.build(wall_map, VehicleConfig(length_m=3.0, width_m=2.0), bounds=False)
    stopped_at = calls[0]
    calls[0] = 10**9  # past the trigger: a whole build, counted from 10**9
    FootprintGrid.build(wall_map, VehicleConfig(length_m=3.0, width_m=2.0), bounds=False)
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
    the heading bin's direction projected on the terrain plane; no pose where the normal or the
    ground height is unknown (so no NaN centre reaches the voxel selection's k-d tree)."""
    from ompl_tactical.terrain.footprint import _box_poses

    rng = np.random.default_rng(5)
    n = rng.normal([0, 0, 1], 0.3, (200, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    n[7] = np.nan
    ground = rng.uniform(0, 5, 200)
    ground[11] = np.nan
    angles = np.arange(8) * np.pi / 8
    rots, centres, ok = _box_poses(rng.uniform(0, 50, (200, 2)), ground, n, angles, 0.9)
    assert not ok[7] and not ok[11] and ok.sum() == 198 and np.isfinite(centres[ok]).all()
    R = rots[ok]
    eye = np.einsum("kbji,kbjl->kbil", R, R)
    assert np.allclose(eye, np.eye(3), atol=1e-12) and np.allclose(np.linalg.det(R), 1.0)
    assert np.allclose(R[:, :, :, 2], n[ok][:, None, :])
    fwd = np.stack([np.cos(angles), np.sin(angles), np.zeros(8)], 1)
    x = R[:, :, :, 0]
    assert (np.einsum("kbi,bi->kb", x, fwd) > 0).all()  # forward, and in the plane of the heading and the normal
    coplanar = np.linalg.det(np.stack([x, np.broadcast_to(fwd, x.shape), R[:, :, :, 2]], axis=3))
    assert np.allclose(coplanar, 0.0, atol=1e-12)


def test_voxel_objects_sharing_one_geometry_outlive_each_other_and_its_name():
    """Regression (python-fcl's lifetimes): the voxel cubes share one ``fcl.Box``; objects freed
    before the others, and the geometry's last Python name gone, leave the rest usable, each
    where it was put (box-box answers as with one geometry per cube)."""
    import gc

    import fcl

    rng = np.random.default_rng(3)
    centres = rng.uniform(-3, 3, size=(400, 3))
    objects = voxel_objects(centres, 0.2)
    assert [tuple(o.getTranslation()) for o in objects[:3]] == [tuple(c) for c in centres[:3]]
    del objects[::2]
    gc.collect()
    probe = fcl.CollisionObject(fcl.Box(1.0, 1.0, 1.0), fcl.Transform())
    request = fcl.CollisionRequest()
    kept = centres[1::2]
    for obj, centre in zip(objects, kept):
        separate = fcl.CollisionObject(fcl.Box(0.2, 0.2, 0.2), fcl.Transform(centre))
        assert fcl.collide(probe, obj, request, fcl.CollisionResult()) == \
            fcl.collide(probe, separate, request, fcl.CollisionResult())
    hits = sum(fcl.collide(probe, o, request, fcl.CollisionResult()) for o in objects)
    assert hits == int(np.sum(np.all(np.abs(kept) <= 0.6, axis=1)))  # boxes of 1 m and 0.2 m touch within 0.6
    del objects
    gc.collect()
