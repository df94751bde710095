"""The shape of all-MiniLM-L6-v2, without torch: what the text encoder builds and a policy's
``text_dim`` must equal (the registry, the policy config and the CLI read it without importing torch).

From the model's ``config.json`` (sentence-transformers/all-MiniLM-L6-v2: BERT, vocab_size 30522,
hidden_size 384, num_hidden_layers 6, num_attention_heads 12, intermediate_size 1536,
max_position_embeddings 512) and its sentence-transformers ``max_seq_length`` 256.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BertShape:
    vocab: int  # WordPiece vocabulary
    dim: int  # hidden size: the sentence embedding's length
    layers: int
    heads: int
    ff: int  # feed-forward width
    positions: int  # position embeddings
    max_tokens: int  # the sentence model's max_seq_length


MINILM_L6 = BertShape(vocab=30522, dim=384, layers=6, heads=12, ff=1536, positions=512, max_tokens=256)
TEXT_DIM = MINILM_L6.dim  # the instruction embedding's length
