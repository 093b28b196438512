"""Warm plan_from_depth (640x480, one scene, pca and antipodal), first-call time and a call with a new gripper, for the checkout given as argv[1] (run it on main and on this branch in one session: python experiments/bench_baselines_before_after.py <checkout> <label>)."""
import sys, time, json
sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[1] + "/tests")
import jax, jax.numpy as jnp, numpy as np
import reference_baselines as ref
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.types import Camera, DepthBatch
import jaxgrasp.planners as P
h, w = 480, 640
f = 0.5 * h / np.tan(np.deg2rad(45.0) / 2)
pose = ref.look_down_pose(0.55)
cam = Camera.create(fx=f, fy=f, cx=(w - 1) / 2, cy=(h - 1) / 2, height=h, width=w, world_from_camera=pose)
d, s = ref.render_boxes(pose, f, f, (w - 1) / 2, (h - 1) / 2, h, w, [((0.0, 0.0, 0.03), (0.05, 0.025, 0.03)), ((0.1, 0.05, 0.02), (0.02, 0.03, 0.02))])
batch = DepthBatch(jnp.asarray(d), cam, None)
g = pr2_gripper(); out = {}
for name in ("pca", "antipodal"):
    t0 = time.perf_counter(); r = jax.block_until_ready(P.plan_from_depth(name, batch, gripper=g, key=jax.random.key(0), num_grasps=16)); first = time.perf_counter() - t0
    ts = []
    for i in range(7):
        t0 = time.perf_counter(); jax.block_until_ready(P.plan_from_depth(name, batch, gripper=g, key=jax.random.key(i), num_grasps=16)); ts.append(time.perf_counter() - t0)
    g2 = pr2_gripper(max_width=0.1)
    t0 = time.perf_counter(); jax.block_until_ready(P.plan_from_depth(name, batch, gripper=g2, key=jax.random.key(0), num_grasps=16)); newg = time.perf_counter() - t0
    out[name] = dict(first_s=round(first, 2), warm_ms=round(1e3 * float(np.median(ts)), 1), new_gripper_call_s=round(newg, 2), status=int(r.status), valid=int(np.asarray(r.grasps.valid).sum()))
print(sys.argv[2], json.dumps(out))
