"""HabitatSimulator against the habitat_sim test double (tests/sim/fake_habitat_sim.py), and the
contract tests against the real habitat-sim when it is importable and FASTEQA_HM3D_ROOT and
FASTEQA_HM3D_SCENE name an HM3D root and a scene in it."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from fasteqa.config import CameraConfig
from fasteqa.errors import BackendNotInstalled, SceneError
from fasteqa.sim.base import Simulator, check_simulator
from fasteqa.sim.habitat import HabitatSimulator, resolve_hm3d_scene
from fasteqa.sim.habitat_frames import habitat_start_from_init_pose
from fasteqa.types import HabitatStart, Pose

SMALL = CameraConfig(width=96, height=72)
FLOOR = 0.1  # habitat y of the ground floor
UPPER = 3.1


def _load_fake():
    path = Path(__file__).with_name("fake_habitat_sim.py")
    spec = importlib.util.spec_from_file_location("fake_habitat_sim", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _box(lo, hi, sid, color=(150, 150, 150)):
    return {"min": list(lo), "max": list(hi), "semantic_id": sid, "color": list(color)}


# Habitat coordinates. Room A x 0..4, room B x 4.1..8 (z -4..0), a door in the wall at x 4..4.1 for
# z -2.5..-1.5; a second storey at y 3.1. Our frame: x = x_h, y = -z_h, z = y_h.
BOXES = [
    _box((-0.5, 0.0, -4.5), (8.5, FLOOR, 0.5), 2),  # floor
    _box((-0.5, 2.7, -4.5), (8.5, UPPER, 0.5), 3),  # ceiling / upper floor
    _box((-0.5, 5.7, -4.5), (8.5, 5.8, 0.5), 3),  # upper ceiling
    _box((-0.2, FLOOR, -4.2), (0.0, 2.7, 0.2), 1),  # west wall (A)
    _box((-0.2, FLOOR, -4.2), (4.0, 2.7, -4.0), 1),  # north wall (A)
    _box((-0.2, FLOOR, 0.0), (4.0, 2.7, 0.2), 1),  # south wall (A)
    _box((4.0, FLOOR, -4.2), (8.2, 2.7, -4.0), 11),  # north wall (B)
    _box((4.0, FLOOR, 0.0), (8.2, 2.7, 0.2), 11),  # south wall (B)
    _box((8.0, FLOOR, -4.2), (8.2, 2.7, 0.2), 11),  # east wall (B)
    _box((4.0, FLOOR, -4.0), (4.1, 2.7, -2.5), 11),  # interior wall, north of the door
    _box((4.0, FLOOR, -1.5), (4.1, 2.7, 0.0), 11),  # interior wall, south of the door
    _box((4.0, 2.2, -2.5), (4.1, 2.7, -1.5), 11),  # lintel
    _box((0.0, FLOOR, -4.0), (2.0, 0.9, -3.2), 4, (200, 40, 40)),  # sofa (A)
    _box((3.0, 0.8, -0.3), (3.8, 1.4, 0.0), 6, (20, 20, 20)),  # tv (A)
    _box((7.0, FLOOR, -4.0), (8.0, 0.7, -2.0), 5, (40, 40, 200)),  # bed (B)
    _box((4.3, FLOOR, -0.3), (4.6, 1.0, 0.0), 20, (40, 200, 40)),  # unannotated plant (B)
    _box((3.2, UPPER, -2.0), (3.6, 3.5, -1.5), 9, (250, 250, 250)),  # toilet (upper)
]
WALKABLE = [  # x0, z0, x1, z1, y
    [0.2, -3.0, 3.8, -0.5, FLOOR],  # room A  (9.0 m²)
    [3.8, -2.3, 4.3, -1.7, FLOOR],  # door    (0.3 m²)
    [4.3, -3.8, 6.8, -0.5, FLOOR],  # room B  (8.25 m²)
    [7.2, -1.5, 7.8, -0.5, FLOOR],  # island  (0.6 m²), unreachable
    [0.2, -3.0, 3.0, -1.0, UPPER],  # upper storey (5.6 m²)
]
SEMANTIC_TXT = """HM3D Semantic Annotations
1,AAAAAA,"wall",0
2,BBBBBB,"floor",-1
3,CCCCCC,"ceiling",-1
4,DDDDDD,"sofa",0
5,EEEEEE,"bed",1
6,FFFFFF,"tv",0
9,123456,"toilet",2
11,ABCDEF,"wall",1
"""


def _write_scene(root: Path, split: str, name: str, semantics: bool, navmesh: bool = True) -> None:
    d = root / split / name
    d.mkdir(parents=True)
    sid = name.split("-")[1]
    (d / f"{sid}.basis.glb").write_text(json.dumps({"boxes": BOXES}))
    if navmesh:
        (d / f"{sid}.basis.navmesh").write_text(json.dumps({"walkable": WALKABLE}))
    if semantics:
        (d / f"{sid}.semantic.glb").write_text("fake")
        (d / f"{sid}.semantic.txt").write_text(SEMANTIC_TXT)


@pytest.fixture
def hm3d_root(tmp_path):
    (tmp_path / "hm3d_annotated_basis.scene_dataset_config.json").write_text("{}")
    _write_scene(tmp_path, "train", "00001-FakeScene01", semantics=True)
    _write_scene(tmp_path, "val", "00800-ValScene001", semantics=False)
    _write_scene(tmp_path, "minival", "00801-NoNavmesh01", semantics=False, navmesh=False)
    return tmp_path


@pytest.fixture
def fake(monkeypatch):
    mod = _load_fake()
    monkeypatch.setitem(sys.modules, "habitat_sim", mod)
    return mod


GROUND_START = HabitatStart(position=(2.0, FLOOR, -1.75), rotation_wxyz=(1.0, 0.0, 0.0, 0.0))


@pytest.fixture
def sim(fake, hm3d_root):
    s = HabitatSimulator("00001-FakeScene01", str(hm3d_root), camera=SMALL, start=GROUND_START)
    yield s
    s.close()


def _real_available() -> bool:
    if not (os.environ.get("FASTEQA_HM3D_ROOT") and os.environ.get("FASTEQA_HM3D_SCENE")):
        return False
    return importlib.util.find_spec("habitat_sim") is not None


@pytest.fixture(params=["fake", "real"])
def contract_sim(request, hm3d_root, monkeypatch):
    """The same contract tests on the test double and, when available, on real habitat-sim."""
    if request.param == "fake":
        monkeypatch.setitem(sys.modules, "habitat_sim", _load_fake())
        s = HabitatSimulator("00001-FakeScene01", str(hm3d_root), camera=SMALL)
    else:
        if not _real_available():
            pytest.skip("real habitat-sim: install it, set FASTEQA_HM3D_ROOT and FASTEQA_HM3D_SCENE")
        s = HabitatSimulator(os.environ["FASTEQA_HM3D_SCENE"], os.environ["FASTEQA_HM3D_ROOT"], camera=SMALL)
    yield s
    s.close()


# ----------------------------------------------------------------------------- contract (fake and real)


def test_contract_check_simulator(contract_sim):
    assert isinstance(contract_sim, Simulator)
    check_simulator(contract_sim, rng_seed=3, n_moves=4)


def test_contract_deterministic_and_labels_consistent(contract_sim):
    obs = contract_sim.reset()
    again = contract_sim.observe()
    assert np.array_equal(obs.rgb, again.rgb) and np.array_equal(obs.depth, again.depth)
    meta = contract_sim.metadata
    for _ in range(6):
        obs = contract_sim.turn(math.pi / 3)
        if obs.instance is None:
            continue
        by_id = {o.id: o for o in meta.objects}
        for oid in set(np.unique(obs.instance).tolist()) - {0}:
            o = by_id[oid]
            mask = obs.instance == oid
            assert np.all(obs.semantic[mask] == meta.categories.index(o.category))
            assert np.all(obs.room[mask] == o.room_id)


# ----------------------------------------------------------------------------- the test double


def test_missing_habitat_sim_names_the_extra(monkeypatch, hm3d_root):
    monkeypatch.setitem(sys.modules, "habitat_sim", None)
    with pytest.raises(BackendNotInstalled, match=r"fasteqa\[habitat\].*conda install habitat-sim"):
        HabitatSimulator("00001-FakeScene01", str(hm3d_root))


@pytest.mark.parametrize(
    "scene_id, split, name",
    [
        ("00001-FakeScene01", "train", "00001-FakeScene01"),
        ("hm3d/train/00001-FakeScene01", "train", "00001-FakeScene01"),
        ("hm3d-v0/000-hm3d-FakeScene01", "train", "00001-FakeScene01"),
        ("habitat:00800-ValScene001", "val", "00800-ValScene001"),
        ("train/00001-FakeScene01/FakeScene01.basis.glb", "train", "00001-FakeScene01"),
    ],
)
def test_resolve_scene_ids_as_benchmarks_write_them(hm3d_root, scene_id, split, name):
    s = resolve_hm3d_scene(scene_id, hm3d_root)
    assert (s.split, s.name) == (split, name)
    assert s.glb_path == hm3d_root / split / name / f"{name[6:]}.basis.glb"
    assert s.navmesh_path.name == f"{name[6:]}.basis.navmesh"


def test_resolve_semantics_and_errors(hm3d_root):
    assert resolve_hm3d_scene("00001-FakeScene01", hm3d_root).semantic_path is not None
    assert resolve_hm3d_scene("00800-ValScene001", hm3d_root).semantic_path is None
    with pytest.raises(SceneError, match=r"train/00002-Missing0001/Missing0001\.basis\.glb"):
        resolve_hm3d_scene("00002-Missing0001", hm3d_root)
    with pytest.raises(SceneError, match="not found"):
        resolve_hm3d_scene("00001-FakeScene01", hm3d_root, split="val")
    raw = hm3d_root / "hm3d-val-habitat-v0.2" / "00900-RawLayout01"
    raw.mkdir(parents=True)
    (raw / "RawLayout01.basis.glb").write_text("{}")
    assert resolve_hm3d_scene("00900-RawLayout01", hm3d_root).split == "val"


def test_missing_navmesh_is_a_scene_error(fake, hm3d_root):
    with pytest.raises(SceneError, match=r"NoNavmesh01\.basis\.navmesh"):
        HabitatSimulator("00801-NoNavmesh01", str(hm3d_root), camera=SMALL)


def test_sensors_configured_as_our_camera(fake, hm3d_root):
    cam = CameraConfig(width=80, height=60, hfov_deg=100.0, height_m=1.2, tilt_deg=-20.0)
    sim = HabitatSimulator("00001-FakeScene01", str(hm3d_root), camera=cam)
    specs = {s.uuid: s for s in sim._sim.specs}
    assert set(specs) == {"rgb", "depth", "semantic"}
    for s in specs.values():
        assert list(s.resolution) == [60, 80] and s.hfov == 100.0
        assert list(s.position) == [0.0, 1.2, 0.0]
        assert s.orientation[0] == pytest.approx(math.radians(-20.0)) and s.orientation[1:] == [0.0, 0.0]
    obs = sim.reset()
    assert obs.rgb.shape == (60, 80, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (60, 80) and obs.depth.dtype == np.float32
    assert np.allclose(obs.K, cam.intrinsics.K)
    sim.close()
    sim.close()  # safe twice
    with pytest.raises(SceneError, match="closed"):
        sim.turn(0.1)


def test_default_storey_is_the_largest_floor(fake, hm3d_root):
    sim = HabitatSimulator("00001-FakeScene01", str(hm3d_root), camera=SMALL)
    assert sim.floor_height_m == pytest.approx(FLOOR)
    assert sim.metadata.bounds[2, 0] == pytest.approx(FLOOR)
    obs = sim.reset()
    assert obs.T_world_camera[2, 3] == pytest.approx(FLOOR + 1.5)


def test_start_pose_sets_agent_state_in_habitat_frame(sim, fake):
    start = habitat_start_from_init_pose(2.0, FLOOR, -1.5, math.pi / 2)  # HM-EQA row, radians
    obs = sim.reset_to_habitat_start(start)
    assert sim.pose == Pose(2.0, 1.5, pytest.approx(math.pi))  # (x, -z), θ + π/2
    st = sim._agent.get_state()
    assert np.allclose(st.position, [2.0, FLOOR, -1.5], atol=1e-6)
    assert (st.rotation.w, st.rotation.x, st.rotation.y, st.rotation.z) == pytest.approx(
        (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)
    )
    assert np.allclose(obs.T_world_camera[:3, 3], [2.0, 1.5, FLOOR + 1.5])


def _world_boxes():
    out = []
    for b in BOXES:
        (x0, y0, z0), (x1, y1, z1) = b["min"], b["max"]
        out.append((np.array([x0, -z1, y0]), np.array([x1, -z0, y1]), b["semantic_id"]))
    return out


def _backproject(obs):
    h, w = obs.depth.shape
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)  # K's principal point W/2: pixel centres
    d = obs.depth
    K = obs.K
    pc = np.stack([(u - K[0, 2]) / K[0, 0] * d, (v - K[1, 2]) / K[1, 1] * d, d], -1).reshape(-1, 3)
    return pc @ obs.T_world_camera[:3, :3].T + obs.T_world_camera[:3, 3], d.reshape(-1) > 0


def test_rendered_depth_lands_on_the_scene_in_our_frame(fake, hm3d_root):
    cam = CameraConfig(width=160, height=120)
    sim = HabitatSimulator("00001-FakeScene01", str(hm3d_root), camera=cam, start=GROUND_START)
    obs = sim.reset(Pose(2.0, 1.75, math.pi / 2))  # room A, facing +y = habitat -z (north wall)
    # Centre ray: 1.6 m high, 30° down, hits the north wall face y = 4.0 after 2.25 m: z-depth 2.25/cos30.
    assert obs.depth[60, 80] == pytest.approx(2.25 / math.cos(math.radians(30)), abs=0.03)
    pts, hit = _backproject(obs)
    boxes = _world_boxes()
    eps = 2e-3
    on_box = np.zeros(len(pts), bool)
    for lo, hi, _ in boxes:
        on_box |= np.all((pts >= lo - eps) & (pts <= hi + eps), axis=1)
    assert hit.mean() > 0.99 and np.all(on_box[hit])
    # Instance pixels back-project into their object's box from metadata.
    meta = sim.metadata
    inst = obs.instance.reshape(-1)
    for oid in set(inst.tolist()) - {0}:
        o = meta.object(oid)
        lo = np.array(o.position) - np.array(o.size_m) / 2 - eps
        hi = np.array(o.position) + np.array(o.size_m) / 2 + eps
        assert np.all((pts[inst == oid] >= lo) & (pts[inst == oid] <= hi))
    # Floor pixels (semantic "floor") lie at z = FLOOR.
    floor_px = obs.semantic.reshape(-1) == meta.categories.index("floor")
    assert floor_px.any() and np.allclose(pts[floor_px & hit, 2], FLOOR, atol=eps)
    sim.close()


def test_metadata_from_semantic_scene(sim):
    meta = sim.metadata
    assert meta.categories == ("background", "bed", "ceiling", "floor", "sofa", "toilet", "tv", "wall")
    objs = {o.category: o for o in meta.objects}
    assert set(objs) == {"sofa", "bed", "tv", "toilet"}  # structure and unannotated ids left out
    assert objs["sofa"].id == 5 and objs["bed"].id == 6 and objs["toilet"].id == 10  # semantic id + 1
    assert objs["sofa"].position == pytest.approx((1.0, 3.6, 0.5))  # (x, -z, y) of the box centre
    assert objs["sofa"].size_m == pytest.approx((2.0, 0.8, 0.8))
    rooms = {r.id: r.type for r in meta.rooms}
    assert rooms == {0: "living room", 1: "bedroom", 2: "bathroom"}  # inferred from their objects
    assert objs["bed"].room_id == 1 and objs["sofa"].room_id == 0
    assert meta.room_at(1.0, 2.0).id == 0 and meta.room_at(6.0, 2.0).id == 1
    assert np.allclose(meta.bounds[:2], [[0.2, 7.8], [0.5, 3.8]], atol=1e-5)
    assert sim.navigable_area_m2 == pytest.approx(9.0 + 0.3 + 8.25 + 0.6 + 5.6)
    assert sim.navigable_bbox_area_m2 == pytest.approx(7.6 * 3.3, rel=1e-5)


def test_label_images_map_ids(sim):
    obs = sim.reset(Pose(5.5, 1.5, math.pi / 2 - 0.3))  # room B looking north-east toward the bed
    meta = sim.metadata
    raw = sim._sim.get_sensor_observations()["semantic"]
    assert np.array_equal(obs.instance[raw == 5], np.full((raw == 5).sum(), 6))
    assert (raw == 5).any() and np.all(obs.semantic[raw == 11] == meta.categories.index("wall"))
    assert np.all(obs.instance[raw == 11] == 0) and np.all(obs.room[raw == 11] == 1)
    obs = sim.reset(Pose(5.0, 1.0, -math.pi / 2 + 0.4))  # toward the unannotated plant (id 20)
    raw = sim._sim.get_sensor_observations()["semantic"]
    assert (raw == 20).any()
    assert np.all(obs.instance[raw == 20] == 0) and np.all(obs.semantic[raw == 20] == 0)
    assert np.all(obs.room[raw == 20] == -1)


def test_without_annotations_labels_are_none(fake, hm3d_root):
    sim = HabitatSimulator("00800-ValScene001", str(hm3d_root), camera=SMALL)
    obs = sim.reset()
    assert obs.instance is None and obs.semantic is None and obs.room is None
    assert sim.metadata.objects == () and sim.metadata.categories == ("background",)
    assert "semantic" not in {s.uuid for s in sim._sim.specs}
    check_simulator(sim, n_moves=2)
    with pytest.raises(SceneError, match="semantic annotations"):
        HabitatSimulator("00800-ValScene001", str(hm3d_root), camera=SMALL, semantics=True)


def test_upper_storey_start(sim):
    obs = sim.reset_to_habitat_start(HabitatStart((1.0, UPPER, -2.0), (1.0, 0.0, 0.0, 0.0)))
    assert sim.floor_height_m == pytest.approx(UPPER)
    assert sim.pose == Pose(1.0, 2.0, pytest.approx(math.pi / 2))
    assert obs.T_world_camera[2, 3] == pytest.approx(UPPER + 1.5)
    assert sim.metadata.bounds[2].tolist() == pytest.approx([UPPER, UPPER + 3.5])
    assert sim.is_navigable(1.0, 2.0) and not sim.is_navigable(5.0, 2.0)  # room B is downstairs
    for _ in range(5):
        sim.sample_navigable_point(np.random.default_rng(_))
    rng = np.random.default_rng(0)
    assert all(1.0 <= sim.sample_navigable_point(rng)[1] <= 3.0 for _ in range(10))


def test_turn_and_move(sim):
    sim.reset(Pose(1.0, 1.0, 0.0))
    sim.turn(math.pi / 2)
    assert sim.pose.yaw_rad == pytest.approx(math.pi / 2)
    r = sim.move_to(3.0, 1.0)
    assert (r.pose.x, r.pose.y, r.distance_m, r.collided) == pytest.approx((3.0, 1.0, 2.0, False))
    assert r.pose.yaw_rad == pytest.approx(0.0)  # faces the direction of motion
    r = sim.move_to(1.0, 1.0, yaw_rad=1.0, max_step_m=0.7)
    assert (r.pose.x, r.distance_m, r.collided, r.pose.yaw_rad) == pytest.approx((2.3, 0.7, False, 1.0))
    st = sim._agent.get_state()
    assert np.allclose(st.position, [2.3, FLOOR, -1.0], atol=1e-6)


def test_move_stops_at_walls_on_the_straight_line(sim):
    sim.reset(Pose(2.0, 1.75, 0.0))
    r = sim.move_to(2.0, 5.0)  # north wall: walkable up to y = 3.0
    assert r.collided and 2.9 <= r.pose.y <= 3.0 and r.pose.x == pytest.approx(2.0)
    sim.reset(Pose(3.0, 2.0, 0.0))
    r = sim.move_to(3.6, 3.6)  # diagonal into the wall: the test double would slide, we must not
    assert r.collided and 2.9 <= r.pose.y <= 3.0 + 1e-9
    cross = (r.pose.x - 3.0) * 1.6 - (r.pose.y - 2.0) * 0.6
    assert abs(cross) < 1e-6 and sim.is_navigable(r.pose.x, r.pose.y)


def test_geodesic_distance(sim):
    sim.reset()
    assert sim.geodesic_distance((1.0, 1.0), (3.0, 2.0)) == pytest.approx(math.hypot(2.0, 1.0), abs=1e-5)
    # A -> door corners (3.8, 1.7), (4.3, 1.7) -> B: hand-computed.
    expected = math.hypot(1.8, 0.7) + 0.5 + math.hypot(0.7, 0.7)
    assert sim.geodesic_distance((2.0, 1.0), (5.0, 1.0)) == pytest.approx(expected, abs=1e-5)
    assert sim.geodesic_distance((5.0, 1.0), (2.0, 1.0)) == pytest.approx(expected, abs=1e-5)
    assert sim.geodesic_distance((5.0, 1.0), (7.5, 1.0)) == math.inf  # the island


def test_sampling_is_seeded_and_reachable(sim):
    sim.reset()
    a = [sim.sample_navigable_point(np.random.default_rng(7)) for _ in range(3)]
    assert a[0] == a[1] == a[2]
    rng = np.random.default_rng(1)
    for _ in range(40):
        x, y = sim.sample_navigable_point(rng)
        assert sim.is_navigable(x, y) and math.isfinite(sim.geodesic_distance((2.0, 1.75), (x, y)))
        assert not (7.2 <= x <= 7.8)  # never the unreachable island


def test_reset_snaps_near_misses_and_rejects_far_poses(sim):
    sim.reset(Pose(2.0, 0.4, 0.0))  # 0.1 m outside room A's walkable area
    assert sim.pose.y == pytest.approx(0.5, abs=1e-5)
    with pytest.raises(SceneError, match="not navigable"):
        sim.reset(Pose(20.0, 20.0, 0.0))


def test_before_reset(fake, hm3d_root):
    fresh = HabitatSimulator("00001-FakeScene01", str(hm3d_root), camera=SMALL, start=GROUND_START)
    assert fresh.pose == Pose(2.0, 1.75, pytest.approx(math.pi / 2))  # where reset() will go
    with pytest.raises(SceneError, match="reset"):
        fresh.observe()
    with pytest.raises(SceneError, match="reset"):
        fresh.move_to(1.0, 1.0)


def test_semantic_backend_reads_habitat_labels(sim):
    semantic = pytest.importorskip("fasteqa.perception.semantic.backend")
    backend = semantic.SemanticBackend()
    backend.bind_scene(sim.metadata)
    obs = sim.reset(Pose(5.5, 1.5, math.pi / 2 - 0.3))  # room B: the bed and its walls in view
    rooms = [d.room for d in backend.classify(obs, ["bedroom", "bathroom", "living room"])]
    assert rooms and rooms[0] == "bedroom"
    bed, toilet = backend.score(obs, ["bed", "toilet"])
    assert bed > 0.05 and toilet == 0.0  # the toilet is upstairs


@pytest.mark.slow
def test_agent_runs_end_to_end_on_habitat(fake, hm3d_root):
    """The FAST-EQA loop with the semantic backend on an annotated (test-double) HM3D scene."""
    agent_mod = pytest.importorskip("fasteqa.agent")
    factory = pytest.importorskip("fasteqa.perception.factory")
    from fasteqa.config import FastEQAConfig
    from fasteqa.types import Question

    q = Question("hm-eqa-0000", "00001-FakeScene01", "Is there a bed in the house?", choices=("Yes", "No"),
                 answer="A", category="existence", habitat_start=GROUND_START, benchmark="hm-eqa")
    results = {}
    old_spin = {"agent.spin_views": 6, "agent.spin_counts_as_steps": False}
    for name, over in (("reference", {}), ("free spin", old_spin)):
        cfg = FastEQAConfig(camera=CameraConfig(width=160, height=120)).with_overrides(over)
        agent = agent_mod.build_agent(cfg, factory.build_perception(cfg.perception))
        with HabitatSimulator(q.scene_id, str(hm3d_root), camera=cfg.camera, start=q.habitat_start) as s:
            agent.perception.bind_scene(s.metadata)
            results[name] = agent.run(s, q.task())
            assert results[name].max_steps == int(math.sqrt(s.navigable_bbox_area_m2) * 3)
    ref, free = results["reference"], results["free spin"]
    assert ref.answer.answer == free.answer.answer == "A"
    # The bed, in the other room, shows through the door in the spin's third view: the counted,
    # stop-checked spin stops there; the free spin has no stop check and has to walk first.
    assert [(r.step_type, r.action) for r in ref.steps][-1] == ("spin", "stop") and ref.path_length_m == 0.0
    assert free.path_length_m > 0.5 and sum(r.counts_toward_budget for r in free.steps) <= free.max_steps


def test_make_simulator_builds_habitat(fake, hm3d_root):
    from fasteqa.sim import make_simulator

    s = make_simulator("habitat:hm3d/train/00001-FakeScene01", hm3d_root=str(hm3d_root), camera=SMALL,
                       start=GROUND_START)
    assert isinstance(s, HabitatSimulator) and s.scene_id == "00001-FakeScene01"
    assert s.reset().pose == Pose(2.0, 1.75, pytest.approx(math.pi / 2))
    s.close()


def test_prepare_start_moves_to_the_benchmark_start_and_its_storey(sim):
    given = Pose(9.0, 9.0, 0.0)
    assert sim.prepare_start(given, None) is given  # no benchmark start: nothing to prepare
    assert sim.floor_height_m == pytest.approx(FLOOR)
    pose = sim.prepare_start(given, HabitatStart((1.0, UPPER, -2.0), (1.0, 0.0, 0.0, 0.0)))
    assert pose == sim.pose == Pose(1.0, 2.0, pytest.approx(math.pi / 2))
    assert sim.floor_height_m == pytest.approx(UPPER)
    obs = sim.reset(pose)  # what the agent does with the returned pose: same place, same storey
    assert obs.T_world_camera[2, 3] == pytest.approx(UPPER + 1.5)


def test_scene_check_through_the_registry(fake, hm3d_root, monkeypatch):
    from fasteqa.registry import load_target
    from fasteqa.sim.habitat import require_habitat_sim
    from fasteqa.sim.registry import SIMULATORS

    check = load_target(SIMULATORS.get("habitat").check_scenes)
    check(["00001-FakeScene01", "habitat:00800-ValScene001"], str(hm3d_root))
    with pytest.raises(SceneError, match="00002-Missing0001.*1 more of the 3 scenes"):
        check(["00002-Missing0001", "00003-Missing0002", "00001-FakeScene01"], str(hm3d_root))
    assert require_habitat_sim() is fake
    monkeypatch.setitem(sys.modules, "habitat_sim", None)
    with pytest.raises(BackendNotInstalled, match="habitat"):
        check(["00001-FakeScene01"], str(hm3d_root))
