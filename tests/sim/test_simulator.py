from __future__ import annotations

import math

import numpy as np
import pytest

from floorline.geometry.camera import backproject_to_floor, project_world
from floorline.rig import RigConfig
from floorline.sim import Simulator
from floorline.sim.scene import WALL_TILE_M
from floorline.worlds.schema import Obstacle

WALL_X = 3.0  # wall centre line; its face towards the robot is at x = 2.95


@pytest.fixture(scope="module")
def marker_sim(tex_dir, simkit):
    """No walls; one small red sphere hovering at a known point (0.05 m radius)."""
    world = simkit.make_world(
        floor_texture=simkit.grey_png(tex_dir / "grey.png"),
        obstacles=[Obstacle("sphere", (2.0, 0.3, 0.0), radius=0.05, color=(1.0, 0.0, 0.0))],
        start=(0.0, 0.0, 0.0),
    )
    sim = Simulator(world, simkit.small_rig(320, 240, fx=260.0, fy=240.0, cx=150.3, cy=131.7, tilt_deg=15.0))
    yield sim
    sim.close()


def _centroid(mask):
    v, u = np.nonzero(mask)
    return np.array([u.mean(), v.mean()])


@pytest.mark.parametrize(
    "pose",
    [(0.0, 0.0, 0.0), (0.5, 0.4, 0.3), (1.0, -0.3, 0.35), (0.2, 1.0, -0.45), (-0.5, 0.0, 0.1)],
)
def test_sphere_renders_where_geometry_projects_it(marker_sim, pose):
    sim = marker_sim
    sim.set_pose(pose)
    ids = sim.render_geom_ids()
    owner = np.where(ids >= 0, sim.geom_obstacle[np.maximum(ids, 0)], -3)
    mask = owner == 0
    assert mask.sum() > 20
    centre = np.array([2.0, 0.3, 0.05])
    uv, ok = project_world(sim.rig.camera.model(), sim.T_world_optical(), centre[None])
    assert ok[0]
    err = np.linalg.norm(_centroid(mask) - uv[0])
    assert err < 0.5, f"rendered centroid {_centroid(mask)} vs projection {uv[0]}"


def test_default_rig_640x480_projection(tex_dir, simkit):
    """The default 640×480 rig: a sphere's rendered centroid against the projection."""
    world = simkit.make_world(
        floor_texture=simkit.grey_png(tex_dir / "grey.png"),
        obstacles=[Obstacle("sphere", (1.5, -0.4, 0.0), radius=0.04, color=(1.0, 0.0, 0.0))],
    )
    with Simulator(world, RigConfig()) as sim:
        for pose in [(0.0, 0.0, 0.0), (0.3, -0.1, -0.4)]:
            sim.set_pose(pose)
            ids = sim.render_geom_ids()
            mask = (ids >= 0) & (sim.geom_obstacle[np.maximum(ids, 0)] == 0)
            uv, _ = project_world(sim.rig.camera.model(), sim.T_world_optical(), [[1.5, -0.4, 0.04]])
            assert np.linalg.norm(_centroid(mask) - uv[0]) < 0.5
        r = sim.render()
        assert r.rgb.shape == (480, 640, 3) and r.rgb.dtype == np.uint8
        assert r.floor.shape == (480, 640) and r.floor.dtype == np.bool_


@pytest.fixture(scope="module")
def wall_sim(tex_dir, simkit):
    """A long wall across the view at x = 3, floor tiles of 0.5 m with stripes, striped wall."""
    stripes = simkit.stripes_png(tex_dir / "stripes.png")
    world = simkit.make_world(
        # The far wall behind (x = -9, beyond the 8 m lidar range) only sizes the floor.
        segments=[(WALL_X, -6.0, WALL_X, 6.0), (-9.0, -6.0, -9.0, 6.0)],
        floor_texture=stripes,
        tile_m=0.5,
        obstacles=[Obstacle("cylinder", (1.5, 0.0, 0.0), radius=0.15, height=0.6, appear_s=1.0)],
    )
    sim = Simulator(world, simkit.small_rig(noise=0.01), seed=4)
    yield sim
    sim.close()


def test_lidar_wall_distance_within_noise(wall_sim):
    sim = wall_sim
    sim.reset((0.0, 0.0, 0.0))
    ang = sim.rig.lidar.angles()
    r = sim.scan()
    assert r.dtype == np.float32 and r.shape == ang.shape
    front = np.abs(ang) < math.radians(50)
    expected = (WALL_X - 0.05) / np.cos(ang[front])
    resid = r[front] - expected
    assert np.all(np.isfinite(r[front]))
    assert abs(resid.mean()) < 4 * 0.01 / math.sqrt(front.sum())
    assert 0.008 < resid.std() < 0.012
    # Nothing behind the robot: no return.
    assert np.all(np.isinf(r[np.abs(ang) > math.radians(100)]))


def test_lidar_range_limits_and_seed(tex_dir, simkit):
    world = simkit.make_world(
        segments=[(WALL_X, -6.0, WALL_X, 6.0)], floor_texture=simkit.grey_png(tex_dir / "g.png")
    )
    rig = simkit.small_rig(noise=0.01)
    from dataclasses import replace

    far = RigConfig(rig.camera, replace(rig.lidar, range_max_m=2.0), rig.robot)
    with Simulator(world, far) as sim:
        assert np.all(np.isinf(sim.scan()))  # the wall at 2.95 m is beyond 2 m
    near = RigConfig(rig.camera, replace(rig.lidar, range_min_m=3.2), rig.robot)
    with Simulator(world, near) as sim:
        r = sim.scan()
        ang = sim.rig.lidar.angles()
        assert np.all(np.isinf(r[np.abs(ang) < math.radians(10)]))  # 2.95..3.0 m < range_min
        assert np.all(np.isfinite(r[(np.abs(ang) > math.radians(30)) & (np.abs(ang) < math.radians(60))]))
    a, b, c = (Simulator(world, rig, seed=s) for s in (1, 1, 2))
    ra, rb, rc = a.scan(), b.scan(), c.scan()
    np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(ra, rc)


def test_floor_mask_below_wall_base(wall_sim):
    sim = wall_sim
    sim.reset((0.0, 0.0, 0.0))
    r = sim.render()
    cam = sim.rig.camera.model()
    H, W = r.floor.shape
    # The wall base line on the floor (x = 2.95, z = 0) projected into every column.
    ys = np.linspace(-3.0, 3.0, 2001)
    uv, ok = project_world(cam, sim.T_world_optical(), np.column_stack([np.full_like(ys, 2.95), ys, 0 * ys]))
    vb = np.interp(np.arange(W), uv[ok, 0][::-1], uv[ok, 1][::-1])
    rows = np.arange(H)[:, None]
    assert np.all(r.floor[rows > vb + 1.0])
    assert not np.any(r.floor[rows < vb - 1.0])
    # The RGB image is not blank and the mask is neither all nor nothing.
    assert r.rgb.std() > 10 and 0.2 < r.floor.mean() < 0.9
    # A camera-only render skips the ground truth and gives the same image.
    rgb_only = sim.render(floor=False)
    assert rgb_only.floor is None
    np.testing.assert_array_equal(rgb_only.rgb, r.rgb)


def _period_coherence(coord, bright, period):
    s = 2.0 * bright - 1.0
    return abs(np.mean(s * np.exp(2j * np.pi * coord / period)))


@pytest.mark.parametrize("tile", [0.25, 0.5])
def test_floor_texture_tiles_in_metres(tex_dir, simkit, tile):
    """Floor pixels back-projected to the floor: brightness is a square wave of period tile_m."""
    world = simkit.make_world(
        segments=[(WALL_X, -6.0, WALL_X, 6.0), (-9.0, -6.0, -9.0, 6.0)],
        floor_texture=simkit.stripes_png(tex_dir / "stripes.png"),
        tile_m=tile,
    )
    # A camera looking steeply down sees a few metres of floor sharply.
    rig = simkit.small_rig(160, 120, fx=100.0, fy=100.0, cx=80.0, cy=60.0, tilt_deg=60.0, cam_height=1.5)
    with Simulator(world, rig) as sim:
        sim.set_pose((-1.0, 0.3, 0.2))
        r = sim.render()
        v, u = np.nonzero(r.floor)
        pts, ok = backproject_to_floor(
            sim.rig.camera.model(), sim.T_world_optical(), np.column_stack([u, v]).astype(float)
        )
    g = r.rgb[v, u].mean(axis=1)
    bright = (g > np.median(g)).astype(float)
    periods = np.linspace(0.15, 1.2, 211)
    coh = np.array([[_period_coherence(pts[ok, k], bright[ok], p) for p in periods] for k in (0, 1)])
    k, i = np.unravel_index(np.argmax(coh), coh.shape)
    assert abs(periods[i] - tile) < 0.03 * tile
    assert coh[k, i] > 0.5  # an ideal square wave gives 2/π ≈ 0.64


def test_wall_texture_tiles_in_metres(wall_sim):
    """Wall pixels intersected with the wall plane x = 2.95: period WALL_TILE_M along the wall."""
    sim = wall_sim
    sim.reset((0.0, 0.0, 0.0))
    r = sim.render()
    ids = sim.render_geom_ids()
    wall = (ids >= 0) & (sim.geom_obstacle[np.maximum(ids, 0)] == -1)
    v, u = np.nonzero(wall)
    T = sim.T_world_optical()
    d = (
        sim.rig.camera.model().pixel_rays(np.column_stack([u, v]).astype(float), undistort=False)
        @ T[:3, :3].T
    )
    t = (2.95 - T[0, 3]) / d[:, 0]
    hit = T[:3, 3] + t[:, None] * d
    g = r.rgb[v, u].mean(axis=1)
    bright = (g > np.median(g)).astype(float)
    assert _period_coherence(hit[:, 1], bright, WALL_TILE_M) > 0.5
    assert max(_period_coherence(hit[:, 1], bright, p) for p in (0.5 * WALL_TILE_M, 2 * WALL_TILE_M)) < 0.15


def test_appear_s_hides_then_shows(wall_sim):
    sim = wall_sim
    sim.reset((0.0, 0.0, 0.0))
    ang = sim.rig.lidar.angles()
    ahead = np.abs(ang) < math.radians(2)
    cam = sim.rig.camera.model()
    uv, _ = project_world(cam, sim.T_world_optical(), [[1.5 - 0.15, 0.0, 0.3]])
    u, v = (round(float(c)) for c in uv[0])
    # Before appear_s: not seen by the lidar, not in the image, not in the clearance.
    assert sim.hidden_obstacles == {0}
    assert np.all(sim.scan()[ahead] > 2.9)
    ids = sim.render_geom_ids()
    assert sim.geom_obstacle[ids[v, u]] != 0
    assert sim.clearance() == pytest.approx(2.95)
    assert not sim.step(0.0, 0.0, 0.6)
    assert sim.hidden_obstacles == {0}
    # After: the cylinder is everywhere.
    assert not sim.step(0.0, 0.0, 0.5)
    assert sim.time_s == pytest.approx(1.1) and sim.hidden_obstacles == set()
    np.testing.assert_allclose(sim.scan()[ahead], 1.35, atol=0.05)
    assert sim.geom_obstacle[sim.render_geom_ids()[v, u]] == 0
    assert sim.clearance() == pytest.approx(1.35)
    sim.reset()
    assert sim.hidden_obstacles == {0} and sim.time_s == 0.0


def test_step_follows_arc_and_stops_at_wall(wall_sim):
    sim = wall_sim
    sim.reset((0.0, -1.0, 0.0))
    sim.time_s = 5.0  # the cylinder at x = 1.5 is there; drive along y = -1, clear of it
    from floorline.sim.kinematics import arc_step

    p0 = sim.pose()
    assert not sim.step(0.3, 0.2, 1.0)
    np.testing.assert_allclose(sim.pose(), arc_step(p0, 0.3, 0.2, 1.0), atol=1e-12)
    # Commands beyond the rig's limits are clipped (0.5 m/s).
    sim.set_pose((0.0, -1.0, 0.0))
    assert not sim.step(5.0, 0.0, 1.0)
    np.testing.assert_allclose(sim.pose(), [0.5, -1.0, 0.0], atol=1e-12)
    # Straight into the wall at x = 2.95: stops with the disc just clear of it.
    collided = False
    for _ in range(100):
        collided = sim.step(0.5, 0.0, 0.1)
        if collided:
            break
    assert collided
    x = sim.pose()[0]
    assert 2.95 - 0.2 - 0.02 <= x < 2.95 - 0.2
    assert not sim.in_collision()
    sim.set_pose((2.9, -1.0, 0.0))
    assert sim.in_collision() and sim.clearance() == pytest.approx(0.05)


def test_mesh_obstacle_placed_by_its_frame(tex_dir, simkit):
    """An OBJ cube whose frame is at a corner (x, y in 0..0.4, z in 0..0.5) placed at (2, -0.2)."""
    obj = tex_dir / "corner_cube.obj"
    verts = [(x, y, z) for x in (0, 0.4) for y in (0, 0.4) for z in (0, 0.5)]
    faces = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    obj.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in verts)
        + "".join("f " + " ".join(map(str, f)) + "\n" for f in faces)
    )
    world = simkit.make_world(
        floor_texture=simkit.grey_png(tex_dir / "grey.png"),
        obstacles=[Obstacle("mesh", (2.0, -0.2, 0.0), file=str(obj), color=(0.2, 0.8, 0.2))],
    )
    with Simulator(world, simkit.small_rig(noise=0.0)) as sim:
        ang = sim.rig.lidar.angles()
        np.testing.assert_allclose(sim.scan()[np.abs(ang) < 1e-9], 2.0, atol=1e-5)
        assert sim.clearance() == pytest.approx(2.0)
        ids = sim.render_geom_ids()
        assert (sim.geom_obstacle[ids[ids >= 0]] == 0).sum() > 50


def test_shadow_override(tex_dir, simkit):
    world = simkit.make_world(
        floor_texture=simkit.grey_png(tex_dir / "grey.png"),
        shadows=True,
        obstacles=[Obstacle("box", (1.5, 0.0, 0.0), size=(0.3, 0.3, 0.3))],
    )
    with Simulator(world, simkit.small_rig()) as a, Simulator(world, simkit.small_rig(), shadows=False) as b:
        assert a.shadows and not b.shadows
        assert bool(a.model.light_castshadow[0]) and not bool(b.model.light_castshadow[0])
        ra, rb = a.render(), b.render()
        np.testing.assert_array_equal(ra.floor, rb.floor)
        # The shadow darkens some floor pixels only where shadows are on.
        diff = rb.rgb.astype(int).sum(axis=2) - ra.rgb.astype(int).sum(axis=2)
        assert (diff[ra.floor] > 30).sum() > 20


def test_an_obstacle_never_appears_on_top_of_the_robot(wall_sim):
    """The cylinder is due at 1 s; while the robot stands on its spot it waits, then appears once the
    robot has left (the referee must not score an appearance as a collision)."""
    sim = wall_sim
    sim.reset((1.5, 0.0, 0.0))  # standing where the cylinder will appear
    assert not sim.step(0.0, 0.0, 1.5)
    assert sim.time_s > 1.0 and sim.hidden_obstacles == {0}
    assert not sim.in_collision()
    sim.set_pose((1.5, -1.0, 0.0))  # well clear: 1 m − 0.15 m > radius + 0.1 m
    sim.step(0.0, 0.0, 0.05)
    assert sim.hidden_obstacles == set()
    assert sim.clearance() == pytest.approx(1.0 - 0.15, abs=1e-6)
    sim.reset()


def test_floor_under_an_overhang_is_not_drivable(tex_dir, simkit):
    """A 0.3 m ball resting at x = 2: the camera sees floor beneath its lower half up to x ≈ 1.98, but
    the robot meets the ball at its equator, x = 2 − 0.3 (closed form). The ground-truth floor stops
    there; a box's floor junction, which hides nothing, stays where the floor meets its face."""
    from floorline.labeling import ground_truth_mask
    from floorline.perception.column_scan import key_obstacle_pixels

    world = simkit.make_world(
        floor_texture=simkit.grey_png(tex_dir / "grey.png"),
        obstacles=[
            Obstacle("sphere", (2.0, 0.0, 0.0), radius=0.3, color=(1.0, 0.0, 0.0)),
            Obstacle("box", (2.5, 0.9, 0.0), size=(0.6, 0.6, 0.5), color=(0.0, 0.0, 1.0)),
        ],
    )
    with Simulator(world, RigConfig()) as sim:
        for x0 in (0.0, 0.6):
            sim.set_pose((x0, 0.0, 0.0))
            cam = sim.rig.camera.model()
            rows, has = key_obstacle_pixels(ground_truth_mask(sim.render().floor))
            # the ball's centre column, and the box's (its near face at x = 2.2, centre y = 0.9)
            u_ball = round(float(project_world(cam, sim.T_world_optical(), [[1.7, 0.0, 0.0]])[0][0, 0]))
            u_box = round(float(project_world(cam, sim.T_world_optical(), [[2.2, 0.9, 0.0]])[0][0, 0]))
            pts, ok = backproject_to_floor(
                cam, sim.T_world_optical(), [[u_ball, rows[u_ball]], [u_box, rows[u_box]]]
            )
            assert has[u_ball] and has[u_box] and ok.all()
            # one image row spans under 3 cm of floor at these ranges
            assert 1.7 - 0.005 <= pts[0, 0] <= 1.7 + 0.03, pts[0]
            assert 2.2 - 0.005 <= pts[1, 0] <= 2.2 + 0.03, pts[1]
            # the rendered floor plane alone reaches much farther under the ball
            ids = sim.render_geom_ids()
            raw, _ = key_obstacle_pixels(ground_truth_mask(np.isin(ids, sim._scene.floor_geoms)))
            far, _ = backproject_to_floor(cam, sim.T_world_optical(), [[u_ball, raw[u_ball]]])
            assert far[0, 0] > 1.9


def test_floor_under_an_obstacle_yet_to_appear_stays_drivable(tex_dir, simkit):
    """An obstacle hidden until ``appear_s`` neither renders nor takes floor from the ground truth."""
    world = simkit.make_world(
        floor_texture=simkit.grey_png(tex_dir / "grey.png"),
        obstacles=[Obstacle("sphere", (2.0, 0.0, 0.0), radius=0.3, color=(1.0, 0.0, 0.0), appear_s=5.0)],
    )
    with Simulator(world, RigConfig()) as sim:
        cam = sim.rig.camera.model()
        u = round(float(project_world(cam, sim.T_world_optical(), [[1.7, 0.0, 0.0]])[0][0, 0]))
        # the floor points of the centre column from 1.0 m to 2.5 m: all drivable while hidden
        pts = np.column_stack([np.linspace(1.0, 2.5, 16), np.zeros(16), np.zeros(16)])
        uv, ok = project_world(cam, sim.T_world_optical(), pts)
        assert ok.all()
        rows = np.round(uv[:, 1]).astype(int)
        assert sim.render().floor[rows, u].all()
        sim.set_pose((0.0, 0.0, 0.0))
        sim.step(0.0, 0.0, 6.0)  # past appear_s: the ball is there, and the floor beneath it is not
        assert not sim.render().floor[rows[(pts[:, 0] > 1.75) & (pts[:, 0] < 2.25)], u].any()


def test_a_planar_scan_meets_a_coat_stand_at_its_pole_and_the_robot_at_its_base(tex_dir, simkit):
    """A coat stand at x = 2: the 0.2 m scan plane cuts its 1.8 cm pole, so the beam straight ahead
    returns 2 − 0.018 m; the referee's footprint is the 3 cm base disc of radius 0.25 m, so a robot
    centre at x = 1.5 is 0.5 − 0.25 m from it (closed forms of the coat stand's parts)."""
    world = simkit.make_world(
        floor_texture=simkit.grey_png(tex_dir / "grey.png"),
        obstacles=[Obstacle("coatstand", (2.0, 0.0, 0.0), size=(0.5, 0.5, 1.8), color=(0.2, 0.2, 0.2))],
    )
    rig = simkit.small_rig(noise=0.0)
    with Simulator(world, rig) as sim:
        sim.set_pose((0.0, 0.0, 0.0))
        ang = sim.rig.lidar.angles()
        ahead = sim.scan()[np.argmin(np.abs(ang))]
        lidar_x = rig.lidar.forward_m
        assert ahead == pytest.approx(2.0 - 0.018 - lidar_x, abs=2e-3)
        assert sim.clearance((1.5, 0.0)) == pytest.approx(0.5 - 0.25, abs=1e-6)
