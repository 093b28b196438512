"""Seed 000 reproduction: Fig. 4 (grasps on three shape classes), Table 1 (time and nodes per
expansion level) and a physical check of the planner's grasps in the simulator.

    python experiments/seed000_results.py [--quick] [--parts 100] [--out out/seed000]

Writes ``OUT/fig4_{square,bracket,curved}.png`` and ``OUT/results.json`` and prints tables.

Set-up: the paper's camera is 640 x 480; parts are drawn at 0.25 mm per pixel for Fig. 4 and
Table 1 (the paper does not give its scale), at 0.5 mm per pixel on 288 x 288 images for the
physical check. The gripper is the PR2-like parallel jaw (``jaxgrasp.grippers.pr2_gripper``);
its finger rectangle covers the finger and the simulator's pre-grasp clearance (the fingers
descend ``SimConfig.finger_clearance`` outside the contacts), and the usable stroke is the
maximum width less that clearance on both sides.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import cv2
import jax
import numpy as np

from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.io import atomic_write_bytes
from jaxgrasp.planners import quadtree as qt
from jaxgrasp.runtime import enable_compilation_cache, progress
from jaxgrasp.scene import planar_parts as pp

FORMAT_VERSION = 1
PAPER_TABLE1_S = [0.093233, 0.453123, 1.20644, 2.4762, 7.79045]


def atomic_write(path: Path, data: bytes) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_bytes(path, data)


def planner_config(resolution: float, **overrides):
    """The PR2 gripper with the simulator's pre-grasp clearance folded in, at ``resolution``.

    Returns (config, gripper, hand): the QuadtreeConfig (its static maxima cover this gripper
    at this resolution), the GripperSpec the planner gets, and the hand's sizes in pixels
    (what the planner computes from them inside ``plan``) for drawing and checking.
    """
    from jaxgrasp.sim import SimConfig

    pr2 = pr2_gripper()
    clearance = SimConfig.from_yaml().finger_clearance
    # The rectangle spans [clearance / 2, clearance + thickness] outside each contact: the
    # finger's footprint at the pre-grasp with a margin, not the band the pad closes through.
    gripper = dataclasses.replace(pr2, max_width=pr2.max_width - 2 * clearance,
                                  finger_thickness=pr2.finger_thickness + 0.5 * clearance)
    hand = dict(max_opening_px=int(math.floor(gripper.max_width / resolution)),
                finger_clearance_px=int(math.floor(0.5 * clearance / resolution)),
                finger_thickness_px=int(math.ceil(gripper.finger_thickness / resolution)),
                pad_width_px=int(math.ceil(gripper.pad_width / resolution)))
    base = dict(finger_clearance_px=hand["finger_clearance_px"],
                max_stroke_px=max(256, hand["max_opening_px"] + 1),
                max_finger_thickness_px=max(32, hand["finger_thickness_px"] + 1),
                max_pad_width_px=max(64, hand["pad_width_px"] + 1))
    base.update(overrides)
    return qt.QuadtreeConfig(**base), gripper, hand


def finger_rectangles(c1, c2, hand: dict) -> list[np.ndarray]:
    """Corners (col, row) of the two finger rectangles of the linear finger model."""
    p1 = np.array([c1[1], c1[0]], float)
    p2 = np.array([c2[1], c2[0]], float)
    u = (p2 - p1) / max(np.linalg.norm(p2 - p1), 1e-9)
    v = np.array([-u[1], u[0]])
    a0 = hand["finger_clearance_px"]
    a1 = a0 + hand["finger_thickness_px"]
    h = hand["pad_width_px"] / 2
    rects = []
    for p, s in ((p1, -1.0), (p2, 1.0)):
        rects.append(np.array([p + s * a0 * u + h * v, p + s * a1 * u + h * v,
                               p + s * a1 * u - h * v, p + s * a0 * u - h * v]))
    return rects


def rectangles_free(solid: np.ndarray, rects) -> bool:
    """Independent check: no object pixel inside either finger rectangle."""
    mask = np.zeros(solid.shape, np.uint8)
    for r in rects:
        cv2.fillPoly(mask, [np.round(r * 16).astype(np.int32)], 1, shift=4)
    return not bool(np.any(mask.astype(bool) & solid))


def draw(rep_final: np.ndarray, info: dict, hand: dict, title: str) -> np.ndarray:
    """The final image (shell coloured by orientation) with the grasp drawn on it."""
    final = rep_final
    shell = (final >= 1) & (final <= 254)
    hue = ((final.astype(np.float32) - 1) / 254 * 180).astype(np.uint8)
    hsv = np.stack([hue, np.full_like(hue, 255), np.full_like(hue, 255)], -1)
    colour = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    img = np.where(final[..., None] == 255, 255, 0).astype(np.uint8).repeat(3, -1)
    img = np.where(shell[..., None], colour, img)
    img = np.where(final[..., None] == 255, np.array([200, 200, 200], np.uint8), img)
    c1, c2 = np.asarray(info["contacts"][0]).tolist()
    for rect in finger_rectangles(c1, c2, hand):
        cv2.polylines(img, [np.round(rect).astype(np.int32)], True, (255, 0, 0), 2)
    cv2.line(img, (c1[1], c1[0]), (c2[1], c2[0]), (0, 160, 0), 2)
    for c in (c1, c2):
        cv2.circle(img, (c[1], c[0]), 5, (0, 0, 255), -1)
    cy, cx = np.asarray(info["centre"]).tolist()
    cv2.drawMarker(img, (int(round(cx)), int(round(cy))), (0, 200, 255), cv2.MARKER_CROSS, 16, 2)
    cv2.putText(img, title, (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2)
    return img


def fig4(out: Path, params) -> dict:
    """Square (straight convex), L bracket (straight concave), peanut (curved concave)."""
    res = 0.00025
    config, gripper, hand = planner_config(res)
    parts = {"square": pp.square(side=0.05),
             "bracket": pp.l_bracket(length=0.08, height=0.06, arm=0.02),
             "curved": pp.peanut(radius=0.02, spacing=0.03)}
    images = np.stack([pp.rasterize(p, resolution=res, shape=(480, 640), yaw=0.3)
                       for p in parts.values()])
    rep = qt.represent(images, config=config)
    result = qt.plan(params, images, config=config, gripper=gripper, pixel_size=res)
    rows = {}
    cone = math.atan(config.mu)
    for i, name in enumerate(parts):
        info = {k: np.asarray(v[i]) for k, v in result.info.items()}
        c1, c2 = info["contacts"][0].tolist()
        solid = np.asarray(rep.solid[i])
        side_px = 0.05 / res
        line_offset_px = float(info["d_cm"][0]) * float(
            0.5 * np.hypot(info["bbox"][2], info["bbox"][3]))
        row = dict(
            status=int(result.status[i]), valid=bool(result.grasps.valid[i, 0]),
            contacts_rc=[c1, c2], axis_angle=float(info["axis_angle"][0]),
            opening_px=float(info["opening_px"][0]), opening_m=float(info["opening_m"][0]),
            cost=float(info["cost"][0]), sigma_g=float(info["sigma_g"][0]),
            theta_n=float(info["theta_n"][0]), d_cm=float(info["d_cm"][0]),
            stop_level=int(info["stop_level"]), nodes=info["nodes"].tolist(),
            in_friction_cone=bool(info["theta_n"][0] <= cone),
            collision_free=rectangles_free(solid, finger_rectangles(c1, c2, hand)),
            within_stroke=bool(info["opening_px"][0] <= hand["max_opening_px"]),
            line_to_centre_px=line_offset_px,
        )
        if name == "square":
            row["passes_near_centre"] = bool(line_offset_px <= 0.1 * side_px)
        png = draw(np.asarray(rep.final[i]), info, hand, f"{name}: cost {row['cost']:.3f}")
        ok, buf = cv2.imencode(".png", png)
        atomic_write(out / f"fig4_{name}.png", buf.tobytes())
        rows[name] = row
    return rows


def table1(params, *, num_parts: int, repeats: int) -> list[dict]:
    """Per expansion level 1..5: nodes and points examined, mean planning time per image."""
    res = 0.00025
    rng = np.random.default_rng(1)
    families = ["square", "hexagon", "l_bracket", "u_bracket", "peanut", "c_shape"]
    parts = [pp.sample_part(rng, family=families[i % len(families)]) for i in range(num_parts)]
    images = np.stack([pp.rasterize(p, resolution=res, shape=(480, 640),
                                    yaw=float(rng.uniform(0, np.pi))) for p in parts])
    base, gripper, _ = planner_config(res)
    reps = qt.represent(images, config=base)
    one = [jax.tree_util.tree_map(lambda x, i=i: x[i], reps) for i in range(num_parts)]
    rows = []
    for level in range(1, 6):
        # max_cost below any cost: the search runs to this level on every part.
        config = qt.QuadtreeConfig(**{**base.__dict__, "max_levels": level, "max_cost": -1.0})
        jax.block_until_ready(qt.plan_on_representation(params, one[0], config=config,
                                                         gripper=gripper, pixel_size=res))
        times, nodes, points = [], [], []
        for rep in one:
            best = math.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                r = jax.block_until_ready(qt.plan_on_representation(
                    params, rep, config=config, gripper=gripper, pixel_size=res))
                best = min(best, time.perf_counter() - t0)
            times.append(best)
            nodes.append(int(np.sum(r.info["nodes"])))
            points.append(int(np.sum(r.info["points"])))
        rows.append(dict(level=level, nodes_examined=float(np.mean(nodes)),
                         points_examined=float(np.mean(points)),
                         mean_time_s=float(np.mean(times)),
                         paper_time_s=PAPER_TABLE1_S[level - 1]))
    return rows


def physical(params, *, num_parts: int, seed: int = 0) -> dict:
    """Extruded random parts grasped top-down in MuJoCo with the planner's best grasp."""
    import jaxgrasp.sim as sim
    from jaxgrasp.scene.spec import PlacedObject, SceneSpec

    res, shape = 0.0005, (288, 288)
    gripper = pr2_gripper()
    config, planner_gripper, _ = planner_config(res)
    rng = np.random.default_rng(seed)
    parts, yaws, thick = [], [], []
    for _ in range(num_parts):
        parts.append(pp.sample_part(rng))
        yaws.append(float(rng.uniform(0, 2 * np.pi)))
        thick.append(float(rng.uniform(0.03, 0.045)))
    images = np.stack([pp.rasterize(p, resolution=res, shape=shape, yaw=y)
                       for p, y in zip(parts, yaws)])
    t0 = time.perf_counter()
    result = jax.block_until_ready(qt.plan(params, images, config=config,
                                           gripper=planner_gripper, pixel_size=res))
    plan_s = time.perf_counter() - t0
    origin = pp.image_origin(shape, res)
    per_family: dict[str, list[int]] = {}
    failures: dict[str, int] = {}
    successes = 0  # strict rule (Outcomes.success_strict)
    successes_paper = 0  # the papers' rule (Outcomes.success_paper)
    planned = 0
    for i, part in progress(enumerate(parts), total=len(parts), desc="physical", unit="part"):
        sub = jax.tree_util.tree_map(lambda x, i=i: x[i], result)
        t = thick[i]
        grasps = qt.lift_to_3d(sub, pixel_size=res, origin=origin, thickness=t,
                               grasp_height=min(max(t / 2, gripper.pad_height / 2 + 0.003),
                                                t - 0.005))
        quat = (math.cos(yaws[i] / 2), 0.0, 0.0, math.sin(yaws[i] / 2))
        scene = SceneSpec(objects=(PlacedObject(pp.extrude(part, thickness=t),
                                                (0.0, 0.0, t / 2), quat),))
        valid = bool(grasps.valid[0])
        planned += valid
        if valid:
            outcome = sim.evaluate(scene, grasps, gripper=gripper, backend="mujoco")
            ok = bool(outcome.success_strict[0])
            ok_paper = bool(outcome.success_paper[0])
            kind = sim_failure_name(int(outcome.failure[0]))
        else:
            ok, ok_paper, kind = False, False, "no_grasp_planned"
        successes += ok
        successes_paper += ok_paper
        failures[kind] = failures.get(kind, 0) + 1
        per_family.setdefault(part.family, [0, 0])
        per_family[part.family][0] += ok
        per_family[part.family][1] += 1
    return dict(num_parts=num_parts, planned=planned, successes=successes,
                success_rate=successes / num_parts, successes_paper=successes_paper,
                success_rate_paper=successes_paper / num_parts,
                success_rate_of_planned=successes / max(planned, 1),
                outcomes=failures, per_family={k: dict(success=v[0], parts=v[1])
                                               for k, v in sorted(per_family.items())},
                batched_plan_time_s=plan_s, resolution_m=res, image_shape=list(shape))


def sim_failure_name(code: int) -> str:
    from jaxgrasp.types import Failure

    return "success" if code == 0 else Failure(code).name.lower()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/seed000", help="output folder")
    parser.add_argument("--parts", type=int, default=100, help="parts in the physical check")
    parser.add_argument("--table-parts", type=int, default=12, help="parts timed in Table 1")
    parser.add_argument("--quick", action="store_true", help="fewer parts and repeats")
    args = parser.parse_args(argv)
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    out = Path(args.out)
    params, cfg_yaml = None, qt.load_config()
    params = cfg_yaml[1]
    repeats = 2 if args.quick else 5
    table_parts = min(args.table_parts, 6) if args.quick else args.table_parts
    parts = min(args.parts, 30) if args.quick else args.parts

    fig = fig4(out, params)
    print("Fig. 4: chosen grasps (contacts as (row, col) pixels)")
    print(f"{'part':8} {'cost':>6} {'sigma_g':>8} {'theta_n':>8} {'d_cm':>6} {'open mm':>8} "
          f"{'cone':>5} {'free':>5} {'level':>5}")
    for name, r in fig.items():
        print(f"{name:8} {r['cost']:6.3f} {r['sigma_g']:8.3f} {r['theta_n']:8.3f} "
              f"{r['d_cm']:6.3f} {1e3 * r['opening_m']:8.1f} {str(r['in_friction_cone']):>5} "
              f"{str(r['collision_free']):>5} {r['stop_level']:5d}"
              + (f"  near centre: {r['passes_near_centre']}" if "passes_near_centre" in r
                 else ""))

    tab = table1(params, num_parts=table_parts, repeats=repeats)
    print(f"\nTable 1 ({jax.default_backend()}, 640x480, mean over {table_parts} parts, "
          "planning only)")
    print(f"{'level':>5} {'nodes':>8} {'points':>8} {'time ms':>9} {'paper s':>8}")
    for r in tab:
        print(f"{r['level']:5d} {r['nodes_examined']:8.1f} {r['points_examined']:8.1f} "
              f"{1e3 * r['mean_time_s']:9.2f} {r['paper_time_s']:8.3f}")

    phys = physical(params, num_parts=parts)
    print(f"\nPhysical check (MuJoCo C, {parts} random extruded parts): "
          f"{phys['successes']}/{parts} lifted = {100 * phys['success_rate']:.1f} % "
          f"(strict rule; papers' rule {phys['successes_paper']}/{parts}) "
          f"({phys['planned']} planned; {100 * phys['success_rate_of_planned']:.1f} % of "
          "planned)")
    print("  outcomes (strict rule):", phys["outcomes"])
    for fam, v in phys["per_family"].items():
        print(f"  {fam:18} {v['success']:3d}/{v['parts']:3d} (strict rule)")

    results = dict(format_version=FORMAT_VERSION, backend=jax.default_backend(),
                   device=str(jax.devices()[0]), fig4=fig, table1=tab, physical=phys)
    atomic_write(out / "results.json", json.dumps(results, indent=2).encode())
    print(f"\nwrote {out / 'results.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
