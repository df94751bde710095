"""The learned policies (LeRobot's shape): one package per method family, each with its
``configuration_*.py`` (registered presets), ``modeling_*.py`` (the torch module) and
``processor_*.py`` (perception -> the model's inputs); the registry they fill
(:mod:`~rivervln.policies.registry`), the checkpoint format, the factory (checkpoint -> a policy ready
for an agent, on ONNX Runtime or eager PyTorch) and training.

Importing this package registers every family's configurations (no torch); the models and
processors register when :mod:`rivervln.policies.modeling` is imported.
"""

from rivervln.policies.gnm import configuration_gnm  # noqa: F401  (registers GNM-style)
from rivervln.policies.pgt_nav import configuration_pgt_nav  # noqa: F401  (registers PGT-NAV and its ablations)
from rivervln.policies.vint import configuration_vint  # noqa: F401  (registers ViNT-style)
