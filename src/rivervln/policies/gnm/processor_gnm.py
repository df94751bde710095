"""GNM-style's processor: the context and the goal only (:class:`~rivervln.policies.processor.ContextProcessor`)."""

from rivervln.policies.processor import ContextProcessor
from rivervln.policies.registry import register_processor


@register_processor("gnm-style")
class GNMProcessor(ContextProcessor):
    pass
