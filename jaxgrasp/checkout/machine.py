"""The checkout pipeline as an explicit state machine (seed 002, Fig. 14).

The figure's text was not extracted with the paper; the machine below is reconstructed from
section III-B and the figure's caption ("dashed lines indicate failure recovery cases"):

    PERCEIVE --ok--> PLAN --ok--> GRASP --ok--> PRESENT --ok--> SCAN --found--> BAG --ok--> DONE
    PERCEIVE --empty--> DONE                       (nothing left on the table)
    PLAN --no_grasp--> PERCEIVE                     (recovery: look again)
    GRASP --missed--> PERCEIVE                      (recovery: nothing was lifted)
    PRESENT / SCAN --dropped--> PERCEIVE            (recovery: the item fell onto the table)
    PRESENT / SCAN / BAG --lost--> FAILED           (it fell out of the workspace)
    SCAN --not_found--> PUT_BACK --ok--> PERCEIVE   (recovery: "replaces the object back on
                                                     the table in a different orientation, and
                                                     the entire pipeline runs in a loop")
    GRASP / SCAN --two_lifted--> PUT_BACK           (ours: more than one item rose with the
                                                     hand; put them down apart, regrasp)
    BAG --dropped--> PERCEIVE                       (recovery: missed the bag, on the table)

Every recovery edge back to PERCEIVE counts one attempt; after ``max_attempts`` attempts the
machine ends in FAILED ("gave_up"), which bounds the paper's loop "until the barcode is
found". The machine is pure logic over a robot that has one method per state returning an
:class:`Event` (:class:`Robot`), so it is tested with a scripted robot, without rendering.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import Protocol

__all__ = ["RECOVERY_EDGES", "TRANSITIONS", "Event", "MachineRun", "Robot", "State",
           "run_machine"]


class State(enum.Enum):
    """States of Fig. 14 (DONE and FAILED are terminal)."""

    PERCEIVE = "perceive"
    PLAN = "plan"
    GRASP = "grasp"
    PRESENT = "present"
    SCAN = "scan"
    PUT_BACK = "put_back"
    BAG = "bag"
    DONE = "done"
    FAILED = "failed"


class Event(enum.Enum):
    """What a state's action reports."""

    OK = "ok"
    EMPTY = "empty"
    NO_GRASP = "no_grasp"
    MISSED = "missed"
    DROPPED = "dropped"
    LOST = "lost"
    FOUND = "found"
    NOT_FOUND = "not_found"
    TWO_LIFTED = "two_lifted"


S, E = State, Event
TRANSITIONS: dict[tuple[State, Event], State] = {
    (S.PERCEIVE, E.OK): S.PLAN,
    (S.PERCEIVE, E.EMPTY): S.DONE,
    (S.PLAN, E.OK): S.GRASP,
    (S.PLAN, E.NO_GRASP): S.PERCEIVE,
    (S.GRASP, E.OK): S.PRESENT,
    (S.GRASP, E.MISSED): S.PERCEIVE,
    (S.GRASP, E.TWO_LIFTED): S.PUT_BACK,
    (S.PRESENT, E.OK): S.SCAN,
    (S.PRESENT, E.DROPPED): S.PERCEIVE,
    (S.PRESENT, E.LOST): S.FAILED,
    (S.SCAN, E.FOUND): S.BAG,
    (S.SCAN, E.NOT_FOUND): S.PUT_BACK,
    (S.SCAN, E.TWO_LIFTED): S.PUT_BACK,
    (S.SCAN, E.DROPPED): S.PERCEIVE,
    (S.SCAN, E.LOST): S.FAILED,
    (S.PUT_BACK, E.OK): S.PERCEIVE,
    (S.BAG, E.OK): S.DONE,
    (S.BAG, E.DROPPED): S.PERCEIVE,
    (S.BAG, E.LOST): S.FAILED,
}
"""(state, event) -> next state; a pair not listed is a bug in the robot (ValueError)."""

RECOVERY_EDGES: frozenset[tuple[State, Event]] = frozenset(
    k for k, v in TRANSITIONS.items() if v == S.PERCEIVE)
"""The dashed edges of Fig. 14 that loop back to perception (each costs one attempt)."""


class Robot(Protocol):
    """One method per non-terminal state; each acts and returns an :class:`Event`."""

    def perceive(self) -> Event: ...
    def plan(self) -> Event: ...
    def grasp(self) -> Event: ...
    def present(self) -> Event: ...
    def scan(self) -> Event: ...
    def put_back(self) -> Event: ...
    def bag(self) -> Event: ...


@dataclasses.dataclass
class MachineRun:
    """The record of one run of the machine (one item checked out, or not).

    Attributes:
      visited: states in the order entered (the terminal one last).
      events: the event each non-terminal visit returned.
      attempts: recovery edges taken.
      regrasps: SCAN -> PUT_BACK edges taken (barcode not found: put back and regrasp).
      final: DONE or FAILED.
      reason: why it ended ("bagged", "empty", "lost", "gave_up").
      seconds: wall time spent in each state.
    """

    visited: list[State] = dataclasses.field(default_factory=list)
    events: list[Event] = dataclasses.field(default_factory=list)
    attempts: int = 0
    regrasps: int = 0
    final: State | None = None
    reason: str = ""
    seconds: dict[str, float] = dataclasses.field(default_factory=dict)


def run_machine(robot: Robot, *, max_attempts: int = 4, max_visits: int = 200) -> MachineRun:
    """Runs the machine from PERCEIVE until DONE or FAILED.

    Args:
      robot: the :class:`Robot` whose methods act.
      max_attempts: recovery edges allowed before giving up (>= 1).
      max_visits: a hard bound on visits (a robot that loops without recovery edges).

    Returns:
      The :class:`MachineRun`.
    """
    if not isinstance(max_attempts, int) or max_attempts < 1:
        raise ValueError(f"max_attempts must be an int >= 1, got {max_attempts!r}")
    run = MachineRun()
    state = State.PERCEIVE
    while True:
        run.visited.append(state)
        if state in (State.DONE, State.FAILED):
            run.final = state
            return run
        if len(run.visited) > max_visits:
            run.visited.append(State.FAILED)
            run.final, run.reason = State.FAILED, "max_visits"
            return run
        t0 = time.perf_counter()
        event = getattr(robot, state.value)()
        run.seconds[state.value] = run.seconds.get(state.value, 0.0) + time.perf_counter() - t0
        if not isinstance(event, Event):
            raise ValueError(f"robot.{state.value}() returned {event!r}, not an Event")
        run.events.append(event)
        nxt = TRANSITIONS.get((state, event))
        if nxt is None:
            raise ValueError(f"no transition from {state.name} on {event.name}")
        if (state, event) == (State.SCAN, Event.NOT_FOUND):
            run.regrasps += 1
        if nxt == State.DONE:
            run.reason = "bagged" if event == Event.OK else "empty"
        elif nxt == State.FAILED:
            run.reason = "lost"
        elif nxt == State.PERCEIVE:
            run.attempts += 1
            if run.attempts >= max_attempts:
                run.visited.append(State.FAILED)
                run.final, run.reason = State.FAILED, "gave_up"
                return run
        state = nxt
