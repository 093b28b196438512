"""``jaxgrasp render``: render a scene config to depth and segmentation files."""

from __future__ import annotations

import json
import pathlib

__all__ = ["register", "run"]

FORMAT_VERSION = 1


def register(subparsers) -> None:
    """Adds the ``render`` sub-command."""
    p = subparsers.add_parser(
        "render", help="render a scene YAML to depth/segmentation PNG + .npy + intrinsics",
        description="Builds the scene of a configs/scenes/*.yaml file, renders it with "
                    "mjx.ray and writes depth.png (16-bit millimetres), depth.npy (metres), "
                    "segmentation.png/.npy and intrinsics.json.",
    )
    p.add_argument("--scene", required=True, help="scene YAML (configs/scenes/NAME.yaml)")
    p.add_argument("--out", default=None, help="output folder (default out/render/NAME)")
    p.add_argument("--noise", action="store_true", help="apply the default SensorNoise")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.set_defaults(func=run)


def run(args) -> int:
    """Renders ``args.scene`` and writes the files; prints a one-line summary."""
    import time

    import cv2
    import jax
    import numpy as np

    from jaxgrasp.scene import SensorNoise, load_scene_config, render_scene

    scene_path = pathlib.Path(args.scene)
    out = pathlib.Path(args.out) if args.out else pathlib.Path("out/render") / scene_path.stem
    t0 = time.perf_counter()
    scene = load_scene_config(scene_path)
    t1 = time.perf_counter()
    noise = SensorNoise() if args.noise else None
    batch = render_scene(scene, noise=noise, key=jax.random.key(args.seed) if noise else None)
    depth = np.asarray(jax.block_until_ready(batch.depth), np.float32)
    seg = np.asarray(batch.segmentation, np.int32)
    t2 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    cam = batch.camera
    intrinsics = {
        "format_version": FORMAT_VERSION,
        "fx": float(cam.fx), "fy": float(cam.fy), "cx": float(cam.cx), "cy": float(cam.cy),
        "height": cam.height, "width": cam.width,
        "world_from_camera": np.asarray(cam.world_from_camera).tolist(),
        "depth_units": "depth.npy metres; depth.png millimetres (uint16), 0 = no reading",
        "segmentation": "-1 none (255 in the PNG), 0 table, i + 1 object i",
        "objects": [p.spec.family for p in scene.objects],
        "scene": str(scene_path),
    }
    from jaxgrasp.io import atomic_write

    depth_mm = np.clip(np.round(depth * 1000.0), 0, 65535).astype(np.uint16)
    seg_png = np.where(seg < 0, 255, seg).astype(np.uint8)

    def png(image):
        ok, buf = cv2.imencode(".png", image)
        if not ok:
            raise RuntimeError("PNG encoding failed")
        return lambda f: f.write(buf.tobytes())

    atomic_write(out / "depth.png", png(depth_mm))
    atomic_write(out / "segmentation.png", png(seg_png))
    atomic_write(out / "depth.npy", lambda f: np.save(f, depth))
    atomic_write(out / "segmentation.npy", lambda f: np.save(f, seg))
    atomic_write(out / "intrinsics.json",
                  lambda f: f.write(json.dumps(intrinsics, indent=2).encode()))
    hit = float(np.mean(depth > 0))
    print(f"rendered {scene_path.name}: {len(scene.objects)} objects, {cam.width}x{cam.height},"
          f" {hit:.0%} pixels hit; scene {t1 - t0:.1f}s, render {t2 - t1:.1f}s -> {out}/")
    return 0
