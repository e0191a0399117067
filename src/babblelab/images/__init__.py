"""Where the robot's views come from: the procedural renderer, a folder of photos, uploaded bytes."""

from babblelab.images.decode import ImageError, decode_image
from babblelab.images.render import OBJECT_IDS, generic_view, rendered_view

__all__ = ["OBJECT_IDS", "ImageError", "decode_image", "generic_view", "rendered_view"]
