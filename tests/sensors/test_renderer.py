import numpy as np
import pytest
from sensor_scenes import bridge_specs, straight_world

from rivervln.errors import CallOrderError
from rivervln.sensors import Appearance, CameraModel, Renderer
from rivervln.world import sample_world


def box_of(frame, object_id):
    hits = [b for b in frame.boxes if b.object_id == object_id]
    return hits[0] if hits else None


def test_a_known_point_lands_on_its_pixel(renderer):
    # a thin lamp post 30 m ahead, 4 m left; its column in the id image is its projected u (±1 px)
    world = straight_world([dict(category="lamp_post", pose=(35.0, 4.0, 0.0), size=(0.4, 0.4, 5.0))])
    renderer.load_world(world)
    pose = (5.0, 0.0, 0.0)
    frame = renderer.render(pose)
    box = box_of(frame, 0)
    assert box is not None
    z = renderer.terrain.height_at(35.0, 4.0)
    (u, v), _ = renderer.camera.project(pose, np.array([35.0, 4.0, z + 2.5]))
    centre_u = (box.box[0] + box.box[2]) / 2
    assert abs(centre_u - u) <= 1.0
    assert box.box[1] - 1 <= v <= box.box[3] + 1
    assert box.bearing > 0, "left of the optical axis"
    assert box.range_m == pytest.approx(np.hypot(35.0 - 5.6, 4.0), abs=0.05)


def test_unoccluded_box_matches_the_analytic_projection(renderer):
    r, h = 0.5, 1.3
    world = straight_world([dict(category="buoy", pose=(25.0, -2.0, 0.0), size=(2 * r, 2 * r, h),
                                 attributes={"color": "red"}, shape="can")])
    renderer.load_world(world)
    pose = (5.0, 0.0, 0.0)
    box = box_of(renderer.render(pose), 0)
    a = np.linspace(0, 2 * np.pi, 64)
    ring = np.stack([25.0 + r * np.cos(a), -2.0 + r * np.sin(a)], -1)
    pts = np.concatenate([np.c_[ring, np.zeros(64)], np.c_[ring, np.full(64, h - 0.3)]])  # waterline to top
    px, _ = renderer.camera.project(pose, pts)
    expected = (px[:, 0].min(), px[:, 1].min(), px[:, 0].max(), px[:, 1].max())
    assert np.allclose(box.box, expected, atol=3.0), (box.box, expected)
    assert not box.truncated


def test_openings_come_out_left_to_right(renderer):
    world = straight_world(bridge_specs(60.0, openings=3))
    renderer.load_world(world)
    frame = renderer.render((20.0, 0.0, 0.0))
    openings = sorted((b for b in frame.boxes if b.category == "bridge_opening"), key=lambda b: b.box[0])
    assert [b.attributes["side"] for b in openings] == ["left", "middle", "right"]
    for b in openings:
        assert b.extra["parent"] == 0 and b.pixels > 200
    # the aperture is bounded by the water and the deck: its top row is the deck's underside
    deck = renderer.camera.project((20.0, 0.0, 0.0), np.array([58.0, 0.0, 4.0]))[0][1]
    assert all(abs(b.box[1] - deck) < 4 for b in openings)


def test_object_behind_a_pier_is_occluded(renderer):
    specs = bridge_specs(60.0, openings=2, pier=3.0)
    pier_d = specs[0]["geometry"]["piers"][0][0]
    hidden = dict(category="buoy", pose=(70.0, pier_d, 0.0), size=(0.8, 0.8, 1.3), attributes={"color": "green"})
    seen = dict(category="buoy", pose=(70.0, pier_d + 8.0, 0.0), size=(0.8, 0.8, 1.3), attributes={"color": "blue"})
    world = straight_world(specs + [hidden, seen])
    renderer.load_world(world)
    frame = renderer.render((20.0, pier_d, 0.0))
    ids = {b.object_id for b in frame.boxes}
    assert len(specs) + 1 in ids, "the buoy seen through an opening is visible"
    assert len(specs) not in ids, "the buoy straight behind the pier is hidden"


def test_same_seed_same_bytes_and_reuse_across_worlds():
    a, b = sample_world(2), sample_world(5)
    pose = a.start_pose
    with Renderer(CameraModel(256, 144)) as r1:
        r1.load_world(a)
        r1.randomize(7)
        first = r1.render(pose)
        r1.load_world(b)
        other = r1.render(b.start_pose)
        r1.load_world(a)
        r1.randomize(7)
        again = r1.render(pose)
    with Renderer(CameraModel(256, 144)) as r2:
        r2.load_world(a)
        r2.randomize(7)
        fresh = r2.render(pose)
    assert first.rgb.tobytes() == again.rgb.tobytes() == fresh.rgb.tobytes()
    assert first.ids.tobytes() == fresh.ids.tobytes()
    assert other.rgb.tobytes() != first.rgb.tobytes()


def test_domain_randomisation_changes_the_look_not_the_ids(renderer):
    world = sample_world(4)
    renderer.load_world(world)
    pose = world.start_pose
    base = renderer.render(pose)
    renderer.set_appearance(Appearance.sample(np.random.default_rng(3)), seed=3)
    varied = renderer.render(pose)
    assert np.abs(base.rgb.astype(int) - varied.rgb.astype(int)).mean() > 5
    assert np.array_equal(base.ids, varied.ids)


def test_the_water_and_the_land_each_follow_their_own_look(renderer):
    # the water surface has its own program: its colour and waves change the water, not the objects
    world = sample_world(3)
    renderer.load_world(world)
    renderer.set_appearance(Appearance())
    base = renderer.render(world.start_pose)
    renderer.set_appearance(Appearance(water_color=(0.4, 0.1, 0.1), wave_phase=1.0))
    red = renderer.render(world.start_pose)
    renderer.set_appearance(Appearance())
    h = base.rgb.shape[0]
    changed = np.abs(base.rgb.astype(int) - red.rgb.astype(int)).sum(-1) > 0
    objects = base.ids > 0
    assert objects.any() and not changed[objects].any()
    lower_background = ~objects & (np.arange(h)[:, None] > h // 2)
    assert changed[lower_background].mean() > 0.3
    assert red.rgb[lower_background][:, 0].mean() > base.rgb[lower_background][:, 0].mean() + 10


def test_frames_look_like_a_river(renderer):
    world = sample_world(3)
    renderer.load_world(world)
    frame = renderer.render(world.start_pose)
    h = frame.rgb.shape[0]
    sky, water = frame.rgb[: h // 6].astype(float), frame.rgb[-h // 4:].astype(float)
    assert sky[..., 2].mean() > sky[..., 0].mean(), "a bluish sky on top"
    assert water.mean() < sky.mean(), "darker water below"
    assert frame.rgb.std() > 20, "not a blank image"
    categories = {b.category for b in frame.boxes}
    assert "bridge" in categories and len(frame.boxes) >= 5


def test_render_requires_a_world_and_close_is_final():
    r = Renderer(CameraModel(64, 36))
    with pytest.raises(CallOrderError, match="load_world"):
        r.render((0.0, 0.0, 0.0))
    r.close()
    r.close()
    with pytest.raises(CallOrderError, match="closed"):
        r.load_world(sample_world(0))


def test_a_closed_renderer_says_it_is_closed_whatever_is_called():
    """render() of a closed renderer said "load a world first", which no load could fix."""
    calls = {"render": lambda r: r.render((0.0, 0.0, 0.0)), "render a bad pose": lambda r: r.render("nonsense"),
             "randomize": lambda r: r.randomize(3), "set_appearance": lambda r: r.set_appearance(Appearance()),
             "load_world": lambda r: r.load_world(sample_world(0)), "device": lambda r: r.device}
    for loaded in (False, True):
        r = Renderer(CameraModel(64, 36))
        if loaded:
            r.load_world(sample_world(0))
        r.close()
        for name, call in calls.items():
            with pytest.raises(CallOrderError, match=r"this renderer is closed .*make a new Renderer\(\)"):
                call(r)
                pytest.fail(name)


def test_missing_egl_is_a_named_error_with_the_fix(monkeypatch):
    import moderngl

    from rivervln.errors import RendererUnavailable
    from rivervln.sensors import create_context

    def no_egl(*args, **kwargs):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    with pytest.raises(RendererUnavailable, match="libegl1 libgl1-mesa-dri libgl1"):
        create_context()
