"""A checkpoint's results are reported under the method its config records, never under the name of the
folder it sits in or of the method asked for."""

import shutil

import pytest

from rivervln.errors import CheckpointError
from rivervln.evaluation.closed_loop_jobs import resolve_checkpoints
from rivervln.policies import checkpoint
from rivervln.policies.factory import DEFAULT_CHECKPOINT


def test_a_checkpoint_under_another_methods_name_is_refused(tmp_path):
    shutil.copytree(DEFAULT_CHECKPOINT, tmp_path / "runs" / "gnm-style")
    with pytest.raises(CheckpointError, match="holds a 'pgt-nav' checkpoint, not 'gnm-style'"):
        resolve_checkpoints(tmp_path / "runs", ["gnm-style"])
    with pytest.raises(CheckpointError, match="not 'gnm-style'"):
        checkpoint.load_runs(tmp_path / "runs")
    with pytest.raises(CheckpointError, match="not 'no-temporal'"):
        resolve_checkpoints(DEFAULT_CHECKPOINT, ["no-temporal"])


def test_a_checkpoint_of_the_method_asked_for_and_its_variants_resolve():
    got = resolve_checkpoints(DEFAULT_CHECKPOINT, ["pgt-nav", "pgt-nav-learned-stop", "expert"])
    assert got == {"pgt-nav": DEFAULT_CHECKPOINT, "pgt-nav-learned-stop": DEFAULT_CHECKPOINT, "expert": None}
    shipped = resolve_checkpoints(None, ["gnm-style", "pgt-nav"])
    assert {m: p.name for m, p in shipped.items()} == {"gnm-style": "gnm-style", "pgt-nav": "pgt-nav"}
