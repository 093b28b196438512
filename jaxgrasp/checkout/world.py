"""The checkout station in MuJoCo C: table, labelled items, the PR2 gripper with a wrist, a
scan camera and a bag. Its state persists across the whole pipeline loop (impure, host side).

Built on the library's pieces: the scene's MjSpec (``jaxgrasp.scene.build.build_spec``), the
PR2 parallel jaw of ``jaxgrasp.sim.grippers_mjcf.add_gripper`` (mocap + three hand slides +
force-limited fingers) and the grasp protocol's numbers (``jaxgrasp.sim.SimConfig``: the
pre-grasp offset, the compliant approach that stops above ``approach_force_limit``, the close
and lift phases). Added here, in this model only: two wrist hinges on the hand (roll about
the approach axis, then pitch), each a force-limited position servo, so that the wrist
rotations of the paper's Fig. 13(d)-(g) are dynamic (a badly held item can slip out); a
textured label geom per item (visual only: no contact, negligible mass); an open bag box
beside the table. The gripper geoms (group 3) are drawn in the scan images, so fingers do
hide labels. The scan camera is a free camera (``mujoco.MjvCamera``) that looks at the scan
point from a direction perpendicular to the wrist-roll axis, so every roll shows another
side of the item, as the PR2's head camera saw the rolling wrist.
"""

from __future__ import annotations

import dataclasses
import math
import os

import mujoco
import numpy as np

from jaxgrasp.checkout.barcodes import label_image
from jaxgrasp.checkout.config import CheckoutConfig
from jaxgrasp.checkout.items import Item
from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.grippers import GripperSpec, pr2_gripper
from jaxgrasp.scene.build import build_spec, camera_from_spec
from jaxgrasp.scene.spec import SceneSpec
from jaxgrasp.sim.config import SimConfig
from jaxgrasp.sim.grippers_mjcf import GRIPPER_GEOM_GROUP, add_gripper, finger_controls

__all__ = ["GraspOutcome", "World"]

_PARK = np.array([0.0, 0.0, 2.0])
_HINGE = mujoco.mjtJoint.mjJNT_HINGE


@dataclasses.dataclass(frozen=True)
class GraspOutcome:
    """What one executed grasp did.

    Attributes:
      lifted: indices of the items that rose with the hand.
      stopped_early: the compliant approach stopped on contact.
    """

    lifted: tuple[int, ...]
    stopped_early: bool


class World:
    """A checkout station holding ``items`` (posed by ``scene``) and its simulation state.

    Args:
      scene: the items' initial poses (``scene.objects[i].spec is items[i].spec``) and the
        depth camera.
      items: the items, in scene order.
      config: the checkout settings.
      gripper: the gripper (PR2 parallel jaw).
      sim_config: the grasp protocol's numbers.
      render: build the renderers (False: physics only, for tests of the state logic).
    """

    def __init__(self, scene: SceneSpec, items: tuple[Item, ...], *, config: CheckoutConfig,
                 gripper: GripperSpec | None = None, sim_config: SimConfig | None = None,
                 render: bool = True):
        if len(scene.objects) != len(items):
            raise ValueError(f"items: {len(items)} items for {len(scene.objects)} objects")
        for i, (placed, item) in enumerate(zip(scene.objects, items)):
            if placed.spec != item.spec:
                raise ValueError(f"items[{i}] ({item.name}) is not scene object {i}")
        self.scene, self.items, self.config = scene, tuple(items), config
        self.gripper = gripper if gripper is not None else pr2_gripper()
        self.sim = sim_config if sim_config is not None else SimConfig()
        self.model = self._build()
        self.data = mujoco.MjData(self.model)
        self._index()
        self.sim_seconds = 0.0
        self.park()
        self.step_for(0.3)  # settle the items
        self._depth_renderer = self._scan_renderer = None
        if render:
            os.environ.setdefault("MUJOCO_GL", "egl")
            self._depth_renderer = mujoco.Renderer(self.model, height=config.depth_height,
                                                   width=config.depth_width)
            self._depth_renderer.enable_depth_rendering()
            self._scan_renderer = mujoco.Renderer(self.model, height=config.scan_height,
                                                  width=config.scan_width)
            # Shadow maps (two lights, 4096^2 each) were about 90 of the 95 ms of CPU time
            # of a scan view under llvmpipe; they do not change a depth value.
            shadow = mujoco.mjtRndFlag.mjRND_SHADOW
            self._depth_renderer.scene.flags[shadow] = 0
            self._scan_renderer.scene.flags[shadow] = int(config.scan_shadows)

    # ------------------------------------------------------------------ model
    def _build(self) -> mujoco.MjModel:
        cfg, sim = self.config, self.sim
        spec = build_spec(self.scene, timestep=sim.timestep)
        spec.option.iterations = sim.solver_iterations
        spec.option.ls_iterations = sim.ls_iterations
        spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
        spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        spec.option.noslip_iterations = 2  # no creep of a held item during long holds
        spec.visual.global_.offwidth = max(cfg.scan_width, cfg.depth_width, 640)
        spec.visual.global_.offheight = max(cfg.scan_height, cfg.depth_height, 480)
        spec.visual.global_.fovy = cfg.scan_fovy  # the free (scan) camera's field of view
        spec.visual.quality.offsamples = cfg.scan_samples
        for i, item in enumerate(self.items):
            image, (w, h) = label_image(item.code, module_mm=item.label.module_mm,
                                        bar_height_mm=item.label.bar_height_mm)
            tex = spec.add_texture(name=f"label{i}_texture", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                   width=image.shape[1], height=image.shape[0], nchannel=3)
            tex.data = image.tobytes()
            spec.add_material(name=f"label{i}_material", textures=["", f"label{i}_texture"],
                              specular=0.1, shininess=0.1)
            spec.body(f"object{i}").add_geom(
                name=f"label{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[w / 2, h / 2, 0.0002],
                pos=list(item.label.pos), quat=list(item.label.quat),
                material=f"label{i}_material", contype=0, conaffinity=0, mass=1e-6, group=1)
        self._add_bag(spec)
        # An invisible floor (geom group 4: drawn in neither render) below the table and the
        # bag. Without it an item knocked off the table fell for ever; at z of about -700 m
        # MuJoCo's step went unstable and reset the whole state to the scene's start (items
        # already bagged back on the table: dev seed 7, very cluttered scene 1).
        from jaxgrasp.scene.build import TABLE_THICKNESS

        bag_floor = self.config.bag_center[2] - self.config.bag_half_size[2]
        floor = min(self.scene.table_height - TABLE_THICKNESS, bag_floor) - 0.1
        spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                size=[3.0, 3.0, 0.1], pos=[0.0, 0.0, floor], group=4)
        add_gripper(spec, gripper=self.gripper, config=sim)
        hand = spec.body("gripper_hand")
        for name, axis in (("wrist_roll", [0, 0, 1]), ("wrist_pitch", [0, 1, 0])):
            hand.add_joint(name=name, type=_HINGE, axis=axis, armature=0.01)
            kp = 40.0
            spec.add_actuator(
                name=f"{name}_servo", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                gainprm=[kp] + [0.0] * 9, biasprm=[0.0, -kp, -4.0] + [0.0] * 7,
                ctrllimited=True, ctrlrange=[-4 * math.pi, 4 * math.pi], forcelimited=True,
                forcerange=[-15.0, 15.0])
        if cfg.rolling_friction > 0:  # the items' and the table top's rolling resistance
            for geom in spec.geoms:
                if geom.name == "table" or (geom.name.startswith("object")
                                            and "_geom" in geom.name):
                    geom.condim = 6
                    geom.friction = [geom.friction[0], geom.friction[1], cfg.rolling_friction]
                elif geom.name.startswith("gripper_"):
                    # The hand's contacts keep the grasp protocol's parameters (condim 4,
                    # the gripper's friction): the higher priority geom sets a contact's.
                    geom.priority = 1
        for geom in spec.geoms:
            geom.solref = [sim.contact_timeconst, 1.0]
            geom.solimp = [sim.contact_dmin, max(sim.contact_dmin, 0.99), 0.001, 0.5, 2.0]
        return spec.compile()

    def _add_bag(self, spec: mujoco.MjSpec) -> None:
        """An open paper bag (floor and four walls) beside the table, out of the depth view."""
        spec.add_material(name="bag_material", rgba=[0.7, 0.55, 0.35, 1.0])
        cx, cy, cz = self.config.bag_center
        hx, hy, hz = self.config.bag_half_size
        t = 0.005
        walls = [((hx + t, hy + t, t), (cx, cy, cz - hz - t)),
                 ((t, hy + t, hz), (cx - hx - t, cy, cz)), ((t, hy + t, hz), (cx + hx + t, cy, cz)),
                 ((hx + t, t, hz), (cx, cy - hy - t, cz)), ((hx + t, t, hz), (cx, cy + hy + t, cz))]
        for k, (size, pos) in enumerate(walls):
            spec.worldbody.add_geom(name=f"bag{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=list(size), pos=list(pos), material="bag_material")

    def _index(self) -> None:
        m = self.model
        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        aid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)  # noqa: E731
        n = len(self.items)
        self.obj_qadr = np.array([m.jnt_qposadr[jid(f"object{i}_joint")] for i in range(n)])
        self.obj_dofadr = np.array([m.jnt_dofadr[jid(f"object{i}_joint")] for i in range(n)])
        self.obj_body = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"object{i}")
                                  for i in range(n)])
        arm = ("gripper_x", "gripper_y", "gripper_z")
        wrist = ("wrist_roll", "wrist_pitch")
        fingers = ("gripper_finger1_joint", "gripper_finger2_joint")
        self.arm_qadr = np.array([m.jnt_qposadr[jid(j)] for j in arm])
        self.arm_dofadr = np.array([m.jnt_dofadr[jid(j)] for j in arm])
        self.wrist_qadr = np.array([m.jnt_qposadr[jid(j)] for j in wrist])
        self.wrist_dofadr = np.array([m.jnt_dofadr[jid(j)] for j in wrist])
        self.finger_qadr = np.array([m.jnt_qposadr[jid(j)] for j in fingers])
        self.finger_dofadr = np.array([m.jnt_dofadr[jid(j)] for j in fingers])
        self.arm_act = np.array([aid(f"{j}_servo") for j in arm])
        self.wrist_act = np.array([aid(f"{j}_servo") for j in wrist])
        self.finger_act = np.array([aid(f"gripper_finger{k}_servo") for k in (1, 2)])
        self.hand_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "gripper_hand")
        self.gripper_geoms = np.where(m.geom_group == GRIPPER_GEOM_GROUP)[0]
        self.item_geoms = [np.where((m.geom_bodyid == b) & (m.geom_contype > 0))[0]
                           for b in self.obj_body]
        self.label_geoms = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"label{i}")
                                     for i in range(n)])
        self.rotation = np.eye(3)

    def close(self) -> None:
        """Frees the renderers' GL contexts."""
        for r in (self._depth_renderer, self._scan_renderer):
            if r is not None:
                r.close()
        self._depth_renderer = self._scan_renderer = None

    # ------------------------------------------------------------------ state
    def item_positions(self) -> np.ndarray:
        """``[n, 3]`` body positions of the items."""
        return np.array([self.data.qpos[a:a + 3] for a in self.obj_qadr])

    def item_quats(self) -> np.ndarray:
        """``[n, 4]`` body orientations of the items (w, x, y, z)."""
        return np.array([self.data.qpos[a + 3:a + 7] for a in self.obj_qadr])

    def hand_origin(self) -> np.ndarray:
        """The grasp-frame origin of the hand (between the fingertips), world frame."""
        return self.data.xpos[self.hand_body].copy()

    def hand_rotation(self) -> np.ndarray:
        """``[3, 3]`` the hand's orientation now (columns: closing axis x, y, approach z)."""
        return self.data.xmat[self.hand_body].reshape(3, 3).copy()

    def wrist_pitch(self) -> float:
        """The wrist's pitch joint angle now (rad)."""
        return float(self.data.qpos[self.wrist_qadr[1]])

    def in_bag(self) -> np.ndarray:
        """``[n]`` bool: item centre inside the bag's box."""
        c, h = np.asarray(self.config.bag_center), np.asarray(self.config.bag_half_size)
        p = self.item_positions()
        return np.all(np.abs(p - c) <= h + 0.01, axis=1)

    def on_table(self) -> np.ndarray:
        """``[n]`` bool: item resting within the table top (the workspace the camera sees)."""
        p = self.item_positions()
        hx, hy = self.scene.table_half_size
        top = self.scene.table_height
        return (np.abs(p[:, 0]) < hx) & (np.abs(p[:, 1]) < hy) & (p[:, 2] > top - 0.005) & (
            p[:, 2] < top + 0.15)

    def carried(self) -> np.ndarray:
        """``[n]`` bool: item off the table and within 0.25 m of the hand origin (in the
        hand, or resting on what the hand holds): what the scan camera may see with it."""
        p = self.item_positions()
        near = np.linalg.norm(p - self.hand_origin(), axis=1) < 0.25
        return near & (p[:, 2] > self.scene.table_height + 0.1) & ~self.in_bag()

    def held(self) -> np.ndarray:
        """``[n]`` bool: item touching a finger and near the hand (in the grasp)."""
        d = self.data
        touching = np.zeros(len(self.items), bool)
        gripper = set(self.gripper_geoms.tolist())
        owner = {int(g): i for i, gs in enumerate(self.item_geoms) for g in gs}
        for c in d.contact[:d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in gripper and g2 in owner:
                touching[owner[g2]] = True
            elif g2 in gripper and g1 in owner:
                touching[owner[g1]] = True
        near = np.linalg.norm(self.item_positions() - self.hand_origin(), axis=1) < 0.2
        return touching & near

    def stable(self) -> bool:
        """No NaN in the state."""
        return bool(np.all(np.isfinite(self.data.qpos)))

    def resets(self) -> int:
        """How many times MuJoCo found the step unstable (bad acceleration) and reset the
        state to the model's start: every item back where the scene began."""
        return int(self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)

    # ------------------------------------------------------------------ motion
    def step_for(self, seconds: float) -> None:
        """Steps the simulation ``seconds`` at the current controls."""
        steps = max(1, int(round(seconds / self.model.opt.timestep)))
        mujoco.mj_step(self.model, self.data, nstep=steps)
        self.sim_seconds += steps * self.model.opt.timestep

    def _ramp(self, act: np.ndarray, target: np.ndarray, seconds: float) -> None:
        """Moves the servo targets of ``act`` to ``target`` along a cosine ramp."""
        start = self.data.ctrl[act].copy()
        steps = max(1, int(round(seconds / self.model.opt.timestep)))
        for s in range(steps):
            u = 0.5 * (1.0 - math.cos(math.pi * (s + 1) / steps))
            self.data.ctrl[act] = start + u * (target - start)
            mujoco.mj_step(self.model, self.data)
        self.sim_seconds += steps * self.model.opt.timestep

    def park(self) -> None:
        """Teleports the open, empty hand far above the table (out of every view)."""
        d = self.data
        d.mocap_pos[0] = _PARK
        d.mocap_quat[0] = (1.0, 0.0, 0.0, 0.0)
        self.rotation = np.eye(3)
        d.qpos[self.arm_qadr] = 0.0
        d.qpos[self.wrist_qadr] = 0.0
        d.qpos[self.finger_qadr] = self.gripper.max_width / 2
        for adr in (self.arm_dofadr, self.wrist_dofadr, self.finger_dofadr):
            d.qvel[adr] = 0.0
        d.ctrl[self.arm_act] = 0.0
        d.ctrl[self.wrist_act] = 0.0
        d.ctrl[self.finger_act] = self.gripper.max_width / 2
        mujoco.mj_forward(self.model, d)

    def _slides_for(self, point: np.ndarray) -> np.ndarray:
        """Hand slide targets that put the hand origin at world ``point``."""
        return self.rotation.T @ (np.asarray(point, float) - self.data.mocap_pos[0])

    def grasp(self, position, quaternion, width: float) -> GraspOutcome:
        """Executes a grasp (world frame) as the simulator's protocol does; the hand ends
        ``lift_height`` above the grasp pose, holding whatever it lifted.

        The protocol (``jaxgrasp.sim``): the open hand starts ``pregrasp_offset`` behind
        the grasp along -z, approaches compliantly (stops once the contact force on the
        hand exceeds ``approach_force_limit``), closes at the force limit, lifts
        ``lift_height`` along world +z and holds.
        """
        sim, d = self.sim, self.data
        rot = quat_to_matrix(np.asarray(quaternion, float))
        before = self.item_positions()
        self.park()
        d.mocap_pos[0] = np.asarray(position, float)
        d.mocap_quat[0] = np.asarray(quaternion, float) / np.linalg.norm(quaternion)
        self.rotation = rot
        qpos_open, ctrl_open, ctrl_closed, approach_z = finger_controls(
            np.array([width]), None, gripper=self.gripper, config=sim)
        d.qpos[self.arm_qadr] = (0.0, 0.0, approach_z[0] - sim.pregrasp_offset)
        d.qpos[self.finger_qadr] = qpos_open[0]
        d.ctrl[self.arm_act] = d.qpos[self.arm_qadr]
        d.ctrl[self.finger_act] = ctrl_open[0]
        mujoco.mj_forward(self.model, d)
        stopped = False
        z0 = approach_z[0] - sim.pregrasp_offset
        for s in range(sim.approach_steps):
            if not stopped:
                d.ctrl[self.arm_act[2]] = z0 + sim.pregrasp_offset * (s + 1) / sim.approach_steps
            mujoco.mj_step(self.model, d)
            self.sim_seconds += self.model.opt.timestep
            force = np.linalg.norm(d.qfrc_constraint[self.arm_dofadr])
            if not stopped and force > sim.approach_force_limit:
                stopped = True
                d.ctrl[self.arm_act[2]] = d.qpos[self.arm_qadr[2]]
        d.ctrl[self.finger_act] = ctrl_closed[0]
        self.step_for(sim.close_steps * sim.timestep)
        lift = d.ctrl[self.arm_act] + rot[2, :] * sim.lift_height
        self._ramp(self.arm_act, lift, sim.lift_steps * sim.timestep)
        self.step_for(sim.hold_steps * sim.timestep)
        rise = self.item_positions()[:, 2] - before[:, 2]
        lifted = np.where((rise > sim.min_lift_fraction * sim.lift_height) & self.held())[0]
        return GraspOutcome(tuple(int(i) for i in lifted), stopped)

    def release(self) -> None:
        """Opens the hand where it is, waits, and parks it."""
        self.data.ctrl[self.finger_act] = self.gripper.max_width / 2
        self.step_for(0.3)
        up = self.data.ctrl[self.arm_act] + self.rotation.T @ np.array([0.0, 0.0, 0.1])
        self._ramp(self.arm_act, up, 0.2)
        self.park()
        self.step_for(0.5)

    def scan_direction(self) -> np.ndarray:
        """Unit vector from the scan point to the camera: horizontal-ish, perpendicular to
        the wrist-roll axis (the grasp's approach axis)."""
        axis = self.rotation[:, 2]
        for h in (np.array([0.0, -1.0, 0.3]), np.array([1.0, 0.0, 0.3])):
            n = h - axis * (h @ axis)
            if np.linalg.norm(n) > 0.3:
                return n / np.linalg.norm(n)
        raise AssertionError("unreachable: two independent directions")

    def present(self) -> None:
        """Carries the hand to the scan point (wrist at its zero pose)."""
        target = self._slides_for(self.config.scan_point)
        self._ramp(self.arm_act, target, self.config.move_time)
        self.step_for(self.config.settle_time)

    def expose_roll(self) -> float:
        """Roll (rad) that turns the hand's +x axis towards the camera, so that pitching
        about the hand's y axis turns the item's far end (+z) to the camera."""
        n = self.rotation.T @ self.scan_direction()
        return math.atan2(n[1], n[0])

    def wrist_move(self, roll: float, pitch: float) -> tuple[np.ndarray, float]:
        """The servo targets and the duration of a wrist turn to ``roll``, ``pitch`` (rad):
        the roll by the shorter way round (the same hand pose), the time ``turn_time`` per
        ``wrist_step`` of the larger joint change (at least one ``turn_time``), so that
        every turn has the angular speed of one 30-degree step.

        Why: a single ``turn_time`` for any change swung the wrist from the last roll (330
        degrees) to the exposing maneuver's roll and a 90-degree pitch in 0.2 s; on seed 11
        (dev), 9 of 30 single-item trials dropped the item at that turn."""
        now = self.data.ctrl[self.wrist_act].copy()
        target_roll = now[0] + math.remainder(roll - now[0], 2.0 * math.pi)
        target = np.array([target_roll, pitch])
        steps = float(np.max(np.abs(target - now))) / math.radians(self.config.wrist_step)
        return target, self.config.turn_time * max(1.0, steps)

    def turn_wrist(self, roll: float, pitch: float) -> None:
        """Turns the wrist to ``roll``, ``pitch`` (rad) at the speed of :meth:`wrist_move`
        and holds still."""
        target, seconds = self.wrist_move(roll, pitch)
        self._ramp(self.wrist_act, target, seconds)
        self.step_for(self.config.settle_time)

    def place_back(self, pitch: float, xy) -> None:
        """Puts the held item back on the table at ``xy`` with the wrist pitched by
        ``pitch`` (rad), so that it lands in another orientation, then parks the hand."""
        cfg = self.config
        above = np.array([xy[0], xy[1], self.scene.table_height + 0.2])
        self._ramp(self.arm_act, self._slides_for(above), cfg.move_time)
        self._ramp(self.wrist_act, *self.wrist_move(self.data.ctrl[self.wrist_act[0]], pitch))
        self.step_for(0.1)
        low = self._lowest_point()
        drop = low - (self.scene.table_height + 0.01)
        target = self._slides_for(above - [0.0, 0.0, max(drop, 0.0)])
        self._ramp(self.arm_act, target, 0.5)
        self.release()

    def free_spot(self, xy, exclude, *, reach: float = 0.1, step: float = 0.02,
                  clearance: float = 0.06) -> np.ndarray:
        """Where to put items back: ``xy`` itself when every other item on the table
        (``exclude``: the held ones) stays ``clearance`` (m) away from it, else the point of
        a ``step`` grid within ``reach`` of the table centre whose distance to the nearest
        other item's footprint (the xy box of its geoms' bounding boxes) is largest (ties:
        the one nearest ``xy``). Ours: the robot would read the free table from its depth
        frame; the simulator's item boxes stand in for it. Why: in clutter the put-back
        dropped the item where it was grasped, onto its neighbours (a pile again)."""
        xy = np.asarray(xy, float)
        others = [i for i in np.flatnonzero(self.on_table()) if int(i) not in set(exclude)]
        if not others:
            return xy
        boxes = []
        for i in others:
            c = self._corners(self.item_geoms[int(i)])[:, :2]
            boxes.append((c.min(axis=0), c.max(axis=0)))

        def gap(points):
            d = np.full(len(points), np.inf)
            for lo, hi in boxes:
                out = np.maximum(np.maximum(lo - points, points - hi), 0.0)
                d = np.minimum(d, np.linalg.norm(out, axis=1))
            return d

        if gap(xy[None])[0] >= clearance:
            return xy
        ticks = np.arange(-reach, reach + 1e-9, step)
        grid = np.stack(np.meshgrid(ticks, ticks, indexing="ij"), -1).reshape(-1, 2)
        g = gap(grid)
        best = np.flatnonzero(g >= g.max() - 1e-9)
        return grid[best[np.argmin(np.linalg.norm(grid[best] - xy, axis=1))]]

    def _lowest_point(self) -> float:
        """Lowest z of the held items and the gripper (boxes of their geoms' AABBs)."""
        m, d = self.model, self.data
        geoms = list(self.gripper_geoms) + [g for i in np.where(self.held())[0]
                                            for g in self.item_geoms[i]]
        low = np.inf
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        for g in geoms:
            centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
            pts = (centre + signs * half) @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
            low = min(low, float(pts[:, 2].min()))
        return low

    def drop_in_bag(self) -> None:
        """Carries the hand above the bag, lowers the item into it, opens and parks.

        The wrist first pitches back to zero (keeping its roll: the item hangs below the
        hand) at the speed of :meth:`wrist_move`, the hand moves 0.1 m above the bag's rim
        in ``2 move_time``, then lowers until the lowest point of the item or the fingers is
        ``0.03`` m above the bag's floor (never below the rim's height minus the bag's
        depth), and opens there. Before: opened 0.1 m above the rim, long items tipped on
        the rim and fell beside the bag."""
        cfg = self.config
        centre, half = np.asarray(cfg.bag_center), np.asarray(cfg.bag_half_size)
        above = centre + [0.0, 0.0, half[2] + 0.1]
        self._ramp(self.wrist_act, *self.wrist_move(self.data.ctrl[self.wrist_act[0]], 0.0))
        self._ramp(self.arm_act, self._slides_for(above), 2.0 * cfg.move_time)
        self.step_for(cfg.settle_time)
        floor = centre[2] - half[2]
        drop = float(np.clip(self._lowest_point() - (floor + 0.03), 0.0, 2.0 * half[2]))
        self._ramp(self.arm_act, self._slides_for(above - [0.0, 0.0, drop]), cfg.move_time)
        self.step_for(cfg.settle_time)
        self.data.ctrl[self.finger_act] = self.gripper.max_width / 2
        self.step_for(0.6)
        up = self.data.ctrl[self.arm_act] + self.rotation.T @ np.array([0.0, 0.0, drop])
        self._ramp(self.arm_act, up, cfg.move_time)
        self.park()
        self.step_for(0.2)

    # ------------------------------------------------------------------ sensing
    def depth_camera(self):
        """The depth camera (``jaxgrasp.types.Camera``, world pose) at the depth image size."""
        cam = dataclasses.replace(self.scene.camera, width=self.config.depth_width,
                                  height=self.config.depth_height)
        return camera_from_spec(cam)

    def render_depth(self) -> np.ndarray:
        """``[H, W]`` float32 depth (m) from the depth camera; 0 = no reading."""
        if self._depth_renderer is None:
            raise RuntimeError("World was built with render=False")
        r = self._depth_renderer
        r.update_scene(self.data, camera="depth_camera")
        depth = r.render().astype(np.float32)
        far = self.model.vis.map.zfar * self.model.stat.extent
        depth[depth >= 0.999 * far] = 0.0
        return depth

    def render_scan(self) -> np.ndarray:
        """``[H, W, 3]`` uint8 RGB from the scan camera, gripper drawn."""
        if self._scan_renderer is None:
            raise RuntimeError("World was built with render=False")
        cam, option = self.scan_camera()
        self._scan_renderer.update_scene(self.data, camera=cam, scene_option=option)
        return self._scan_renderer.render().copy()

    def render_scan_region(self, indices) -> tuple[np.ndarray, tuple[int, int, int, int]]:
        """The scan image of items ``indices`` only: ``([y1 - y0, x1 - x0, 3]`` uint8 RGB,
        ``(x0, y0, x1, y1))``, where the box is :meth:`scan_roi`'s for this view and the
        pixels are those of :meth:`render_scan` inside it (gripper drawn).

        With ``config.scan_region`` the renderer draws only that box: the scan camera's
        frustum is narrowed to the box (an off-centre sub-frustum of the same projection)
        and the viewport shrunk to its size, so the software rasteriser fills only the
        pixels the decoders search. Without it (or when the box is the whole image) the
        full frame is rendered and cropped."""
        if self._scan_renderer is None:
            raise RuntimeError("World was built with render=False")
        r = self._scan_renderer
        cam, option = self.scan_camera()
        r.update_scene(self.data, camera=cam, scene_option=option)
        box = self._project_box(indices)
        w, h = self.config.scan_width, self.config.scan_height
        if not self.config.scan_region or box == (0, 0, w, h):
            x0, y0, x1, y1 = box
            return r.render()[y0:y1, x0:x1].copy(), box
        return self._draw(r, box), box

    def _draw(self, renderer: mujoco.Renderer, box) -> np.ndarray:
        """Renders the updated scene of ``renderer`` (a full ``scan_width x scan_height``
        view) restricted to the pixel box ``(x0, y0, x1, y1)``: both eyes' frusta cut to
        the box, a viewport of the box's size. The pixels equal the full render's inside
        the box up to rasterisation rounding (tested)."""
        x0, y0, x1, y1 = box
        w, h = self.config.scan_width, self.config.scan_height
        scene = renderer.scene
        for cam in scene.camera:
            top, bottom = float(cam.frustum_top), float(cam.frustum_bottom)
            half = float(cam.frustum_width) or 0.5 * (w / h) * (top - bottom)
            left = float(cam.frustum_center) - half
            l_new = left + 2.0 * half * x0 / w
            r_new = left + 2.0 * half * x1 / w
            cam.frustum_center = 0.5 * (l_new + r_new)
            cam.frustum_width = 0.5 * (r_new - l_new)
            cam.frustum_top = top - (top - bottom) * y0 / h
            cam.frustum_bottom = top - (top - bottom) * y1 / h
        # mujoco.Renderer.render draws its whole viewport; a box needs its own rect (the
        # renderer's GL and MuJoCo contexts are reused: one per World, made current here).
        ctx = renderer._mjr_context  # noqa: SLF001 (no public accessor in mujoco 3.x)
        gl = renderer._gl_context  # noqa: SLF001
        if ctx is None:
            raise RuntimeError("the scan renderer is closed")
        if gl is not None:
            gl.make_current()
        rect = mujoco.MjrRect(0, 0, x1 - x0, y1 - y0)
        out = np.empty((y1 - y0, x1 - x0, 3), np.uint8)
        mujoco.mjr_render(rect, scene, ctx)
        mujoco.mjr_readPixels(out, None, rect, ctx)
        return np.ascontiguousarray(np.flipud(out)) if gl is not None else out

    def scan_camera(self) -> tuple[mujoco.MjvCamera, mujoco.MjvOption]:
        """The scan camera now (a free camera on the scan point, looking along
        -:meth:`scan_direction`) and the render options that draw the gripper."""
        n = self.scan_direction()
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.config.scan_point
        cam.distance = self.config.scan_distance
        cam.azimuth = math.degrees(math.atan2(-n[1], -n[0]))
        cam.elevation = math.degrees(math.asin(float(np.clip(-n[2], -1, 1))))
        option = mujoco.MjvOption()
        option.geomgroup[GRIPPER_GEOM_GROUP] = 1
        return cam, option

    def _corners(self, geoms) -> np.ndarray:
        """``[8 len(geoms), 3]`` world corners of the geoms' bounding boxes."""
        m, d = self.model, self.data
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = [(m.geom_aabb[g, :3] + signs * m.geom_aabb[g, 3:]) @ d.geom_xmat[g].reshape(3, 3).T
               + d.geom_xpos[g] for g in geoms]
        return np.concatenate(pts) if pts else np.zeros((0, 3))

    def scan_roi(self, indices, *, pad: int = 24) -> tuple[int, int, int, int]:
        """The pixel box ``(x0, y0, x1, y1)`` of the last scan image (:meth:`render_scan`)
        that holds items ``indices``: their geoms' bounding boxes projected through the scan
        camera, grown by ``pad`` pixels, clipped to the image; the whole image when a corner
        lies behind the camera or ``indices`` is empty. The robot knows what it holds and
        where its hand is (here the simulator's item pose stands in for that knowledge), so
        the decoders need not search the rest of the frame."""
        if self._scan_renderer is None:
            return (0, 0, self.config.scan_width, self.config.scan_height)
        return self._project_box(indices, pad=pad)

    def _project_box(self, indices, *, pad: int = 24) -> tuple[int, int, int, int]:
        """:meth:`scan_roi` of the scan renderer's scene as last updated (full frustum)."""
        w, h = self.config.scan_width, self.config.scan_height
        full = (0, 0, w, h)
        geoms = [g for i in indices for g in self.item_geoms[int(i)]]
        if self._scan_renderer is None or not geoms:
            return full
        eyes = self._scan_renderer.scene.camera
        cam = eyes[0]
        fwd, up = np.asarray(cam.forward, float), np.asarray(cam.up, float)
        right = np.cross(fwd, up)
        # A mono render looks from between the two stereo eyes (they sit ipd apart).
        head = 0.5 * (np.asarray(eyes[0].pos, float) + np.asarray(eyes[1].pos, float))
        rel = self._corners(geoms) - head
        z = rel @ fwd
        if not np.all(z > cam.frustum_near):
            return full
        x = (rel @ right) / z * cam.frustum_near
        y = (rel @ up) / z * cam.frustum_near
        # frustum_width 0: the renderer fits the width to the viewport's aspect (mjr_render).
        half = cam.frustum_width or 0.5 * (w / h) * (cam.frustum_top - cam.frustum_bottom)
        u = (x - (cam.frustum_center - half)) / (2.0 * half) * w
        v = (cam.frustum_top - y) / (cam.frustum_top - cam.frustum_bottom) * h
        x0, x1 = int(np.floor(u.min())) - pad, int(np.ceil(u.max())) + pad
        y0, y1 = int(np.floor(v.min())) - pad, int(np.ceil(v.max())) + pad
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        return (x0, y0, x1, y1) if x1 - x0 >= 32 and y1 - y0 >= 32 else full

    def label_hidden_by_gripper(self, index: int) -> bool:
        """Whether item ``index``'s label lies under a finger pad or faces the palm: its
        normal within 45 degrees of the closing axis (a pad face) with its centre within a
        pad's reach, or within 45 degrees of -z of the hand (towards the palm)."""
        d = self.data
        g = self.label_geoms[index]
        normal = d.geom_xmat[g].reshape(3, 3)[:, 2]
        hand = d.xmat[self.hand_body].reshape(3, 3)
        offset = hand.T @ (d.geom_xpos[g] - d.xpos[self.hand_body])
        pad = (abs(normal @ hand[:, 0]) > 0.7 and abs(offset[1]) < self.gripper.pad_width
               and abs(offset[2]) < self.gripper.finger_depth)
        palm = normal @ (-hand[:, 2]) > 0.7
        return bool(pad or palm)

    def label_visible_fraction(self, index: int) -> float:
        """Not rendered: the cosine between item ``index``'s label normal and the direction
        to the scan camera (negative: facing away). For logs and tests."""
        g = self.label_geoms[index]
        normal = self.data.geom_xmat[g].reshape(3, 3)[:, 2]
        to_cam = self.config.scan_point + self.config.scan_distance * self.scan_direction()
        v = to_cam - self.data.geom_xpos[g]
        return float(normal @ v / np.linalg.norm(v))
