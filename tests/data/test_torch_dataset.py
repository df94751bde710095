import torch

from rivervln.data.torch_dataset import RiverVLNSamples


def test_samples_have_the_papers_shape(tiny):
    ds = RiverVLNSamples(tiny, "train")
    first = ds[0]
    assert len(ds) == 4 * ds.n_frames
    assert first["images"].shape == (20, 3, 288, 512) and first["images"].dtype == torch.uint8
    assert first["motion"].shape == (20, 3) and first["targets"].shape == (6, 3)
    assert first["mask"].tolist() == [False] * 19 + [True], "missing history is masked"
    assert first["images"][:19].sum() == 0 and first["images"][19].sum() > 0
    later = ds[4 * 25]
    assert bool(later["mask"].all())
    assert later["grounding"].shape == (5,)
    assert torch.isclose(later["targets"][:, 0].sum(), torch.tensor(6.0), atol=1.0), "~1 m per increment"
    lean = RiverVLNSamples(tiny, "val", load_images=False)
    s = lean[len(lean) - 1]
    assert "images" not in s and s["frame_ids"][-1] == lean.n_frames - 1
    assert isinstance(s["instruction"], str) and s["instruction"]
