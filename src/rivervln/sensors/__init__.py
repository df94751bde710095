"""The forward camera: camera model, headless renderer (RGB + instance ids), grounding boxes, detector."""

from rivervln.sensors.appearance import Appearance
from rivervln.sensors.boxes import GroundingBox, grounding_boxes, id_boxes
from rivervln.sensors.camera import CameraModel, CameraMount
from rivervln.sensors.detector import Detection, Detector, DetectorConfig, SimulatedDetector, public_detections
from rivervln.sensors.renderer import Frame, Renderer, create_context

__all__ = ["Appearance", "CameraModel", "CameraMount", "Detection", "Detector", "DetectorConfig", "Frame",
           "GroundingBox", "Renderer", "SimulatedDetector", "create_context", "grounding_boxes", "id_boxes",
           "public_detections"]
