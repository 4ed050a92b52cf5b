import importlib.util
import os

# Offscreen rendering on the CPU; must be set before MuJoCo or robosuite is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

# Without the `sim` extra there is nothing to test here.
if importlib.util.find_spec("robosuite") is None or importlib.util.find_spec("mujoco") is None:
    collect_ignore_glob = ["test_*.py"]
