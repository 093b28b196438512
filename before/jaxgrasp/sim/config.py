"""The rollout protocol's parameters (defaults = ``configs/sim.yaml``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from jaxgrasp.config import load_yaml

__all__ = ["SimConfig", "default_config", "default_config_path"]


def default_config_path() -> Path:
    """``configs/sim.yaml`` of the source checkout."""
    return Path(__file__).resolve().parent.parent.parent / "configs" / "sim.yaml"


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Frozen, hashable settings of one grasp rollout (static under jit).

    Phases, in steps of ``timestep``: the scene is settled once (``settle_steps``, objects
    only, gripper parked far above); each rollout then starts with the gripper open at the
    pre-grasp pose (``pregrasp_offset`` along -z of the grasp frame), approaches
    (``approach_steps``; compliant when ``compliant_approach``: the approach target freezes
    at the hand's position once the contact force on the hand exceeds
    ``approach_force_limit``, as the PR2's and the WAM's hands stopped on contact), closes
    with the force limit (``close_steps``), lifts ``lift_height`` along world +z with a
    cosine ramp (``lift_steps``), holds (``hold_steps``) and optionally shakes along world y
    (``shake_steps``). Every rollout is classified under two rules (``protocol.classify``).

    Attributes:
      timestep: integration step (s); the same for both backends.
      integrator: ``"euler"`` (default; the servo damping is explicit, so the constraint
        solver sees it, while implicit damping lets a pinched object creep) or
        ``"implicitfast"``.
      solver_iterations: constraint solver (Newton) iterations, both backends.
      ls_iterations: line-search iterations, both backends.
      impratio: MuJoCo's frictional-to-normal constraint impedance ratio (documented for
        elliptic cones; kept for a switch to them, the default pyramidal cone is what runs).
      contact_timeconst: solref time constant of every contact (s), >= 2 timesteps.
      contact_dmin: solimp d0 of every contact (impedance at zero penetration); closer
        to 1 means harder contacts and less frictional creep.
      settle_steps: steps to let the objects come to rest before the gripper moves.
      pregrasp_offset: start of the approach, along -z of the grasp frame (m).
      compliant_approach: the papers' force-limited approach (True) or a stiff one that
        drives the hand to the grasp pose whatever it meets (False, the protocol before
        issue 13).
      approach_force_limit: contact force on the hand (N; the norm of the constraint force on
        the three hand slides, what a wrist force sensor reads) above which a compliant
        approach stops.
      approach_steps, close_steps, lift_steps, hold_steps, shake_steps: phase lengths.
      shake_amplitude: shake amplitude along world y (m).
      shake_frequency: shake frequency (Hz).
      lift_height: how far the hand rises (m).
      finger_clearance: extra opening on each side at the pre-grasp (m).
      close_overshoot: finger target beyond full closure (m), so the force limit binds.
      surface_press_depth: vacuum/magnetic approach target beyond the surface (m).
      arm_stiffness: stiffness of the hand's x/y/z position servos (N/m).
      arm_damping: damping of the hand's slide joints (N s/m).
      arm_force_limit: force limit of each hand servo (N).
      finger_mass: mass of one finger or jaw (kg).
      finger_damping: damping of a finger slide (N s/m; the Barrett-like hinges get 0.004
        of it in N m s/rad); a parallel jaw closes at up to max_force / finger_damping
        (0.5 m/s: 4.5 cm in 0.09 s, inside the close phase).
      min_lift_fraction: the object must rise this fraction of ``lift_height`` to count
        as lifted.
      slip_tolerance: largest motion of a lifted object relative to the hand between closure
        and the end of the rollout for a success under the strict rule (m; the papers' rule
        allows any slip that leaves the object lifted).
      max_speed: any joint speed above this (m/s or rad/s) is an unstable simulation.
      max_approach_elevation: largest upward component of the approach direction (+z of the
        grasp frame) that a robot above the table can reach.
      num_threads: threads of ``mujoco.rollout`` on the C path.
    """

    timestep: float = 0.004
    integrator: str = "euler"
    solver_iterations: int = 10
    ls_iterations: int = 6
    impratio: float = 10.0
    contact_timeconst: float = 0.02
    contact_dmin: float = 0.95
    settle_steps: int = 150
    pregrasp_offset: float = 0.05
    compliant_approach: bool = True
    approach_force_limit: float = 10.0
    approach_steps: int = 25
    close_steps: int = 30
    lift_steps: int = 60
    hold_steps: int = 30
    shake_steps: int = 0
    shake_amplitude: float = 0.02
    shake_frequency: float = 4.0
    lift_height: float = 0.15
    finger_clearance: float = 0.01
    close_overshoot: float = 0.01
    surface_press_depth: float = 0.004
    arm_stiffness: float = 5000.0
    arm_damping: float = 60.0
    arm_force_limit: float = 60.0
    finger_mass: float = 0.2
    finger_damping: float = 60.0
    min_lift_fraction: float = 0.5
    slip_tolerance: float = 0.02
    max_speed: float = 50.0
    max_approach_elevation: float = 0.5
    num_threads: int = 2

    def __post_init__(self):
        if not (self.timestep > 0):
            raise ValueError(f"SimConfig.timestep must be > 0, got {self.timestep!r}")
        for name in ("approach_steps", "close_steps", "lift_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"SimConfig.{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("settle_steps", "hold_steps", "shake_steps"):
            if getattr(self, name) < 0:
                raise ValueError(f"SimConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.integrator not in ("euler", "implicitfast"):
            raise ValueError(f"SimConfig.integrator must be 'euler' or 'implicitfast', got "
                             f"{self.integrator!r}")
        if self.solver_iterations < 1 or self.ls_iterations < 1:
            raise ValueError("SimConfig.solver_iterations and ls_iterations must be >= 1")
        if not (self.approach_force_limit > 0):
            raise ValueError(f"SimConfig.approach_force_limit must be > 0, got "
                             f"{self.approach_force_limit!r}")
        if self.num_threads < 1:
            raise ValueError(f"SimConfig.num_threads must be >= 1, got {self.num_threads!r}")

    @property
    def num_steps(self) -> int:
        """Steps of one rollout (settling excluded)."""
        return (self.approach_steps + self.close_steps + self.lift_steps + self.hold_steps
                + self.shake_steps)

    @classmethod
    def from_yaml(cls, path: str | Path | None = None, **overrides) -> SimConfig:
        """Reads a YAML mapping of SimConfig fields (default ``configs/sim.yaml``).

        Args:
          path: the YAML file; None reads ``configs/sim.yaml`` (the dataclass defaults when
            that file is absent, e.g. in an installed wheel).
          **overrides: fields that replace the file's values.
        Returns:
          the config.
        """
        data: dict = {}
        p = default_config_path() if path is None else Path(path)
        if path is not None or p.exists():
            data = load_yaml(p, what="SimConfig.from_yaml")
        data.update(overrides)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"SimConfig.from_yaml: {str(p)!r} has unknown keys {unknown}")
        return cls(**data)


def default_config() -> SimConfig:
    """``SimConfig.from_yaml()`` (configs/sim.yaml)."""
    return SimConfig.from_yaml()
