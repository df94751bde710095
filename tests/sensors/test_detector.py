import numpy as np
import pytest

from rivervln.sensors import DetectorConfig, GroundingBox, SimulatedDetector


def gt_box(oid, pixels, range_m, category="building", color="red", box=(100, 50, 140, 90)):
    w, h = 512, 288
    return GroundingBox(oid, category, {"color": color}, box, (box[0] / w, box[1] / h, box[2] / w, box[3] / h),
                        pixels, False, range_m, 0.0)


RGB = np.zeros((288, 512, 3), np.uint8)


def test_noise_zero_gives_the_exact_boxes():
    boxes = [gt_box(0, 5, 300.0), gt_box(1, 2000, 20.0, "buoy", "green", (10, 10, 30, 40))]
    det = SimulatedDetector(DetectorConfig(noise=0.0), seed=1)
    out = det.detect(RGB, boxes, frame_index=3)
    assert [(d.object_id, d.category, d.attributes, d.box) for d in out] == [
        (b.object_id, b.category, b.attributes, tuple(float(v) for v in b.box)) for b in boxes]


def test_deterministic_per_seed_and_frame():
    boxes = [gt_box(i, 400, 50.0 + 10 * i) for i in range(6)]
    a = SimulatedDetector(seed=4).detect(RGB, boxes, frame_index=9)
    b = SimulatedDetector(seed=4).detect(RGB, boxes, frame_index=9)
    c = SimulatedDetector(seed=4).detect(RGB, boxes, frame_index=10)
    assert a == b
    assert a != c


def test_statistics_match_the_configured_rates():
    cfg = DetectorConfig()
    det = SimulatedDetector(cfg, seed=0)
    near, far, tiny = gt_box(0, 800, 30.0), gt_box(1, 800, 260.0), gt_box(2, 30, 30.0)
    frames = 3000
    hits = np.zeros(3)
    fp = class_conf = color_conf = true_pos = 0
    widths = []
    for k in range(frames):
        for d in det.detect(RGB, [near, far, tiny], frame_index=k):
            if d.object_id is None:
                fp += 1
                continue
            hits[d.object_id] += 1
            true_pos += 1
            class_conf += d.category != "building"
            color_conf += d.attributes["color"] != "red"
            if d.object_id == 0:
                widths.append(d.box[2] - d.box[0])
    for i, b in enumerate((near, far, tiny)):
        assert hits[i] / frames == pytest.approx(det.recall(b), abs=0.03)
    assert hits[0] > hits[1] and hits[0] > hits[2], "recall falls with distance and with small area"
    assert fp / frames == pytest.approx(cfg.false_positives, abs=0.03)
    assert class_conf / true_pos == pytest.approx(cfg.class_confusion, abs=0.012)
    assert color_conf / true_pos == pytest.approx(cfg.color_confusion, abs=0.012)
    assert np.std(widths) == pytest.approx(40 * cfg.jitter * np.sqrt(2), rel=0.2), "jitter proportional to size"


def test_needs_ground_truth():
    with pytest.raises(ValueError):
        SimulatedDetector().detect(RGB, None)


def test_id_boxes_match_a_brute_force_count():
    from rivervln.sensors import id_boxes

    rng = np.random.default_rng(0)
    for _ in range(25):
        ids = rng.integers(0, 6, size=(int(rng.integers(3, 40)), int(rng.integers(3, 50)))).astype(np.int32)
        ids[rng.random(ids.shape) < 0.5] = 0
        boxes, counts = id_boxes(ids, 8)
        for k in range(1, 8):
            ys, xs = np.nonzero(ids == k)
            if len(xs) == 0:
                assert counts[k] == 0 and not boxes[k].any()
            else:
                assert counts[k] == len(xs)
                assert tuple(boxes[k]) == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)


def test_mask_area_is_the_visible_pixels_scaled_with_the_box():
    boxes = [gt_box(i, 900 + 50 * i, 30.0, box=(100 + 40 * i, 50, 140 + 40 * i, 110)) for i in range(6)]
    exact = SimulatedDetector(DetectorConfig(noise=0.0), seed=1).detect(RGB, boxes, frame_index=0)
    assert [d.pixels for d in exact] == [b.pixels for b in boxes], "noise 0: the mask is the visible pixels"
    assert exact[0].mask_fraction == pytest.approx(boxes[0].pixels / (512 * 288))
    noisy = SimulatedDetector(seed=3).detect(RGB, boxes, frame_index=5)
    by_id = {b.object_id: b for b in boxes}
    true_positives = [d for d in noisy if d.object_id is not None]
    assert true_positives
    for d in true_positives:
        b = by_id[d.object_id]
        ratio = (d.box[2] - d.box[0]) * (d.box[3] - d.box[1]) / ((b.box[2] - b.box[0]) * (b.box[3] - b.box[1]))
        assert d.pixels == pytest.approx(b.pixels * ratio), "the mask errs with the box"
    assert any(d.pixels != by_id[d.object_id].pixels for d in true_positives)
    assert all(d.pixels is not None and d.pixels > 0 for d in noisy)
