import pytest
import torch

from rivervln.language.text_encoder import TextEncoder, WordPiece, model_dir


def test_wordpiece_tokenizer():
    tok = WordPiece(model_dir() / "vocab.txt")
    ids = tok.encode("Pass the starboard-side archway!")
    assert ids[0] == tok.cls and ids[-1] == tok.sep
    inv = {v: k for k, v in tok.vocab.items()}
    assert [inv[i] for i in ids[1:-1]] == ["pass", "the", "starboard", "-", "side", "archway", "!"]
    split = [inv[i] for i in tok.encode("rivervln")[1:-1]]
    assert len(split) > 1 and all(p.startswith("##") for p in split[1:]), "unknown words become word pieces"


def test_embeddings_are_unit_cached_and_meaningful():
    enc = TextEncoder()
    texts = ["Pass through the left opening of the bridge, then stop beside the red building.",
             "Go through the left arch of the bridge and halt next to the red block.",
             "The weather is sunny and warm today."]
    e = enc.encode(texts)
    assert e.shape == (3, 384)
    assert torch.allclose(e.norm(dim=1), torch.ones(3), atol=1e-5)
    sim = e @ e.T
    assert sim[0, 1] > sim[0, 2] + 0.2, "paraphrases are closer than unrelated text"
    again = enc.encode([texts[1], texts[0]])
    assert torch.equal(again[0], e[1]) and len(enc._cache) == 3, "cached per instruction"


def _safetensors(tensors: dict, header_patch: dict | None = None) -> bytes:
    import json
    import struct

    header, blobs, at = {}, [], 0
    for name, t in tensors.items():
        raw = t.numpy().tobytes()
        header[name] = {"dtype": {"torch.float32": "F32", "torch.int64": "I64"}[str(t.dtype)],
                        "shape": list(t.shape), "data_offsets": [at, at + len(raw)]}
        blobs.append(raw)
        at += len(raw)
    header.update(header_patch or {})
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text)) + text + b"".join(blobs)


def test_weights_file_reads_its_tensors(tmp_path):
    import torch

    from rivervln.language.text_encoder import load_safetensors

    path = tmp_path / "w.safetensors"
    path.write_bytes(_safetensors({"a": torch.arange(6, dtype=torch.float32).reshape(2, 3),
                                   "b": torch.tensor([7], dtype=torch.int64)}))
    out = load_safetensors(path)
    assert torch.equal(out["a"], torch.arange(6, dtype=torch.float32).reshape(2, 3))
    assert out["b"].tolist() == [7]


@pytest.mark.parametrize("case", ["fifo", "garbage", "empty", "past-end", "bad-dtype", "short-shape", "deep"])
def test_damaged_weights_are_a_named_error_not_a_hang_or_traceback(tmp_path, case):
    import os

    import torch

    from rivervln.language.text_encoder import TextEncoderUnavailable, load_safetensors

    path = tmp_path / "w.safetensors"
    good = {"a": torch.zeros(4, dtype=torch.float32)}
    if case == "fifo":
        os.mkfifo(path)
    else:
        data = {"garbage": b"\xff" * 64, "empty": b"",
                "past-end": _safetensors(good, {"a": {"dtype": "F32", "shape": [4], "data_offsets": [0, 10**9]}}),
                "bad-dtype": _safetensors(good, {"a": {"dtype": "F4", "shape": [4], "data_offsets": [0, 16]}}),
                "short-shape": _safetensors(good, {"a": {"dtype": "F32", "shape": [5], "data_offsets": [0, 16]}}),
                "deep": None}[case]
        if data is None:
            text = ("[" * 100000 + "]" * 100000).encode()
            data = len(text).to_bytes(8, "little") + text
        path.write_bytes(data)
    with pytest.raises(TextEncoderUnavailable, match="FIFO|damaged"):
        load_safetensors(path)
