"""The simulator adapter: object models (``affordkb.objects``) as MJCF, scenes, the environment, cameras,
Panda skills, measurements, and the simulator as a pose source.

Built on robosuite 1.5.2 and MuJoCo 3.3.7. Importing this package does not import robosuite; the
modules that need it (``env``, ``camera``, ``skills``, ``measure``) import it themselves.
"""
