import dataclasses
import math

import numpy as np
import pytest
import torch

from rivervln.errors import ConfigError
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.losses import LAMBDA, trajectory_loss
from rivervln.policies.modeling import build_policy as _build
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import METHOD_NAMES, config_of, method_of
from rivervln.tasks.plan import PHASES

STATS = IncrementStats((0.996, 0.0, 0.0), (0.055, 0.021, 0.025))


def build_policy(cfg):
    return _build(cfg, STATS)


def batch(b=4, h=20, seed=0):
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(b, h, dtype=torch.bool)
    mask[0, :12] = False  # the start of a route: missing history
    return PolicyInputs(torch.randn(b, h, 8 * 1280, generator=g), torch.randn(b, h, 4, generator=g).abs(), mask,
                        torch.randn(b, 384, generator=g), torch.randint(0, 7, (b,), generator=g),
                        torch.randn(b, 14, generator=g))


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_every_method_predicts_six_increments(method):
    torch.manual_seed(0)
    model = build_policy(config_of(method)).eval()
    out = model(batch())
    assert out.shape == (4, 6, 3) and torch.isfinite(out).all()


def test_missing_history_is_ignored():
    torch.manual_seed(0)
    model = build_policy(config_of("pgt-nav")).eval()
    x = batch()
    a = model(x)
    x.visual[0, :12] = 1e3  # garbage where the mask says there is nothing
    x.motion[0, :12] = -1e3
    assert torch.allclose(model(x)[0], a[0], atol=1e-5)


def test_ablations_are_switches():
    x = batch()
    torch.manual_seed(0)
    full = build_policy(config_of("pgt-nav")).eval()
    torch.manual_seed(0)
    no_phase = build_policy(config_of("no-phase")).eval()
    changed = PolicyInputs(x.visual, x.motion, x.mask, x.text, (x.phase + 1) % 7, x.grounding)
    assert not torch.allclose(full(x), full(changed)), "PGT-NAV reads the phase"
    assert torch.allclose(no_phase(x), no_phase(changed)), "w/o Phase does not"
    no_temporal = build_policy(config_of("no-temporal")).eval()
    older = PolicyInputs(x.visual.clone(), x.motion, x.mask, x.text, x.phase, x.grounding)
    older.visual[:, :-1] = 0
    assert torch.allclose(no_temporal(x), no_temporal(older)), "w/o Temporal sees only the latest frame"
    with pytest.raises(ConfigError):
        config_of("gnm-style", use_phase=True)
    assert PolicyConfig.from_dict(config_of("vint-style").to_dict()).kind == "vint-style"


def test_loss_terms():
    true = torch.tensor([[[1.0, 0.0, 0.0]] * 6, [[1.0, 0.2, 0.1]] * 6])
    phase = torch.tensor([PHASES.index("approach"), PHASES.index("stop")])
    visible = torch.tensor([1, 0])
    perfect = trajectory_loss(true.clone(), true, phase, visible)
    assert all(float(v) < 1e-6 for v in perfect.values())
    off = true.clone()
    off[0, :, 1] += 0.3  # drifting sideways on a straight stretch
    terms = trajectory_loss(off, true, phase, visible)
    assert terms["straight"] > 0 and terms["relation"] > 0 and terms["delta"] > 0
    assert torch.isclose(terms["total"], sum(LAMBDA[k] * terms[k] for k in LAMBDA))
    heading = true.clone()
    heading[1, :, 2] += 2 * math.pi  # a full turn is no error
    assert trajectory_loss(heading, true, phase, visible)["delta"] < 1e-5
    longer = true.clone()
    longer[1, :, 0] *= 2
    assert trajectory_loss(longer, true, phase, visible)["stop"] > 0, "a stopping vessel must not plan to run on"


def test_a_real_training_step_reduces_the_loss():
    torch.manual_seed(0)
    model = build_policy(config_of("pgt-nav", dim=64, layers=1, dropout=0.0))
    x = batch(b=8)
    true = torch.randn(8, 6, 3) * torch.tensor([0.1, 0.1, 0.05]) + torch.tensor([1.0, 0.0, 0.0])
    phase, visible = x.phase, torch.ones(8)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=1e-4)
    first = None
    for _ in range(40):
        loss = trajectory_loss(model(x), true, phase, visible)["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        first = first if first is not None else loss.item()
    assert loss.item() < 0.5 * first


def test_increment_processor_round_trips_and_centres_the_output():
    from rivervln.policies.processor import IncrementScaler

    scaler = IncrementScaler(STATS)
    inc = torch.tensor([[1.1, -0.02, 0.03], [0.9, 0.04, -0.01]])
    assert torch.allclose(scaler.denormalise(scaler.normalise(inc)), inc, atol=1e-6)
    assert scaler.normalise(torch.tensor(STATS.mean)).abs().max() < 1e-6
    masked = scaler.normalise(inc[None], torch.tensor([[False, True]]))
    assert torch.equal(masked[0, 0], torch.zeros(3)), "padding stays zero"
    assert IncrementStats.from_dict(STATS.to_dict()) == STATS
    with pytest.raises(ConfigError, match="stds > 0"):
        IncrementStats((1.0, 0.0, 0.0), (0.1, 0.0, 0.1))
    with pytest.raises(ConfigError, match="unknown key"):
        IncrementStats.from_dict(STATS.to_dict() | {"gain": 2})


def test_statistics_come_from_the_increments():
    rng = np.random.default_rng(0)
    inc = np.column_stack([rng.normal(1.0, 0.05, 500), rng.normal(0.0, 0.02, 500), np.zeros(500)])
    stats = IncrementStats.from_increments(inc)
    assert abs(stats.mean[0] - 1.0) < 0.01 and abs(stats.std[1] - 0.02) < 0.003
    assert stats.std[2] == pytest.approx(1e-3), "a component that never varies gets the floor, not zero"


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_the_registry_names_each_config_it_builds(method):
    assert method_of(config_of(method)) == method
    assert method_of(config_of(method, dim=64, heads=4, layers=1)) == method


def test_newest_frame_keeps_its_column_layout_older_frames_their_mean():
    torch.manual_seed(0)
    model = build_policy(config_of("pgt-nav")).eval()
    x = batch()
    out = model(x)

    def flipped(frames):
        v = x.visual.view(4, 20, 8, 1280).clone()
        v[:, frames] = v[:, frames].flip(2)  # mirror the column order of those frames
        return PolicyInputs(v.view(4, 20, -1), x.motion, x.mask, x.text, x.phase, x.grounding)

    older = (model(flipped(slice(0, 19))) - out).abs().max()
    newest = (model(flipped(slice(19, 20))) - out).abs().max()
    assert older < 1e-6 < 1e-4 < newest, f"older frames enter by their mean ({older}), the newest ({newest})"


def test_motion_dropout_only_in_training_and_speed_is_read():
    torch.manual_seed(0)
    model = build_policy(config_of("pgt-nav", motion_dropout=0.5))
    x = batch(b=64)
    model.eval()
    assert torch.equal(model(x), model(x)), "no dropout of any kind in eval"
    faster = PolicyInputs(x.visual, x.motion.clone(), x.mask, x.text, x.phase, x.grounding)
    faster.motion[..., 3] += 1.0
    assert not torch.allclose(model(faster), model(x)), "PGT-NAV reads the speed"
    torch.manual_seed(0)
    blind = build_policy(config_of("pgt-nav", motion_dim=3)).eval()
    assert torch.allclose(blind(faster), blind(x)), "motion_dim 3 leaves the speed out"
    model.train()
    torch.manual_seed(1)
    a = model(x)
    torch.manual_seed(1)
    model.cfg = config_of("pgt-nav", motion_dropout=0.0, dropout=0.1)
    b = model(x)
    assert not torch.allclose(a, b), "in training whole motion histories are hidden"
    with pytest.raises(ConfigError):
        config_of("pgt-nav", motion_dropout=1.0)


def test_outputs_are_scaled_by_the_targets_statistics():
    from rivervln.policies.processor import IncrementScaler

    stats = IncrementStats((1.0, 0.0, 0.0), (0.05, 0.03, 0.09), (0.98, 0.0, 0.0), (0.14, 0.13, 0.12))
    scaler = IncrementScaler(stats)
    one = torch.ones(3)
    assert torch.allclose(scaler.denormalise(one), torch.tensor([1.12, 0.13, 0.12]))
    assert torch.allclose(scaler.normalise(torch.tensor([1.05, 0.03, 0.09])), one), "inputs by their own"
    assert IncrementStats.from_dict(stats.to_dict()) == stats
    legacy = IncrementStats.from_dict({"increment_mean": [1, 0, 0], "increment_std": [0.1, 0.1, 0.1]})
    assert legacy.out_std == legacy.std and "target_std" not in legacy.to_dict(), "older checkpoints unchanged"
    rng = np.random.default_rng(0)
    inc, targets = rng.normal(0, 0.03, (500, 3)), rng.normal(0, 0.13, (100, 6, 3))
    fitted = IncrementStats.from_increments(inc, targets)
    assert abs(fitted.std[1] - 0.03) < 0.005 and abs(fitted.out_std[1] - 0.13) < 0.01
    with pytest.raises(ConfigError, match="both"):
        IncrementStats((1.0, 0.0, 0.0), (0.1,) * 3, (1.0, 0.0, 0.0), None)


def test_phase_age_and_grounding_ids_reach_pgt_nav():
    torch.manual_seed(0)
    model = build_policy(config_of("pgt-nav")).eval()
    x = batch()
    x.grounding[:, 11:] = torch.tensor([3.0, -1.0, 0.0])  # category 3, no colour, left
    older = dataclasses.replace(x, phase_age=torch.full((4,), 30.0))
    assert not torch.allclose(model(x), model(older), atol=1e-5), "the phase age enters E_s"
    right = dataclasses.replace(x, grounding=x.grounding.clone())
    right.grounding[:, 13] = 2.0
    assert not torch.allclose(model(x), model(right), atol=1e-5), "the side id enters E_g"
    far = dataclasses.replace(x, phase_age=torch.full((4,), 1e4))  # clipped: no blow-up on a very long phase
    assert torch.isfinite(model(far)).all()
    legacy = build_policy(config_of("pgt-nav", phase_age=False, grounding_id_embeddings=False)).eval()
    assert torch.allclose(legacy(x), legacy(older)), "a legacy model ignores the age"
    state = {k.replace("grounding.mlp.", "grounding."): v for k, v in legacy.state_dict().items()}
    again = build_policy(config_of("pgt-nav", phase_age=False, grounding_id_embeddings=False))
    again.load_state_dict(state)  # the pre-encoder layout of E_g's weights still loads
    assert torch.allclose(again.eval()(x), legacy(x))
