from rivervln.perception import TargetGrounder
from rivervln.sensors import Detection
from rivervln.tasks.plan import PlanStep

SIZE = (512, 288)


def det(category, box, color=None, oid=0):
    w, h = SIZE
    return Detection(category, {"color": color} if color else {}, (box[0] * w, box[1] * h, box[2] * w, box[3] * h),
                     0.9, oid, SIZE)


def choose(step, dets, passed=0):
    d = TargetGrounder.choose(step, dets, passed)
    return None if d is None else d.object_id


def test_openings_by_side_within_their_bridge():
    bridge = det("bridge", (0.1, 0.3, 0.9, 0.5), "red", oid=10)
    openings = [det("bridge_opening", (0.12 + 0.27 * i, 0.4, 0.35 + 0.27 * i, 0.6), oid=i + 1) for i in range(3)]
    for side, oid in (("left", 1), ("middle", 2), ("right", 3)):
        assert choose(PlanStep("pass", "bridge_opening", {"side": side, "color": "red"}), [bridge, *openings]) == oid
    # the bridge box is cut by the right image edge: the visible openings are its leftmost ones
    cut = det("bridge", (0.2, 0.3, 1.0, 0.5), "red", oid=10)
    visible = [det("bridge_opening", (0.3, 0.4, 0.6, 0.6), oid=1), det("bridge_opening", (0.65, 0.4, 0.95, 0.6), oid=2)]
    step = PlanStep("pass", "bridge_opening", {"side": "left", "count": 3})
    assert choose(step, [cut, *visible]) == 1
    assert choose(PlanStep("pass", "bridge_opening", {"side": "right", "count": 3}), [cut, *visible]) is None


def test_colour_and_ordinal():
    near = det("bridge", (0.0, 0.2, 1.0, 0.6), "blue", oid=1)
    far = det("bridge", (0.4, 0.4, 0.6, 0.45), "white", oid=2)
    assert choose(PlanStep("search", "bridge", {"color": "white"}), [near, far]) == 2
    assert choose(PlanStep("search", "bridge", {"ordinal": 2}), [near, far]) == 2
    assert choose(PlanStep("search", "bridge", {"ordinal": 2}), [near, far], passed=1) == 1
    assert choose(PlanStep("search", "bridge", {"color": "green"}), [near, far]) is None
    assert choose(PlanStep("stop", None, {}), [near]) is None


def test_an_opening_of_a_nearer_bridge_in_front_is_not_the_named_bridges():
    far = det("bridge", (0.35, 0.40, 0.65, 0.50), "black", oid=10)
    near_opening = det("bridge_opening", (0.04, 0.35, 0.98, 0.57), oid=1)  # fills the view, centred on the far bridge
    far_openings = [det("bridge_opening", (0.36, 0.44, 0.49, 0.50), oid=2),
                    det("bridge_opening", (0.51, 0.44, 0.64, 0.50), oid=3)]
    step = PlanStep("pass", "bridge_opening", {"side": "right", "color": "black"})
    assert choose(step, [far, near_opening, *far_openings]) == 3


def test_a_farther_bridge_seen_within_the_nearer_ones_box_keeps_its_openings():
    near = det("bridge", (0.0, 0.25, 1.0, 0.6), oid=10)
    near_openings = [det("bridge_opening", (0.05, 0.42, 0.3, 0.6), oid=1),
                     det("bridge_opening", (0.36, 0.42, 0.64, 0.6), oid=2),
                     det("bridge_opening", (0.7, 0.42, 0.95, 0.6), oid=3)]
    far = det("bridge", (0.39, 0.44, 0.61, 0.5), oid=20)  # seen through the near bridge's middle opening
    far_openings = [det("bridge_opening", (0.4, 0.46, 0.48, 0.5), oid=4),
                    det("bridge_opening", (0.52, 0.46, 0.6, 0.5), oid=5)]
    dets = [near, *near_openings, far, *far_openings]
    for side, oid in (("left", 1), ("middle", 2), ("right", 3)):
        assert choose(PlanStep("pass", "bridge_opening", {"side": side, "ordinal": 1}), dets) == oid
    assert choose(PlanStep("pass", "bridge_opening", {"side": "right", "ordinal": 2}), dets) == 5


def test_a_nearer_bridges_tall_opening_over_a_farther_bridge_stays_the_nearer_ones():
    near = det("bridge", (0.37, 0.2, 1.0, 0.53), oid=0)
    near_openings = [det("bridge_opening", (0.44, 0.38, 0.62, 0.54), oid=1),  # in front of the far bridge
                     det("bridge_opening", (0.61, 0.37, 0.91, 0.54), oid=2)]
    far = det("bridge", (0.44, 0.40, 0.85, 0.51), oid=3)
    far_openings = [det("bridge_opening", (0.49 + 0.08 * i, 0.46, 0.55 + 0.08 * i, 0.51), oid=4 + i) for i in range(3)]
    step = PlanStep("pass", "bridge_opening", {"side": "left", "count": 2})
    assert choose(step, [near, *near_openings, far, *far_openings]) == 1
