"""The rollout protocol shared by both backends: phases, per-step targets, classification.

Timeline of one rollout (steps of ``SimConfig.timestep``; control applied at step s):
  approach  s in [0, A):          hand z slide ramps from approach_z - pregrasp_offset to
                                  approach_z (0 for jaws: the grasp origin lies between the
                                  fingertip contacts),
                                  fingers held open (A = approach_steps)
  close     s in [A, A+C):        hand still, finger servos at the closed target, attraction
                                  on for vacuum/magnetic (C = close_steps)
  lift      s in [A+C, A+C+L):    hand rises lift_height along world +z, cosine ramp
  hold      next hold_steps:      hand still at the top
  shake     next shake_steps:     hand oscillates along world y (optional)

Compliant approach (``SimConfig.compliant_approach``, the papers' protocol): after every
approach step the contact force on the hand is measured, as a wrist force sensor would: the
norm of the constraint force on the three hand slides (``qfrc_constraint`` at their dofs;
every contact on the palm or a finger reaches the slides through the kinematic tree, and no
other constraint acts on them). Once it exceeds ``approach_force_limit`` the approach target
freezes at the hand's z slide position of that step: the hand stops where it met the object
(or the table), and the close, lift and hold phases then run from there
(:func:`compliant_targets`; both backends use it). With ``compliant_approach=False`` the hand
is driven to the grasp pose whatever it meets (the protocol before issue 13).

Two success rules, both computed from every rollout (:func:`classify`):
  strict (``Outcomes.success_strict``, ``Outcomes.failure``; first match wins): infeasible
    (checked before simulation), premature_contact (any gripper geom touched an object or
    the table during the approach), sim_unstable (NaN or a joint speed above ``max_speed``
    at any step; never a success), no_contact (no finger / cup touched the object at the end
    of the close phase), dropped (the object rose less than ``min_lift_fraction *
    lift_height``), slip (lifted, but it moved more than ``slip_tolerance`` relative to the
    hand between the end of closing and the end of the rollout), else success.
  the papers' (``Outcomes.success_paper``, ``Outcomes.failure_paper``): lifted and held:
    infeasible, sim_unstable, no_contact, dropped as above, else success; a touch during
    the approach and slip in the hand are allowed.
A strict success is a paper success; the strict rule was this simulator's only rule before
issue 13 (where it read a seed 002 rate of 16.7 % against the papers' lift-and-hold count).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Bool, Float

from jaxgrasp.sim.config import SimConfig
from jaxgrasp.types import Array, Failure, Outcomes, pytree_dataclass

__all__ = ["Plan", "Summary", "approach_force", "classify", "compliant_targets", "phase_steps",
           "step_targets"]


def phase_steps(config: SimConfig) -> dict[str, tuple[int, int]]:
    """[start, end) step of every phase."""
    bounds = {}
    start = 0
    for name in ("approach", "close", "lift", "hold", "shake"):
        n = getattr(config, f"{name}_steps")
        bounds[name] = (start, start + n)
        start += n
    return bounds


@pytree_dataclass
class Plan:
    """Per-grasp quantities that the per-step targets depend on (one rollout; a leading
    ``*b`` for a batch of them).

    Attributes:
      lift_dir: world +z in the grasp frame, ``[3]``.
      shake_dir: world +y in the grasp frame, ``[3]``.
      approach_z: z slide at the end of the approach (m), ``[]``.
      ctrl_open: finger servo targets while open, ``[A]``.
      ctrl_closed: finger servo targets while closed, ``[A]``.
    """

    lift_dir: Float[Array, "*b 3"]
    shake_dir: Float[Array, "*b 3"]
    approach_z: Float[Array, "*b"]
    ctrl_open: Float[Array, "*b A"]
    ctrl_closed: Float[Array, "*b A"]


def step_targets(step: Array, plan: Plan, *, config: SimConfig) -> tuple[Array, Array]:
    """Servo targets at one step (pure; works under jit and vmap).

    Args:
      step: int32 step index ``[]``.
      plan: the grasp's :class:`Plan`.
      config: the protocol.
    Returns:
      (ctrl ``[3 + A]`` = hand slide targets x, y, z then finger targets,
      attraction_on ``[]`` bool).
    """
    ph = phase_steps(config)
    s = step.astype(jnp.float32)
    a0, a1 = ph["approach"]
    c0, c1 = ph["close"]
    l0, l1 = ph["lift"]
    s0, _ = ph["shake"]
    u_app = jnp.clip((s + 1.0 - a0) / (a1 - a0), 0.0, 1.0)
    z_app = plan.approach_z - config.pregrasp_offset * (1.0 - u_app)
    u_lift = jnp.clip((s + 1.0 - l0) / (l1 - l0), 0.0, 1.0)
    lift = config.lift_height * 0.5 * (1.0 - jnp.cos(jnp.pi * u_lift))
    t_shake = jnp.maximum(s + 1.0 - s0, 0.0) * config.timestep
    shake = jnp.where(
        s >= s0, config.shake_amplitude * jnp.sin(2 * jnp.pi * config.shake_frequency * t_shake),
        0.0)
    base = jnp.stack([jnp.zeros_like(z_app), jnp.zeros_like(z_app), z_app])
    arm = base + plan.lift_dir * lift + plan.shake_dir * shake
    closing = s >= c0
    fingers = jnp.where(closing, plan.ctrl_closed, plan.ctrl_open)
    del c1
    return jnp.concatenate([arm, fingers]), closing


def compliant_targets(step: Array, plan: Plan, stop_z: Array, stopped: Array, *,
                      config: SimConfig) -> tuple[Array, Array]:
    """:func:`step_targets` of a compliant approach that may have stopped (pure).

    Args:
      step: int32 step index ``[]``.
      plan: the grasp's :class:`Plan`.
      stop_z: z slide position where the approach stopped ``[]`` (read only if stopped).
      stopped: ``[]`` bool, the contact force exceeded ``approach_force_limit`` at an
        earlier approach step.
    Returns:
      (ctrl ``[3 + A]``, attraction_on ``[]``) as :func:`step_targets`: while stopped the z
      target stays at ``stop_z`` for the rest of the approach, and the later phases run
      from ``stop_z`` instead of ``plan.approach_z``.
    """
    stop_z = jnp.asarray(stop_z, jnp.float32)
    moved = plan.replace(approach_z=jnp.where(stopped, stop_z, plan.approach_z))
    ctrl, on = step_targets(step, moved, config=config)
    in_approach = step < config.approach_steps
    z = jnp.where(stopped & in_approach, stop_z, ctrl[2])
    return ctrl.at[2].set(z), on


def approach_force(qfrc_constraint_arm):
    """Contact force on the hand (N) from the constraint force on its three slides ``[..., 3]``
    (NumPy or jnp): the norm, what a wrist force sensor reads."""
    xp = jnp if isinstance(qfrc_constraint_arm, jax.Array) else np
    return xp.linalg.norm(qfrc_constraint_arm, axis=-1)


@pytree_dataclass
class Summary:
    """What a rollout records for classification (one rollout; n objects, F fingers;
    a leading ``*b`` for a batch of them).

    Attributes:
      feasible: the grasp passed the pre-checks ``[]``.
      unstable: NaN or exploding state at any step ``[]``.
      approach_contact: a gripper geom touched an object or the table during the approach.
      finger_contact: ``[F, n]`` finger f (the cup for surface grippers) touches object i at
        the end of the close phase.
      obj_start, obj_close, obj_end: object positions ``[n, 3]`` before the rollout, at the
        end of closing, at the end.
      hand_close, hand_end: hand position in the world ``[3]`` at the same times.
    """

    feasible: Bool[Array, "*b"]
    unstable: Bool[Array, "*b"]
    approach_contact: Bool[Array, "*b"]
    finger_contact: Bool[Array, "*b F n"]
    obj_start: Float[Array, "*b n 3"]
    obj_close: Float[Array, "*b n 3"]
    obj_end: Float[Array, "*b n 3"]
    hand_close: Float[Array, "*b 3"]
    hand_end: Float[Array, "*b 3"]


def _classify_one(summary: Summary, config: SimConfig, target: int | None) -> Outcomes:
    lift = summary.obj_end[:, 2] - summary.obj_start[:, 2]
    lift = jnp.where(jnp.isfinite(lift), lift, 0.0)
    lifted = lift >= config.min_lift_fraction * config.lift_height
    rel_close = summary.obj_close - summary.hand_close[None, :]
    rel_end = summary.obj_end - summary.hand_end[None, :]
    slip_all = jnp.linalg.norm(rel_end - rel_close, axis=-1)
    slip_all = jnp.where(jnp.isfinite(slip_all), slip_all, jnp.inf)
    touched = jnp.any(summary.finger_contact, axis=0)
    if target is None:
        main = jnp.argmax(lift)
        touched_main = jnp.any(touched)
    else:
        main = jnp.asarray(target)
        touched_main = touched[target]
    lift_main = lift[main]
    slip_main = slip_all[main]
    failure = jnp.select(
        [
            ~summary.feasible,
            summary.approach_contact,
            summary.unstable,
            ~touched_main,
            ~lifted[main],
            slip_main > config.slip_tolerance,
        ],
        [
            Failure.INFEASIBLE,
            Failure.PREMATURE_CONTACT,
            Failure.SIM_UNSTABLE,
            Failure.NO_CONTACT,
            Failure.DROPPED,
            Failure.SLIP,
        ],
        Failure.NONE,
    ).astype(jnp.int32)
    paper_failure = jnp.select(
        [~summary.feasible, summary.unstable, ~touched_main, ~lifted[main]],
        [Failure.INFEASIBLE, Failure.SIM_UNSTABLE, Failure.NO_CONTACT, Failure.DROPPED],
        Failure.NONE,
    ).astype(jnp.int32)
    ok = summary.feasible & ~summary.unstable
    return Outcomes(
        success_paper=paper_failure == Failure.NONE,
        success_strict=failure == Failure.NONE,
        failure=failure,
        failure_paper=paper_failure,
        lift_height=jnp.where(ok, lift_main, 0.0),
        slip=jnp.where(ok & jnp.isfinite(slip_main), slip_main, 0.0),
        num_lifted=jnp.where(ok, jnp.sum(lifted).astype(jnp.int32), 0),
    )


def classify(summary: Summary, *, config: SimConfig, target: int | None = None) -> Outcomes:
    """Outcome of each rollout (vmapped over any leading axes of ``summary``).

    Args:
      summary: :class:`Summary` with leading batch axes ``[*b]``.
      config: thresholds.
      target: object index whose lift counts (None: the object that rose most).
    Returns:
      :class:`jaxgrasp.types.Outcomes` ``[*b]``.
    """
    fn = lambda s: _classify_one(s, config, target)
    for _ in range(summary.feasible.ndim):
        fn = jax.vmap(fn)
    return fn(summary)
