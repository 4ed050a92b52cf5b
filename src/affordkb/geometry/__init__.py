"""Geometry without a simulator: FCL collision bodies and their distances, swept volumes, and an object's
convex pieces grouped by part (``ObjectGeometry``, from an object model or from perceived points)."""
