"""Renders a cluttered scene to a PNG.

Run:  MUJOCO_GL=egl python -m affordkb.sim.snapshot --out docs/img/clutter.png
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Render a cluttered affordkb scene from a camera to a PNG.")
    ap.add_argument("--out", type=Path, default=Path("docs/img/clutter.png"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--target", default="Mug", help="object category at the centre of the clutter")
    ap.add_argument("--count", type=int, default=None, help="distractors (default: 6-8 from the seed)")
    ap.add_argument("--camera", default="agentview")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--settle", type=int, default=10, help="control steps to let objects settle first")
    args = ap.parse_args(argv)

    import cv2

    from affordkb.sim.camera import Cameras
    from affordkb.sim.env import make_env
    from affordkb.sim.scene import clutter_scene

    layout = clutter_scene(args.target, seed=args.seed, count=args.count)
    # Multisampling only for the picture: perception frames keep exact per-pixel depth.
    env = make_env(layout, camera_names=(args.camera,), msaa_samples=4)
    env.settle(args.settle)
    frame = Cameras(env, args.width, args.height).render(args.camera, depth=False, segmentation=False)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)):
        print(f"could not write {args.out}", file=sys.stderr)
        return 1
    print(f"wrote {args.out} ({args.width}x{args.height}, camera {args.camera}, seed {args.seed}): "
          + ", ".join(m.name for m in layout.models))
    return 0


if __name__ == "__main__":
    sys.exit(main())
