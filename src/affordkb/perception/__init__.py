"""Perception: RGB-D frames to the dynamic scene graph the rules reason over."""
