"""The one registry of methods, filled by the families' decorators: the paper's table order, one model and
one processor per kind, and no second registration of a name."""

import pytest

from rivervln.errors import ConfigError
from rivervln.policies import registry
from rivervln.policies.configuration import MODEL_KINDS
from rivervln.policies.modeling import build_policy, make_processor
from rivervln.policies.processor import ContextProcessor, IncrementStats


def test_the_families_register_every_row_of_the_papers_tables_in_order():
    assert registry.METHOD_NAMES == ("gnm-style", "vint-style", "no-phase", "no-temporal", "no-grounding", "pgt-nav")
    assert [m.row for m in registry.METHODS.values()] == sorted(m.row for m in registry.METHODS.values())
    assert {m.name for m in registry.METHODS.values() if m.phase_aware} == {"no-temporal", "no-grounding", "pgt-nav"}
    ablations = {"no-phase": {"use_phase": False}, "no-temporal": {"history": 1},
                 "no-grounding": {"use_grounding": False}}
    for name, switch in ablations.items():  # each ablation is PGT-NAV with one switch
        assert registry.method(name).preset == switch and registry.config_of(name).kind == "pgt-nav"
        assert registry.method_of(registry.config_of(name)) == name


def test_every_kind_has_its_model_and_processor_and_the_baselines_get_no_phase_or_grounding():
    assert set(registry.MODEL_CLASSES) == set(registry.PROCESSORS) == set(MODEL_KINDS)
    for name in registry.METHOD_NAMES:
        cfg = registry.config_of(name, dim=32, heads=4, layers=1)
        assert type(build_policy(cfg, IncrementStats.nominal())) is registry.model_class(cfg.kind)
        assert isinstance(make_processor(cfg), ContextProcessor) == (cfg.kind != "pgt-nav")


def test_a_second_registration_or_an_unknown_kind_is_refused():
    with pytest.raises(ConfigError, match="registered twice"):
        registry.register_method("pgt-nav", "again", row=9)(dict)
    with pytest.raises(ConfigError, match="registered twice"):
        registry.register_model("pgt-nav")(object)
    with pytest.raises(ConfigError, match="unknown policy kind"):
        registry.register_processor("diffusion")
    with pytest.raises(ConfigError, match="unknown method"):
        registry.method("act")
    assert registry.METHOD_NAMES[-1] == "pgt-nav" and registry.MODEL_CLASSES["pgt-nav"] is not object
