"""Depth rendering throughput: mjx.ray (jitted, vmapped) against mujoco.Renderer (OpenGL).

For a cluttered scene of 6 objects (drawn from mugs, bowls, bottles, rocks, boxes, bananas,
cylinders: boxes, capsules and convex meshes) at 160 x 120 and 640 x 480: compile time, warm
frames/s of one scene (and with ``mesh_method="mjx"``, mjx.ray's per-triangle meshes, for
comparison), warm frames/s of a batch of scenes of the same topology (object poses
perturbed), and the time per frame of ``mujoco.Renderer`` depth (EGL) on the same scene, all
in one run. Runs on whatever backend JAX has (CPU here, GPU unchanged).

    python experiments/bench_render.py --out results/bench_render.json [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from jaxgrasp.scene import (  # noqa: E402
    CameraSpec,
    camera_from_spec,
    render_depth,
    sample_scene,
    scene_model,
)

BENCH_FAMILIES = ("mug", "bowl", "bottle", "rock", "box", "banana", "cylinder")


def _time(fn, reps: int) -> float:
    """Mean seconds per call after one warm-up call."""
    jax.block_until_ready(fn())
    start = time.perf_counter()
    for _ in range(reps):
        jax.block_until_ready(fn())
    return (time.perf_counter() - start) / reps


def bench_size(scene, height: int, width: int, batch: int, reps: int) -> dict:
    """Numbers for one image size."""
    cam_spec = CameraSpec(height=height, width=width)
    scene = scene.__class__(scene.objects, scene.table_height, scene.table_half_size, cam_spec)
    model, m, d = scene_model(scene)
    camera = camera_from_spec(cam_spec)

    t0 = time.perf_counter()
    jax.block_until_ready(render_depth(m, d, camera).depth)
    compile_single = time.perf_counter() - t0
    single = _time(lambda: render_depth(m, d, camera).depth, reps)
    # mjx.ray's own per-triangle mesh intersection, for the ratio to the convex-plane path
    triangles = _time(lambda: render_depth(m, d, camera, mesh_method="mjx").depth,
                      max(1, reps // 2))

    rng = np.random.default_rng(0)
    qpos = np.tile(np.asarray(d.qpos), (batch, 1))
    for i in range(len(scene.objects)):  # shift each object a little per batch element
        qpos[:, 7 * i:7 * i + 2] += rng.uniform(-0.01, 0.01, size=(batch, 2))
    data = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + jnp.shape(x)), d)
    data = data.replace(qpos=jnp.asarray(qpos, jnp.float32))
    t0 = time.perf_counter()
    jax.block_until_ready(render_depth(m, data, camera).depth)
    compile_batch = time.perf_counter() - t0
    batched = _time(lambda: render_depth(m, data, camera).depth, max(1, reps // 2))

    mj_data = mujoco.MjData(model)
    mujoco.mj_forward(model, mj_data)
    renderer = mujoco.Renderer(model, height=height, width=width)
    renderer.enable_depth_rendering()

    def gl():
        renderer.update_scene(mj_data, camera="depth_camera")
        return renderer.render()

    gl()
    start = time.perf_counter()
    gl_reps = max(reps, 10)
    for _ in range(gl_reps):
        gl()
    gl_time = (time.perf_counter() - start) / gl_reps
    renderer.close()
    return {
        "height": height, "width": width, "ngeom": int(model.ngeom),
        "compile_s_single": compile_single, "compile_s_batch": compile_batch,
        "mjx_ray_fps_single": 1.0 / single, "mjx_ray_s_per_frame_single": single,
        "mjx_ray_triangle_meshes_fps_single": 1.0 / triangles,
        "batch": batch, "mjx_ray_fps_batch": batch / batched,
        "mujoco_renderer_fps": 1.0 / gl_time, "mujoco_renderer_s_per_frame": gl_time,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/bench_render.json")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, small batch")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    backend = jax.default_backend()
    gpu = backend == "gpu"
    reps = 3 if args.quick else (20 if gpu else 5)
    batches = {(120, 160): 64 if gpu else (4 if args.quick else 8),
               (480, 640): 16 if gpu else 2}
    scene = sample_scene(jax.random.key(args.seed), layout="cluttered", num_objects=6,
                         families=BENCH_FAMILIES)
    results = {
        "format_version": 1,
        "backend": backend,
        "devices": [str(dev) for dev in jax.devices()],
        "machine": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "scene": [p.spec.family for p in scene.objects],
        "sizes": [],
    }
    for (h, w), batch in batches.items():
        row = bench_size(scene, h, w, batch, reps)
        results["sizes"].append(row)
        print(f"{w}x{h} ({row['ngeom']} geoms) on {backend}: mjx.ray "
              f"{row['mjx_ray_fps_single']:.2f} fps single, "
              f"{row['mjx_ray_fps_batch']:.2f} fps in batches of {batch} "
              f"[{row['mjx_ray_triangle_meshes_fps_single']:.2f} fps with triangle meshes] "
              f"(compile {row['compile_s_single']:.1f}s / {row['compile_s_batch']:.1f}s); "
              f"mujoco.Renderer {row['mujoco_renderer_fps']:.1f} fps", flush=True)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(results, f, indent=2)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
