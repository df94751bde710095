"""The dataset's splits, by name (docs/dataset.md): Train and Val draw worlds from the seen families and
phrase instructions with the training lexicon, Test-Unseen uses a held-out world family and the held-out
lexicon (each lexicon is named after the split it serves: :data:`rivervln.tasks.lexicon.LEXICONS`).
The one home of these names: the data format (``rivervln.data.format.SPLITS``), the builder, the closed
loop and the CLI's choices import them."""

TRAIN, VAL, TEST_UNSEEN = "train", "val", "test-unseen"
SPLITS = (TRAIN, VAL, TEST_UNSEEN)
SPLIT_LABELS = {TRAIN: "Train", VAL: "Val", TEST_UNSEEN: "Test-Unseen"}  # as the paper's tables spell them
