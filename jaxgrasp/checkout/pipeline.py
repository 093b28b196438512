"""The checkout robot: the state machine's actions on a simulated station (impure, host side).

One :class:`CheckoutRobot` holds a :class:`~jaxgrasp.checkout.world.World` (its state
persists across the loop: an item put back stays where it lands), a
:class:`~jaxgrasp.checkout.barcodes.DecodePool` and a PRNG key. Its actions, per Fig. 14:
  perceive: a depth frame from the depth camera (MuJoCo's renderer);
  plan: ``jaxgrasp.planners.plan_from_depth(config.planner, ...)`` (planar_slices), the
    best-scoring valid candidate that the simulator's feasibility check accepts and that is
    not a grasp already tried on the same item in the same place (:class:`GraspMemory`):
    after a failed grasp the next attempt takes the next-ranked distinct candidate, or a
    re-plan of a scene that changed, never the same pose again;
  grasp: the simulator's protocol (compliant approach, close, lift) in MuJoCo C;
  present: carry the item to the scan point;
  scan: wrist rolls in ``wrist_step`` increments, then the exposing maneuver (pitches with
    the far end turned to the camera); a ``scan_width x scan_height`` RGB view per step, of
    which only the held item's projected box is rendered (``World.render_scan_region``) and
    queued to the decoding
    pool (rotations x decoders) while the wrist moves on; stops once
    a code is confirmed (:func:`confirmed_codes`: read twice independently);
  put_back: lower the item onto the table with the wrist pitched by +-90 degrees, the sign
    that turns the face farthest from every face seen in the scans to the bottom
    (:meth:`GraspMemory.put_back_pitch`), so it lands on another face, and release it;
  bag: carry it over the bag and let go.
Stage times are split into plan, simulate, render and decode (decode: the time the main
process waits for the pool after the last render, plus the pool's own CPU time is not
counted twice).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import time

import numpy as np

from jaxgrasp.checkout.barcodes import DecodePool, Detection
from jaxgrasp.checkout.config import CheckoutConfig
from jaxgrasp.checkout.machine import Event, MachineRun, run_machine
from jaxgrasp.checkout.scenes import CheckoutScene
from jaxgrasp.checkout.world import World

__all__ = ["CheckoutRobot", "GraspMemory", "ItemResult", "SceneResult", "View",
           "confirmed_codes", "run_scene"]


@dataclasses.dataclass
class View:
    """One scan view: wrist pose, a thumbnail, what was decoded in it."""

    roll_deg: float
    pitch_deg: float
    thumbnail: np.ndarray
    detections: list[Detection]


@dataclasses.dataclass
class ItemResult:
    """One machine run's outcome (an item checked out, or not)."""

    run: MachineRun
    held: list[str] = dataclasses.field(default_factory=list)
    decoded: list[str] = dataclasses.field(default_factory=list)
    bagged: list[str] = dataclasses.field(default_factory=list)
    unconfirmed: list[str] = dataclasses.field(default_factory=list)
    hidden_regrasps: int = 0
    two_lifted: int = 0
    wrong_reads: int = 0
    repeats_skipped: int = 0
    covering_skipped: int = 0
    views_rendered: int = 0
    views: list[View] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class SceneResult:
    """A whole trial: every machine run on one scene and the per-item tally."""

    scene: str
    items: list[str]
    codes: dict[str, str]
    runs: list[ItemResult]
    success: dict[str, bool]
    wrong_codes: int
    seconds: dict[str, float]
    sim_seconds: float
    resets: int = 0
    off_table: list[str] = dataclasses.field(default_factory=list)


def _candidate_rotations(quaternions) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices ``[K, 3, 3]`` of candidate grasps and ``[K]`` bool: the quaternion is
    finite and non-zero (the identity stands in where it is not)."""
    from jaxgrasp.geometry import quat_to_matrix

    q = np.asarray(quaternions, float).reshape(-1, 4)
    norm = np.linalg.norm(q, axis=1)
    ok = np.isfinite(q).all(axis=1) & (norm > 0)
    g = np.stack([quat_to_matrix(qq / n) if good else np.eye(3)
                  for qq, n, good in zip(q, norm, ok)]) if len(q) else np.zeros((0, 3, 3))
    return g, ok


class GraspMemory:
    """The grasps already tried in a scene, each in the frame of the item it was aimed at, so
    that a failed grasp is never executed again on that item while it lies as it did.

    A candidate repeats a tried grasp when, mapped through the item's pose now, its origin
    lies within ``distance`` (m) of the tried one's, its approach axis within ``angle``
    (degrees) of the tried one's and its closing axis within ``angle`` of it (either sign:
    a parallel jaw is symmetric). An item that moved or turned since (nudged by a miss, put
    back in another orientation) maps the tried grasp elsewhere, so a re-plan of the changed
    scene may approach it from the same world direction again. Our rule; the paper only
    says that a failed grasp is followed by a regrasp.

    Args:
      distance: origin tolerance (m).
      angle: axis tolerance (degrees).
    """

    def __init__(self, *, distance: float = 0.015, angle: float = 25.0):
        if not distance > 0 or not 0 < angle < 90:
            raise ValueError(f"distance must be > 0 and angle in (0, 90), got {distance!r}, "
                             f"{angle!r}")
        self.distance, self.cos = float(distance), math.cos(math.radians(angle))
        self.tried: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        self.scanned: list[tuple[int, np.ndarray, np.ndarray]] = []
        self.seen: dict[int, list[np.ndarray]] = {}

    @staticmethod
    def _frames(world: World) -> tuple[np.ndarray, np.ndarray]:
        from jaxgrasp.geometry import quat_to_matrix

        rot = np.stack([quat_to_matrix(q) for q in world.item_quats()])
        return world.item_positions(), rot

    def add(self, world: World, position, quaternion) -> None:
        """Records a grasp (world frame) as tried on the item nearest its origin."""
        from jaxgrasp.geometry import quat_to_matrix

        pos, rot = self._frames(world)
        p = np.asarray(position, float)
        i = int(np.argmin(np.linalg.norm(pos - p, axis=1)))
        g = quat_to_matrix(np.asarray(quaternion, float))
        self.tried.append((i, rot[i].T @ (p - pos[i]), rot[i].T @ g[:, 2], rot[i].T @ g[:, 0]))

    def repeats(self, world: World, positions, quaternions) -> np.ndarray:
        """``[K]`` bool: candidate k repeats a tried grasp."""
        p = np.asarray(positions, float).reshape(-1, 3)
        out = np.zeros(len(p), bool)
        if not self.tried or not len(p):
            return out
        g, ok = _candidate_rotations(quaternions)
        pos, rot = self._frames(world)
        for i, lp, la, lc in self.tried:
            wp, wa, wc = rot[i] @ lp + pos[i], rot[i] @ la, rot[i] @ lc
            near = np.linalg.norm(p - wp, axis=1) < self.distance
            same_axis = g[:, :, 2] @ wa > self.cos
            same_close = np.abs(g[:, :, 0] @ wc) > self.cos
            out |= near & same_axis & same_close & ok
        return out

    def add_scan_failure(self, world: World, index: int) -> None:
        """Records that a scan of item ``index``, held as the hand holds it now, read no
        code: the faces under the fingers (the hand's closing axis, in the item's frame)
        and the face towards the palm (its approach axis) may hold the label, so later
        grasps of that item should leave them free (:meth:`covers`)."""
        _, rot = self._frames(world)
        g = world.hand_rotation()
        self.scanned.append((int(index), rot[index].T @ g[:, 2], rot[index].T @ g[:, 0]))

    # A view direction within about 41 degrees of a finger pad's normal (the closing axis,
    # either sign) or of the palm's looks at a face the gripper covers.
    BLOCKED_COS = 0.75

    def add_view(self, world: World, index: int, to_camera) -> None:
        """Records that a scan view looked at item ``index`` from the world direction
        ``to_camera`` (unit, item to camera): unless the face that way is under a finger
        pad or towards the palm (:data:`BLOCKED_COS`), that face, as a direction in the
        item's frame, has been seen (:meth:`put_back_pitch`). The robot knows its hand's and
        camera's poses, not where the label is."""
        _, rot = self._frames(world)
        n = np.asarray(to_camera, float)
        h = world.hand_rotation().T @ n
        if abs(h[0]) > self.BLOCKED_COS or -h[2] > self.BLOCKED_COS:
            return
        self.seen.setdefault(int(index), []).append(rot[index].T @ n)

    def put_back_pitch(self, world: World, index: int, pitches) -> float:
        """The wrist pitch (rad, one of ``pitches``) for putting item ``index`` back: the one
        that turns the face farthest from every face seen so far (:meth:`add_view`) to the
        bottom, where the next top-down grasp's exposing maneuver looks; the first of
        ``pitches`` when nothing was seen. The hand holds the item now; pitching the wrist
        (the last hinge, about the hand's y axis) from its pitch now to ``p`` turns the
        held item with it. Our rule (the paper puts the item back "in a different
        orientation"; the robot passes ``pitches`` in alternating order, so that a tie
        alternates the sign as the earlier rule did)."""
        pitches = [float(p) for p in pitches]
        seen = self.seen.get(int(index), [])
        if not seen:
            return pitches[0]
        from jaxgrasp.geometry import quat_to_matrix

        hand = world.hand_rotation()
        item = quat_to_matrix(np.asarray(world.item_quats()[index], float))
        in_hand = hand.T @ item
        s = np.stack(seen)
        best, best_gap = pitches[0], -np.inf
        for p in pitches:
            t = p - world.wrist_pitch()
            c, si = math.cos(t), math.sin(t)
            turn = np.array([[c, 0.0, si], [0.0, 1.0, 0.0], [-si, 0.0, c]])
            down = (hand @ turn @ in_hand).T @ np.array([0.0, 0.0, -1.0])
            gap = float(np.min(1.0 - s @ down))
            if gap > best_gap + 1e-9:
                best, best_gap = p, gap
        return best

    def hidden_faces(self, index: int) -> np.ndarray:
        """``[M, 3]`` outward face directions of item ``index`` (its frame) that a failed scan
        had under a finger pad (the closing axis, both signs) or towards the palm (minus the
        approach axis), less those that a later view saw (:meth:`add_view`, within
        ``angle``): where the label may be."""
        faces = [d for i, la, lc in self.scanned if i == int(index) for d in (lc, -lc, -la)]
        if not faces:
            return np.zeros((0, 3))
        faces = np.stack(faces)
        seen = self.seen.get(int(index), [])
        if seen:
            faces = faces[(faces @ np.stack(seen).T).max(axis=1) <= self.cos]
        return faces

    def covers(self, world: World, positions, quaternions) -> np.ndarray:
        """``[K]`` bool: candidate k, aimed at the item nearest its origin, would put a finger
        pad (its closing axis, either sign) or the palm (minus its approach axis) on a face
        of :meth:`hidden_faces` (within ``angle``, in the item's frame): a face a failed scan
        could not see, whichever part of the hand covered it then (a top grasp of a lying
        cylinder after a put-back that turned it a quarter turn puts the pads where the
        palm was). Such candidates are ranked after the others (:meth:`CheckoutRobot.plan`):
        the robot does not know where the label is, only which faces it has not seen. Our
        rule (the paper regrasps "in a different orientation")."""
        p = np.asarray(positions, float).reshape(-1, 3)
        out = np.zeros(len(p), bool)
        if not self.scanned or not len(p):
            return out
        g, ok = _candidate_rotations(quaternions)
        ok &= np.isfinite(p).all(axis=1)
        pos, rot = self._frames(world)
        target = np.argmin(np.linalg.norm(np.where(ok[:, None], p, 0.0)[:, None] - pos[None],
                                          axis=2), axis=1)
        for i in sorted({i for i, _, _ in self.scanned}):
            faces = self.hidden_faces(i) @ rot[i].T  # world directions
            if not len(faces):
                continue
            pads = np.abs(g[:, :, 0] @ faces.T).max(axis=1) > self.cos
            palm = (-g[:, :, 2] @ faces.T).max(axis=1) > self.cos
            out |= (target == i) & (pads | palm) & ok
        return out


class CheckoutRobot:
    """The :class:`~jaxgrasp.checkout.machine.Robot` of a simulated checkout station.

    Args:
      world: the station.
      pool: an open decoding pool.
      key: JAX PRNG key (planning); split at every plan.
      config: the checkout settings.
      plan_fn: ``(batch, key) -> (Grasps [K], status)``; default: the registry's planner.
      memory: the scene's :class:`GraspMemory` (shared by the runs on one scene; default a
        new one).
    """

    def __init__(self, world: World, pool: DecodePool, key, *, config: CheckoutConfig,
                 plan_fn=None, memory: GraspMemory | None = None):
        self.world, self.pool, self.config = world, pool, config
        self.memory = memory if memory is not None else GraspMemory()
        self.key = key
        self.plan_fn = plan_fn if plan_fn is not None else self._registry_plan
        self.timers = {"plan": 0.0, "simulate": 0.0, "render": 0.0, "decode": 0.0}
        self.result = ItemResult(run=MachineRun())
        self._batch = None
        self._pinned = None
        self._grasp = None
        self._lifted: tuple[int, ...] = ()
        self._two = False
        self._puts = 0
        self._xy0 = np.zeros(2)

    # ---------------------------------------------------------------- helpers
    def _timed(self, bucket: str, fn, *args):
        t0 = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.timers[bucket] += time.perf_counter() - t0

    def _registry_plan(self, batch, key):
        import jax

        from jaxgrasp.grippers import pr2_gripper
        from jaxgrasp.planners import plan_from_depth

        pinned = self.config.planner_config()
        if pinned is None:
            result = plan_from_depth(self.config.planner, batch, gripper=pr2_gripper(), key=key,
                                     num_grasps=self.config.num_grasps)
        else:  # the settings pinned in configs/checkout/default.yaml
            from jaxgrasp.planners import batched
            from jaxgrasp.planners.planar_slices import make_planar_slices

            if self._pinned is None:
                self._pinned = (make_planar_slices(pinned[0]), pinned[1])
            planner, params = self._pinned
            result = batched(planner)(params, planner.prepare(batch, gripper=pr2_gripper()), key)

        jax.block_until_ready(result.grasps.position)
        return result.grasps, int(np.asarray(result.status))

    def _held_now(self) -> list[int]:
        return [i for i in np.where(self.world.held())[0]]

    def _lost_or_dropped(self) -> Event:
        """After the hand lost its item(s): on the table again, or out of the workspace."""
        self._timed("simulate", self.world.release)
        on = self.world.on_table()
        return Event.DROPPED if all(on[i] for i in self._lifted) else Event.LOST

    # ---------------------------------------------------------------- the states
    def perceive(self) -> Event:
        import jax.numpy as jnp

        from jaxgrasp.types import DepthBatch

        w = self.world
        self._timed("simulate", w.park)
        depth = self._timed("render", w.render_depth)
        if not w.on_table().any():
            return Event.EMPTY
        self._batch = DepthBatch(depth=jnp.asarray(depth), camera=w.depth_camera())
        return Event.OK

    def plan(self) -> Event:
        import jax

        from jaxgrasp.sim.prepare import feasibility, grasp_arrays

        self.key, sub = jax.random.split(self.key)
        grasps, _status = self._timed("plan", self.plan_fn, self._batch, sub)
        pos, quat, width, valid, _ = grasp_arrays(grasps)
        ok = feasibility(self.world.scene, pos, quat, width, valid,
                         gripper=self.world.gripper, config=self.world.sim)
        repeat = self.memory.repeats(self.world, pos, quat) & ok
        self.result.repeats_skipped += int(repeat.sum())
        score = np.asarray(grasps.score, float)
        score = np.where(ok & ~repeat & np.isfinite(score), score, -np.inf)
        if not np.isfinite(score).any():
            return Event.NO_GRASP
        # The best candidate that leaves the faces a failed scan did not see free, else the
        # best of the rest.
        free = np.isfinite(score) & ~self.memory.covers(self.world, pos, quat)
        self.result.covering_skipped += int((np.isfinite(score) & ~free).sum()) if free.any() else 0
        k = int(np.argmax(np.where(free, score, -np.inf) if free.any() else score))
        self._grasp = (pos[k], quat[k], float(width[k]))
        # Recorded before it runs: whatever happens, this pose on this item is not tried
        # again while the item lies as it does (a success bags the item: no retry arises).
        self.memory.add(self.world, pos[k], quat[k])
        return Event.OK

    def grasp(self) -> Event:
        outcome = self._timed("simulate", self.world.grasp, *self._grasp)
        self._lifted = outcome.lifted
        if not outcome.lifted:
            self._timed("simulate", self.world.release)
            return Event.MISSED
        self._xy0 = np.asarray(self._grasp[0][:2])
        self.result.held = [self.world.items[i].name for i in outcome.lifted]
        # A new holding: codes confirmed for an earlier one in this run (read, then dropped
        # on the way to the bag) no longer describe what is in the hand.
        self.result.decoded = []
        self._two = False
        if self._more_than_one():
            return Event.TWO_LIFTED
        return Event.OK

    def _more_than_one(self) -> bool:
        """Whether more than one item rose with the hand (in the grasp, or resting on or
        wedged against the grasped one): adds them to what is held and counts one
        two-items-lifted event per grasp. Ours: the paper's robot bagged such pairs (a
        failure for both); this one puts them down apart (``put_back``) and regrasps. The
        simulator's item poses stand in for a look at the lifted hand (as in
        ``World.scan_roi``); every such lift is still counted (``two_lifted``)."""
        w = self.world
        carried = [int(i) for i in np.flatnonzero(w.carried())]
        lifted = list(self._lifted) + [i for i in carried if i not in self._lifted]
        if len(lifted) < 2:
            return False
        self._lifted = tuple(lifted)
        self.result.held = [w.items[i].name for i in lifted]
        if not self._two:
            self.result.two_lifted += 1
        self._two = True
        return True

    def present(self) -> Event:
        self._timed("simulate", self.world.present)
        if not self._held_now():
            return self._lost_or_dropped()
        return Event.OK

    def _views(self):
        n_roll = int(round(360.0 / self.config.wrist_step))
        for k in range(n_roll):
            yield math.radians(k * self.config.wrist_step), 0.0
        roll = self.world.expose_roll()
        for pitch in self.config.expose_pitches:
            yield roll, math.radians(pitch)

    def scan(self) -> Event:
        w = self.world
        pending: list[tuple[int, concurrent.futures.Future]] = []
        found: list[tuple[int, Detection]] = []
        views: list[View] = []

        def collect(block: bool):
            nonlocal pending
            keep = []
            for idx, f in pending:
                if block or f.done():
                    dets = f.result()
                    views[idx].detections += dets
                    found.extend((idx, d) for d in dets)
                else:
                    keep.append((idx, f))
            pending = keep

        event = Event.NOT_FOUND
        for roll, pitch in self._views():
            self._timed("simulate", w.turn_wrist, roll, pitch)
            if not self._held_now():
                event = self._lost_or_dropped()
                break
            held = self._held_now()
            # Only the held item's box is rendered and searched (World.render_scan_region).
            image, _box = self._timed("render", w.render_scan_region, held)
            self.result.views_rendered += 1
            for i in held:
                self.memory.add_view(w, int(i), w.scan_direction())
            thumb = image[::4, ::4].copy()
            views.append(View(math.degrees(roll), math.degrees(pitch), thumb, []))
            t0 = time.perf_counter()
            pending += [(len(views) - 1, f) for f in self.pool.submit(image)]
            collect(block=False)
            if found and not confirmed_codes(found):
                collect(block=True)  # a read waits for its view's other tasks to confirm it
            self.timers["decode"] += time.perf_counter() - t0
            if confirmed_codes(found):
                break
        t0 = time.perf_counter()
        if not confirmed_codes(found) and event == Event.NOT_FOUND:
            collect(block=True)
        for _, f in pending:
            f.cancel()
        self.timers["decode"] += time.perf_counter() - t0
        self.result.views += [v for v in views if v.detections]
        # Whatever rose with the hand is in the images too (an item resting on or wedged
        # against the grasped one, not touching a finger): it counts as lifted, and the
        # items go back on the table apart instead of into the bag (a code read off one of
        # them would bag both: the paper's two-items-lifted failure).
        if event == Event.NOT_FOUND and self._more_than_one():
            own = {w.items[i].code for i in self._lifted}
            self.result.wrong_reads += len(confirmed_codes(found) - own)
            self.result.unconfirmed += sorted({d.text for _, d in found})
            return Event.TWO_LIFTED
        confirmed = confirmed_codes(found)
        self.result.unconfirmed += sorted({d.text for _, d in found} - confirmed)
        if confirmed:
            self.result.decoded = sorted(confirmed)
            return Event.FOUND
        if event == Event.NOT_FOUND:
            held = self._held_now()
            if any(w.label_hidden_by_gripper(i) for i in held):
                self.result.hidden_regrasps += 1
            for i in held:
                self.memory.add_scan_failure(w, int(i))
        return event

    def put_back(self) -> Event:
        self._puts += 1
        held = self._held_now()
        if self._two:  # two lifted: the grasp's item is the one in the fingers
            held = held[:1]
        # Ties (both finger faces unseen, the usual case) alternate the sign: always +90
        # cycled the tums roll between a pad and the palm (dev seed 7, tums 1 and 3).
        sign = 1.0 if self._puts % 2 else -1.0
        pitches = (math.radians(90.0 * sign), math.radians(-90.0 * sign))
        pitch = self.memory.put_back_pitch(self.world, int(held[0]), pitches) if held else (
            pitches[0])
        xy = self.world.free_spot(np.clip(self._xy0, -0.08, 0.08), self._lifted)
        self._timed("simulate", self.world.place_back, pitch, xy)
        return Event.OK

    def bag(self) -> Event:
        w = self.world
        self._timed("simulate", w.drop_in_bag)
        inside = w.in_bag()
        self.result.bagged = [w.items[i].name for i in self._lifted if inside[i]]
        if self.result.bagged:
            return Event.OK
        on = w.on_table()
        return Event.DROPPED if any(on[i] for i in self._lifted) else Event.LOST


def confirmed_codes(reads: list[tuple[int, Detection]]) -> set[str]:
    """Codes read at least twice independently: in two (view, decoder, rotation modulo 180)
    combinations. A read at rotation r and r + 180 is one read (the same scan lines
    backwards); a second decoder, another rotation or another view confirms it. One
    decoder's single misread that passes the check digit (seen: zxing-cpp read
    2000001014042 beside the true 2000000004044 at 90 and 270 degrees in one view) is
    then not reported."""
    keys: dict[str, set] = {}
    for view, d in reads:
        keys.setdefault(d.text, set()).add((view, d.decoder, d.rotation % 180.0))
    return {text for text, k in keys.items() if len(k) >= 2}


def run_scene(scene: CheckoutScene, *, config: CheckoutConfig, pool: DecodePool, key,
              plan_fn=None, render: bool = True, max_runs: int | None = None) -> SceneResult:
    """Checks out every item of ``scene`` (one machine run per item picked), start to end.

    An item succeeds (the paper's rule) when it ended in the bag in a run whose decoded code
    is its own: grasped, lifted, barcode read, dropped in the bag. An item bagged together
    with another whose code was read (two lifted at once) fails, as in the paper. A decoded
    code that belongs to no held item is a wrong code.

    Args:
      scene: the items and their poses.
      config: the checkout settings.
      pool: an open :class:`DecodePool`.
      key: JAX PRNG key.
      plan_fn: see :class:`CheckoutRobot`.
      render: False builds no renderers (only for tests that script every state).
      max_runs: machine runs at most (default: one per item, plus one in clutter, where a
        run that gave up on one item leaves the others to try).
    """
    import jax

    t0 = time.perf_counter()
    world = World(scene.scene, scene.items, config=config, render=render)
    memory = GraspMemory()
    timers = {"plan": 0.0, "simulate": 0.0, "render": 0.0, "decode": 0.0}
    runs: list[ItemResult] = []
    wrong = 0
    success = {item.name: False for item in scene.items}
    codes = {item.name: item.code for item in scene.items}
    try:
        timers["simulate"] += time.perf_counter() - t0
        n = len(scene.items)
        for _ in range(max_runs if max_runs is not None else n + (1 if n > 1 else 0)):
            key, sub = jax.random.split(key)
            robot = CheckoutRobot(world, pool, sub, config=config, plan_fn=plan_fn,
                                  memory=memory)
            robot.result.run = run_machine(robot, max_attempts=config.max_attempts)
            for k, v in robot.timers.items():
                timers[k] += v
            result = robot.result
            runs.append(result)
            held_codes = {codes[n] for n in result.held}
            wrong += sum(1 for c in result.decoded if c not in held_codes) + result.wrong_reads
            for name in result.bagged:
                if codes[name] in result.decoded and len(result.bagged) == 1:
                    success[name] = True
            if result.run.reason == "empty" or not world.on_table().any():
                break
    finally:
        sim_seconds, resets = world.sim_seconds, world.resets()
        gone = ~world.on_table() & ~world.in_bag()
        off_table = [item.name for item, g in zip(scene.items, gone) if g]
        world.close()
    return SceneResult(scene=scene.name, items=[i.name for i in scene.items], codes=codes,
                       runs=runs, success=success, wrong_codes=wrong, seconds=timers,
                       sim_seconds=sim_seconds, resets=resets, off_table=off_table)
