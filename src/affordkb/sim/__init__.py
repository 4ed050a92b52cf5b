"""The simulation world: part-annotated objects, scenes, cameras, Panda skills and measurements.

Built on robosuite 1.5.2 and MuJoCo 3.3.7. Importing this package does not import robosuite; the
modules that need it (``env``, ``camera``, ``skills``, ``measure``) import it themselves.
"""
