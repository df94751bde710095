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
