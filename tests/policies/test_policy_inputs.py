"""Training and the closed loop build a policy's inputs through one function: same inputs, same bytes."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from rivervln.closed_loop import Observation, PolicyAgent
from rivervln.language.text_encoder import TextEncoder
from rivervln.perception.feature_cache import cache_features
from rivervln.policies.configuration import BASE_GROUNDING_DIM
from rivervln.policies.feature_samples import FeatureSamples
from rivervln.policies.registry import config_of
from rivervln.tasks.plan import PHASES
from stand_in_backbones import MeanColourColumns as MeanColour


class CachedFeatures:
    """A backbone that returns a route's cached features in the order its frames are observed."""

    def __init__(self, features):
        self.features, self.k = features, 0

    def __call__(self, images):
        out = self.features[self.k:self.k + len(images)].numpy()
        self.k += len(images)
        return out


def test_agent_and_training_sample_are_byte_identical(tiny):
    cache_features(tiny, MeanColour(), progress=False)
    text = TextEncoder()
    data = FeatureSamples(tiny, "val", MeanColour.name, text)
    ep = data.episodes[0]
    for k in (0, 7, ep.n_frames - 1):  # a short history (masked), a longer one, a full one
        i = next(n for n, (e, kk, _) in enumerate(data.index) if e == 0 and kk == k)
        _, _, j = data.index[i]
        sample = data[i]
        raw = data.parts[0][i]
        grounding = data._grounding(raw["grounding"], ep.plans[j].phases[int(raw["phase_index"])], i)
        base = data.parts[0].frame_base[0]
        agent = PolicyAgent(None, config_of("pgt-nav", visual_dim=5, visual_tokens=2), CachedFeatures(
            data.features[base:base + ep.n_frames]), text)
        agent.reset(ep.plans[j].instruction, ep.plans[j])
        f = ep.frames
        for n in range(k + 1):
            agent.observe(Observation(np.zeros((2, 2, 3), np.uint8), np.array([f["x"][n], f["y"][n], f["yaw"][n]]),
                                      t=float(f["t"][n])))
        agent.perception.manager = SimpleNamespace(phase=PHASES[int(sample["phase"])], grounding=grounding,
                                        distance=float(ep.phase_ages[k]))
        online = agent.inputs()
        for key in ("visual", "motion", "mask", "text", "phase", "grounding", "phase_age"):
            a, b = getattr(online, key)[0], sample[key]
            assert a.dtype == b.dtype and torch.equal(a, b), (k, key)


def test_phase_age_jitter_is_seeded_bounded_and_off_by_default(tiny):
    cache_features(tiny, MeanColour(), progress=False)
    text = TextEncoder()
    plain = FeatureSamples(tiny, "val", MeanColour.name, text)
    shaken = FeatureSamples(tiny, "val", MeanColour.name, text, phase_age_jitter=20.0)
    again = FeatureSamples(tiny, "val", MeanColour.name, text, phase_age_jitter=20.0)
    picks = range(0, len(plain), max(1, len(plain) // 40))
    true = np.array([float(plain.parts[0][i]["phase_age"]) for i in picks])
    assert np.array_equal(true, [float(plain[i]["phase_age"]) for i in picks])
    ages = np.array([float(shaken[i]["phase_age"]) for i in picks])
    assert np.array_equal(ages, [float(again[i]["phase_age"]) for i in picks])
    shift = ages - true
    assert (ages >= 0).all() and (shift <= 20.0).all() and ((shift >= -10.0) | (ages == 0)).all()
    assert np.abs(shift).max() > 1.0


@pytest.mark.parametrize("grounding_memory,target_fix", [(False, False), (True, False), (False, True)])
def test_online_phases_are_what_the_agent_feeds_online(tiny, grounding_memory, target_fix):
    """phases="online": a sample's phase, phase age and G_t (with or without the grounder's memory, with
    or without the triangulated target fix) are exactly a PolicyAgent's, fed the same frames with the same
    seeded detector's detections (stripped of ground truth, as the closed loop does)."""
    import dataclasses

    from rivervln.perception.online_phases import detector_seed
    from rivervln.sensors import DetectorConfig, SimulatedDetector
    from rivervln.sensors.boxes import box_from_dict

    cache_features(tiny, MeanColour(), progress=False)
    text = TextEncoder()
    data = FeatureSamples(tiny, "val", MeanColour.name, text, phases="online", grounding_memory=grounding_memory,
                          target_fix=target_fix)
    oracle = FeatureSamples(tiny, "val", MeanColour.name, text)
    ep = data.episodes[0]
    j = 1
    extra = {"target_fix": True, "grounding_dim": BASE_GROUNDING_DIM + 3} if target_fix else {}
    agent = PolicyAgent(None, config_of("pgt-nav", visual_dim=5, visual_tokens=2,
                                        grounding_memory=grounding_memory, **extra),
                        CachedFeatures(data.features[:ep.n_frames]), text)
    agent.reset(ep.plans[j].instruction, ep.plans[j])
    detector = SimulatedDetector(DetectorConfig(noise=1.0), seed=detector_seed(0, ep.route_id, j))
    f = ep.frames
    differs = remembered = fixed = 0
    for k in range(ep.n_frames):
        boxes = [box_from_dict(b) for b in ep.boxes(k)]
        detections = [dataclasses.replace(d, object_id=None, extra={}) for d in detector.detect(None, boxes, k)]
        agent.observe(Observation(np.zeros((2, 2, 3), np.uint8), np.array([f["x"][k], f["y"][k], f["yaw"][k]]),
                                  detections, t=float(f["t"][k])))
        i = data.index.index((0, k, j))
        sample, online = data[i], agent.inputs()
        for key in ("phase", "grounding", "phase_age"):
            a, b = getattr(online, key)[0], sample[key]
            assert a.dtype == b.dtype and torch.allclose(a, b), (k, key)
        assert int(sample["loss_phase"]) == int(oracle[i]["phase"])  # the loss still weights by the truth
        differs += int(sample["phase"]) != int(oracle[i]["phase"]) or sample["phase_age"] != oracle[i]["phase_age"]
        g = sample["grounding"]
        remembered += int(g[4] == 0 and g[10] > 0)  # not visible, yet a recency: a remembered sighting
        fixed += int(len(g) == BASE_GROUNDING_DIM + 3 and g[-4] == 1.0)
    assert differs > 0, "the manager's timings should differ from the oracle's somewhere on a real route"
    assert (remembered > 0) == grounding_memory
    assert (fixed > 0) == target_fix


def test_oracle_phases_carry_the_annotated_targets_fix(tiny):
    """phases="oracle" with ``target_fix``: G_t gains the annotated target's triangulated fix (seeded, the same on
    every build), between the base vector and the ids; the rest of G_t is unchanged."""
    from rivervln.perception.online_phases import oracle_fixes

    cache_features(tiny, MeanColour(), progress=False)
    text = TextEncoder()
    plain = FeatureSamples(tiny, "val", MeanColour.name, text)
    fixed = FeatureSamples(tiny, "val", MeanColour.name, text, target_fix=True)
    ep = fixed.episodes[0]
    expected = oracle_fixes(ep, 0)
    assert np.array_equal(expected, oracle_fixes(ep, 0)) and (expected[:, 2] == 1.0).any()
    for k in range(0, ep.n_frames, 5):
        i = fixed.index.index((0, k, 0))
        g, base = fixed[i]["grounding"].numpy(), plain[i]["grounding"].numpy()
        assert g.size == BASE_GROUNDING_DIM + 3
        assert np.array_equal(g[:-6], base[:-3]) and np.array_equal(g[-3:], base[-3:])
        assert np.array_equal(g[-6:-3], expected[k])


def test_grounding_memory_needs_online_phases(tiny):
    cache_features(tiny, MeanColour(), progress=False)
    with pytest.raises(ValueError, match="online"):
        FeatureSamples(tiny, "val", MeanColour.name, TextEncoder(), grounding_memory=True)
