import torch

from rivervln.evaluation.sensitivity import NO_MODEL, VARIANTS, evaluate_sensitivity, sensitivity_markdown
from rivervln.language.text_encoder import TextEncoder
from rivervln.perception.feature_cache import cache_features
from rivervln.policies.feature_samples import FeatureSamples
from stand_in_backbones import MeanColour


class Copycat(torch.nn.Module):
    """Repeats the last motion increment: uses nothing but the motion history."""

    def forward(self, x):
        return x.motion[:, -1:, :3].expand(-1, 6, -1)


class LooksAtGrounding(torch.nn.Module):
    """Steers by the grounding box's centre: moves only when G_t changes."""

    def forward(self, x):
        cx = (x.grounding[:, 0] + x.grounding[:, 2]) / 2
        inc = torch.zeros(len(cx), 6, 3)
        inc[..., 0] = 1.0
        inc[..., 1] = (0.5 - cx)[:, None] * 0.2
        return inc


def test_sensitivity_finds_what_a_model_uses(tiny):
    cache_features(tiny, MeanColour(), progress=False)
    data = FeatureSamples(tiny, "val", MeanColour.name, TextEncoder())
    res = evaluate_sensitivity({"copycat": Copycat(), "grounded": LooksAtGrounding()}, data, batch=64)
    assert set(res["copycat"]) == set(VARIANTS) and set(res["no model"]) == set(NO_MODEL)
    cc = res["copycat"]
    assert abs(cc["true inputs"]["teacher_ade"] - res["no model"]["repeat the last increment"]["teacher_ade"]) < 1e-6
    for v in ("visual shuffled", "instruction from another sample", "grounding zeroed"):
        assert cc[v]["teacher_ade"] == cc["true inputs"]["teacher_ade"], v
    assert cc["motion from another sample"]["teacher_ade"] != cc["true inputs"]["teacher_ade"]
    g = res["grounded"]
    assert g["grounding zeroed"]["lateral_w6"] != g["true inputs"]["lateral_w6"]
    assert g["visual shuffled"]["lateral_w6"] == g["true inputs"]["lateral_w6"]
    assert "| copycat | motion from another sample |" in sensitivity_markdown(res)
