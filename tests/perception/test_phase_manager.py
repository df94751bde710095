import math

import pytest

from rivervln.perception import PhaseManager, PhaseManagerConfig, TargetGrounder
from rivervln.perception.grounding import Grounding
from rivervln.perception.phase_manager import waterline_range
from rivervln.sensors import Detection
from rivervln.tasks.plan import PhasePlan as Plan
from rivervln.tasks.plan import PlanStep, steps_for_goal

SIZE = (512, 288)


def det(category, box_norm, color=None, oid=1, score=0.9):
    w, h = SIZE
    x0, y0, x1, y1 = box_norm
    attrs = {"color": color} if color else {}
    return Detection(category, attrs, (x0 * w, y0 * h, x1 * w, y1 * h), score, oid, SIZE)


def gate_plan():
    steps = steps_for_goal("pass", "light_gate", {"color": "green"}) + [PlanStep("stop", None, {})]
    return Plan("Pass through the green gate, then stop.", tuple(steps))


def gate_frames():
    """Detections of a green gate approached from afar, passed at frame 40, plus a red building later."""
    frames = []
    for k in range(60):
        d = []
        if 8 <= k < 40:
            half = 0.02 + 0.3 * (k - 8) / 32
            d.append(det("light_gate", (0.5 - half, 0.45, 0.5 + half, 0.55 + half / 3), "green"))
        if k >= 30:
            d.append(det("building", (0.7, 0.3, 0.9, 0.6), "red", oid=2))
        frames.append(d)
    return frames


def run(pm, frames, yaw=lambda k: 0.0):
    return [pm.update(d, 1.0, yaw(k)) for k, d in enumerate(frames)]


def test_walks_search_approach_pass_stop_in_order():
    pm = PhaseManager(gate_plan(), PhaseManagerConfig.per_metre())
    seq = run(pm, gate_frames())
    assert seq == sorted(seq) and seq[-1] == 3
    first = {i: seq.index(i) for i in range(4)}
    assert first[1] > 8, "approach only once the gate is seen"
    assert 24 <= first[2] <= 40, "the pass begins when the gate is wide and ahead"
    assert first[3] >= first[2] + PhaseManagerConfig().gate_pass_distance, \
        "a pass needs distance, not just disappearance"


def test_noise_suppression_and_phase_age():
    cfg = PhaseManagerConfig()  # the paper's 5-of-8 and 15 observations
    pm = PhaseManager(gate_plan(), cfg)
    blip = [[det("light_gate", (0.4, 0.4, 0.6, 0.6), "green")] if k == 20 else [] for k in range(40)]
    assert set(run(pm, blip)) == {0}, "one positive observation is not a transition"
    pm = PhaseManager(gate_plan(), cfg)
    always = [[det("light_gate", (0.4, 0.4, 0.6, 0.6), "green")] for _ in range(40)]
    seq = run(pm, always)
    assert seq.index(1) == cfg.min_age - 1, "a phase lasts at least min_age observations"


def test_ordering_guard_and_colour():
    pm = PhaseManager(gate_plan(), PhaseManagerConfig.per_metre())
    other = [[det("light_gate", (0.3, 0.3, 0.7, 0.7), "red", oid=5), det("building", (0.1, 0.1, 0.9, 0.9), "green")]
             for _ in range(30)]
    assert set(run(pm, other)) == {0}, "a red gate or a green building does not advance a green-gate search"


def test_maneuver_needs_heading_change_the_right_way():
    steps = steps_for_goal("maneuver", "direction_sign", {"direction": "left"}) + [PlanStep("stop", None, {})]
    plan = Plan("At the sign, bear left, then stop.", tuple(steps))
    sign = [[det("direction_sign", (0.85, 0.4, 0.95, 0.5), "white")] if k < 15 else [] for k in range(80)]
    for direction, expect_done in ((+1, True), (-1, False)):
        pm = PhaseManager(plan, PhaseManagerConfig.per_metre())
        seq = run(pm, sign, yaw=lambda k, s=direction: s * min(max(0, k - 30), 30) * math.radians(1.5))  # a 45° bend
        assert (seq[-1] == 3) is expect_done


def test_grounding_output_and_memory():
    g = TargetGrounder()
    step = PlanStep("approach", "light_gate", {"color": "green"})
    seen = g.ground(step, [det("light_gate", (0.4, 0.4, 0.6, 0.6), "green")])
    assert seen.visible and seen.color_id >= 0 and seen.vector().shape == (14,)
    lost = g.ground(step, [])
    assert not lost.visible and lost.last_box == seen.box and lost.since_seen == 1


def test_search_ends_when_a_small_target_passes_out_of_view_at_the_side():
    steps = steps_for_goal("maneuver", "direction_sign", {"direction": "left"}) + [PlanStep("stop", None, {})]
    plan = Plan("At the sign, bear left, then stop.", tuple(steps))
    cfg = PhaseManagerConfig.per_metre()
    small = [[det("direction_sign", (0.80 + 0.01 * k, 0.45, 0.82 + 0.01 * k, 0.47), "white")] if k < 18 else []
             for k in range(60)]  # too small to count, drifting to the right edge, then gone
    seq = run(PhaseManager(plan, cfg), small)
    assert seq[17] == 0 and seq.index(1) >= 17 + cfg.search_lost - 1, "search ends once it has been beside long enough"
    centred = [[det("direction_sign", (0.49, 0.45, 0.51, 0.47), "white")] if k < 18 else [] for k in range(60)]
    assert set(run(PhaseManager(plan, cfg), centred)) == {0}, "a small target lost ahead, not at a side, is not found"


def test_a_search_target_seen_small_is_not_given_up_on():
    cfg = PhaseManagerConfig.per_metre()
    far = [[det("light_gate", (0.49, 0.49, 0.51, 0.51), "green")] for _ in range(int(cfg.unseen_fallback) + 20)]
    assert set(run(PhaseManager(gate_plan(), cfg), far)) == {0}, "in view but small: still searching"
    nothing = [[] for _ in range(int(cfg.unseen_fallback) + 20)]
    assert run(PhaseManager(gate_plan(), cfg), nothing)[-1] == 1, "never seen: given up on after the fallback"


def test_grounder_refuses_a_far_look_alike_of_a_target_that_filled_the_view():
    g = TargetGrounder()
    step = PlanStep("pass", "light_gate", {"color": "green"})
    for box in ((0.15, 0.15, 0.85, 0.85), (0.1, 0.1, 0.9, 0.9)):  # a confirmed track, growing
        assert g.ground(step, [det("light_gate", box, "green")]).visible
    far = det("light_gate", (0.48, 0.48, 0.52, 0.52), "green", oid=7)
    for _ in range(5):
        assert not g.ground(step, [far]).visible, "the next green gate far ahead is not the one just passed"
    g.reset()
    assert g.ground(step, [far]).visible, "a new target starts afresh"
    assert g.ground(step, [det("light_gate", (0.0, 0.1, 0.2, 0.9), "green", oid=9)]).visible  # one false detection
    assert g.ground(step, [far]).visible, "a single large sighting does not lock the small target out"


def sign_plan():
    steps = steps_for_goal("maneuver", "direction_sign", {"direction": "left"}) + [PlanStep("stop", None, {})]
    return Plan("At the sign, bear left, then stop.", tuple(steps))


def test_search_ends_when_a_near_target_leaves_the_view_through_a_side_edge():
    cfg = PhaseManagerConfig.per_metre()
    # a sign 20 m off (its box ~0.2 of the image high), drifting out through the left edge, then gone
    near = [[det("direction_sign", (0.08 - 0.02 * k, 0.4, 0.1 - 0.02 * k, 0.6), "white")] if k < 5 else []
            for k in range(12)]
    seq = run(PhaseManager(sign_plan(), cfg), near)
    assert seq[4] == 0 and seq[6] == 1, "found as it leaves the view beside the vessel (the oracle's rule)"
    # the same box lost before it reaches the edge stays searched for
    inside = [[det("direction_sign", (0.3, 0.4, 0.32, 0.6), "white")] if k < 5 else [] for k in range(12)]
    assert set(run(PhaseManager(sign_plan(), cfg), inside)) == {0}


def test_search_for_a_small_final_target_ends_within_the_oracles_reach():
    cfg = PhaseManagerConfig.per_metre()
    steps = steps_for_goal("stop-near-target", "buoy", {"color": "red"})
    plan = Plan("Stop near the red buoy.", tuple(steps))

    def buoy(bottom):  # a buoy too small to count (0.02 x 0.02), its waterline lower in the image as it nears
        return [det("buoy", (0.49, bottom - 0.02, 0.51, bottom), "red")]

    far, near = 0.52, 0.58
    assert waterline_range(Grounding(True, (0.49, far - 0.02, 0.51, far))) > cfg.search_reach_stop
    assert waterline_range(Grounding(True, (0.49, near - 0.02, 0.51, near))) < cfg.search_reach_stop
    assert set(run(PhaseManager(plan, cfg), [buoy(far)] * 10)) == {0}
    seq = run(PhaseManager(plan, cfg), [buoy(far)] * 5 + [buoy(near)] * 5)
    assert seq[4] == 0 and seq.index(1) in (5, 6), "ranged within reach: found (the oracle's hidden-target rule)"


def test_a_target_in_view_is_found_on_the_first_observation_and_right_after_a_pass():
    cfg = PhaseManagerConfig.per_metre()
    big_gate = [det("light_gate", (0.3, 0.4, 0.7, 0.6), "green")]
    assert run(PhaseManager(gate_plan(), cfg), [big_gate] * 2)[0] == 1, \
        "a target in view at the start skips search at once (the oracle's rule): no history to outvote it"
    blip = [[det("light_gate", (0.3, 0.4, 0.7, 0.6), "green")] if k in (5, 9) else [] for k in range(12)]
    assert set(run(PhaseManager(gate_plan(), cfg), blip)) == {0}, "later, one sighting is still not a transition"

    steps = steps_for_goal("pass", "light_gate", {"color": "green"}) + steps_for_goal(
        "stop-near-target", "building", {"color": "red"})
    plan = Plan("Pass the green gate, then stop near the red building.", tuple(steps))
    building = det("building", (0.6, 0.2, 0.9, 0.6), "red", oid=2)  # large: counts as seen at once
    frames = [[*(d for d in f if d.category == "light_gate"), building] for f in gate_frames()[:40]] + [[building]] * 30
    seq = run(PhaseManager(plan, cfg), frames)
    passed = seq.index(3)
    assert seq[passed + 1] == 4, "the next target, already in view when the pass completes, is found one frame on"


def test_search_for_a_gate_to_stop_before_ends_within_the_oracles_reach_of_its_plane():
    cfg = PhaseManagerConfig.per_metre()
    plan = Plan("Stop before the green gate.", tuple(steps_for_goal("stop-before-target", "light_gate",
                                                                    {"color": "green"})))

    def gate(bottom):  # thin posts: a box of 0.1 x 0.05 is far under the gate's area that counts as seen
        return [det("light_gate", (0.45, bottom - 0.05, 0.55, bottom), "green")]

    far, near = 0.52, 0.535
    reach = cfg.search_reach_stop + cfg.stop_before_offset
    assert waterline_range(Grounding(True, (0.45, far - 0.05, 0.55, far))) > reach
    assert cfg.search_reach_stop < waterline_range(Grounding(True, (0.45, near - 0.05, 0.55, near))) < reach
    assert set(run(PhaseManager(plan, cfg), [gate(far)] * 10)) == {0}
    seq = run(PhaseManager(plan, cfg), [gate(far)] * 5 + [gate(near)] * 5)
    assert seq[4] == 0 and seq.index(1) in (5, 6), "ranged within the stop zone's reach of its plane: found"


def test_search_reads_the_mask_area_where_the_detector_segments():
    cfg = PhaseManagerConfig.per_metre()
    box = (0.45, 0.4, 0.55, 0.5)  # 0.01 of the image: a gate's box is mostly the gap between its posts
    image = SIZE[0] * SIZE[1]

    def gate(mask_fraction):
        d = det("light_gate", box, "green")
        return [Detection(d.category, d.attributes, d.box, d.score, d.object_id, SIZE, pixels=mask_fraction * image)]

    assert gate(0.005)[0].mask_fraction == pytest.approx(0.005)
    assert run(PhaseManager(gate_plan(), cfg), [[]] + [gate(0.005)] * 3)[-1] == 1, \
        "its posts cover 0.5 % of the image: seen (the oracle's visible-pixel rule)"
    assert set(run(PhaseManager(gate_plan(), cfg), [[]] + [gate(0.002)] * 3)) == {0}, "0.2 %: not yet"
    box_only = [det("light_gate", box, "green")] * 3  # no mask: the box times the gate's typical fill (0.12)
    assert set(run(PhaseManager(gate_plan(), cfg), [[]] + [box_only] * 3)) == {0}
    no_mask = PhaseManagerConfig(**{**cfg.__dict__, "search_mask": False})
    assert set(run(PhaseManager(gate_plan(), no_mask), [[]] + [gate(0.005)] * 3)) == {0}


def test_the_charted_fork_begins_the_maneuver_and_ends_a_hidden_signs_search():
    cfg = PhaseManagerConfig.per_metre()
    forks = [40.0 - k for k in range(41)]  # the vessel runs straight at a fork 40 m ahead; the sign stays hidden
    pm = PhaseManager(sign_plan(), cfg)
    assert {pm.update([], 1.0, 0.0, None, None) for _ in forks} == {0}, \
        "without a chart nothing tells a hidden sign's search it is over"
    pm = PhaseManager(sign_plan(), cfg)
    seq = [pm.update([], 1.0, 0.0, None, f) for f in forks]
    found, maneuver = seq.index(1), seq.index(2)
    assert forks[found] <= cfg.fork_search and forks[found - 1] > cfg.fork_search - 2, \
        "found within the fork's reach (the oracle's hidden-target rule, 18 m before the fork)"
    assert cfg.fork_maneuver - 2 <= forks[maneuver] <= cfg.fork_maneuver, "the maneuver begins 8 m before the fork"
    off = PhaseManagerConfig(**{**cfg.__dict__, "chart_forks": False})
    pm = PhaseManager(sign_plan(), off)
    assert set(pm.update([], 1.0, 0.0, None, f) for f in forks) == {0}, "chart_forks=False ignores the chart"


def test_a_bare_stop_after_a_fork_is_expected_a_fixed_distance_past_the_junction():
    """The chart's next fork jumps away once the vessel is past the junction: the bare stop that follows
    the turn is expected ``bare_stop_after_fork`` m of travel after it."""
    cfg = PhaseManagerConfig.per_metre()
    steps = steps_for_goal("maneuver", "direction_sign", {"direction": "left"}) + [PlanStep("stop", None, {})]
    pm = PhaseManager(Plan("Turn left at the sign, then stop.", tuple(steps)), cfg)
    assert pm.stop_in() is None
    forks = [30.5 - k for k in range(31)] + [math.inf] * 90  # the junction 30.5 m ahead of the first observation
    yaw = [0.0] * 31 + [min(math.radians(60), 0.02 * k) for k in range(90)]  # the bend left after it
    travelled = 0.0
    for f, y in zip(forks, yaw, strict=True):
        pm.update([], 1.0, y, None, f, 0.0)
        travelled += 1.0
        if pm.phase == "stop":
            break
    assert pm.phase == "stop" and pm.stop_anchor is not None
    junction = 1.0 + 30.5  # odometer m: the first observation comes after 1 m of travel
    assert pm.stop_anchor[0] == pytest.approx(junction) and pm.stop_anchor[1] == cfg.bare_stop_after_fork
    assert pm.stop_in() == pytest.approx(cfg.bare_stop_after_fork - (travelled - junction))


def test_a_bare_stop_after_a_pass_is_placed_from_the_planes_range_and_the_offset():
    """Ranged from the gate's waterline at each sighting, the plane is where the vessel arrives; the stop is
    expected ``bare_stop_after_pass`` + ``bare_stop_per_offset`` x |offset| m after it."""
    cfg = PhaseManagerConfig.per_metre()
    pm = PhaseManager(gate_plan(), cfg)
    for d in gate_frames():
        pm.update(d, 1.0, 0.0, None, math.inf, 2.0)
        if pm.stop_anchor is not None:
            break
    assert pm.stop_anchor is not None
    assert pm.stop_anchor[1] == pytest.approx(cfg.bare_stop_after_pass + 2.0 * cfg.bare_stop_per_offset)
    off = PhaseManager(gate_plan(), PhaseManagerConfig(**{**cfg.__dict__, "bare_stop_after_pass": 0.0}))
    for d in gate_frames():
        off.update(d, 1.0, 0.0, None, math.inf, 2.0)
    assert off.phase == "stop" and off.stop_in() is None, "0 turns the estimate off"


def test_a_gate_passed_off_its_centre_still_begins_its_pass():
    """Seen close but never centred ahead (the vessel passes it near one post), then out of view: its pass
    begins ``pass_missed`` m later instead of the approach waiting for ever."""
    cfg = PhaseManagerConfig.per_metre()
    pm = PhaseManager(gate_plan(), cfg)
    frames = [[det("light_gate", (0.70, 0.45, 0.98, 0.50 + 0.012 * k), "green")] for k in range(16)] + [[]] * 12
    seq = [pm.update(d, 1.0, 0.0) for d in frames]
    assert 1 in seq and seq[15] == 1, "approach while the gate is seen, never centred"
    lost = seq.index(2)
    assert 16 + cfg.pass_missed - 1 <= lost <= 16 + cfg.pass_missed + cfg.min_age, "the pass begins once it is behind"
    off = PhaseManager(gate_plan(), PhaseManagerConfig(**{**cfg.__dict__, "pass_missed": 0.0}))
    assert 2 not in [off.update(d, 1.0, 0.0) for d in frames], "0 turns the rule off"


@pytest.mark.parametrize("overrides, says", [
    ({"window": 0}, "window"), ({"min_positive": 9}, "more than the window"), ({"pass_width": 1.5}, "pass_width"),
    ({"turning": -0.1}, "turning"), ({"pass_distance": float("nan")}, "pass_distance"),
    ({"stop_near_range": float("inf")}, "stop_near_range"), ({"first_look": 1}, "true or false"),
    ({"min_age": 2.5}, "whole number"),
])
def test_a_phase_manager_setting_out_of_range_is_named(overrides, says):
    from rivervln.errors import ConfigError
    from rivervln.perception.phase_manager import PhaseManagerConfig

    with pytest.raises(ConfigError, match=says):
        PhaseManagerConfig(**overrides)
