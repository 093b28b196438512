"""The Fig. 14 state machine (jaxgrasp.checkout.machine) with scripted robots: no rendering."""

import pytest

from jaxgrasp.checkout.machine import (
    RECOVERY_EDGES,
    TRANSITIONS,
    Event,
    State,
    run_machine,
)

E = Event


class Scripted:
    """A robot whose every state returns the next event of its own script (default OK)."""

    def __init__(self, **scripts):
        self.scripts = {k: list(v) for k, v in scripts.items()}
        self.calls = []

    def _next(self, name):
        self.calls.append(name)
        script = self.scripts.get(name, [])
        return script.pop(0) if script else E.OK

    def perceive(self):
        return self._next("perceive")

    def plan(self):
        return self._next("plan")

    def grasp(self):
        return self._next("grasp")

    def present(self):
        return self._next("present")

    def scan(self):
        return self._next("scan") if self.scripts.get("scan") else E.FOUND

    def put_back(self):
        return self._next("put_back")

    def bag(self):
        return self._next("bag")


def states(run):
    return [s.name for s in run.visited]


def test_happy_path():
    run = run_machine(Scripted())
    assert states(run) == ["PERCEIVE", "PLAN", "GRASP", "PRESENT", "SCAN", "BAG", "DONE"]
    assert run.final == State.DONE and run.reason == "bagged"
    assert run.attempts == 0 and run.regrasps == 0
    assert set(run.seconds) == {"perceive", "plan", "grasp", "present", "scan", "bag"}


def test_empty_table_ends_done_without_bagging():
    run = run_machine(Scripted(perceive=[E.EMPTY]))
    assert states(run) == ["PERCEIVE", "DONE"] and run.reason == "empty"


@pytest.mark.parametrize("state,event", sorted(RECOVERY_EDGES, key=lambda k: (k[0].value,
                                                                            k[1].value)))
def test_every_recovery_edge_loops_back_to_perception(state, event):
    run = run_machine(Scripted(**_script_for(state, event)))
    names = states(run)
    i = names.index(state.name)
    assert names[i + 1] == "PERCEIVE"
    assert run.final == State.DONE and run.reason == "bagged"
    assert run.attempts == 1
    assert run.regrasps == (1 if "PUT_BACK" in names else 0)


def _script_for(state, event):
    """A script that takes the edge (state, event) once (PUT_BACK is reached via SCAN)."""
    if state == State.PUT_BACK:
        return {"scan": [E.NOT_FOUND, E.FOUND]}
    if state == State.SCAN and event == E.NOT_FOUND:
        return {"scan": [E.NOT_FOUND, E.FOUND]}
    if state == State.SCAN:
        return {"scan": [event, E.FOUND]}
    return {state.value: [event]}


@pytest.mark.parametrize("state", [State.GRASP, State.SCAN])
def test_two_items_lifted_are_put_back_without_bagging(state):
    script = {"grasp": [E.TWO_LIFTED]} if state == State.GRASP else {
        "scan": [E.TWO_LIFTED, E.FOUND]}
    run = run_machine(Scripted(**script))
    names = states(run)
    i = names.index(state.name)
    assert names[i + 1:i + 3] == ["PUT_BACK", "PERCEIVE"]
    assert "BAG" not in names[:i + 1]
    assert run.final == State.DONE and run.reason == "bagged"
    assert run.attempts == 1 and run.regrasps == 0


def test_barcode_not_found_puts_back_and_regrasps():
    run = run_machine(Scripted(scan=[E.NOT_FOUND, E.FOUND]))
    assert states(run) == ["PERCEIVE", "PLAN", "GRASP", "PRESENT", "SCAN", "PUT_BACK",
                           "PERCEIVE", "PLAN", "GRASP", "PRESENT", "SCAN", "BAG", "DONE"]
    assert run.regrasps == 1 and run.attempts == 1


@pytest.mark.parametrize("state", [State.PRESENT, State.SCAN, State.BAG])
def test_lost_item_fails(state):
    run = run_machine(Scripted(**_script_for(state, E.LOST)))
    assert states(run)[-2:] == [state.name, "FAILED"]
    assert run.final == State.FAILED and run.reason == "lost"


def test_gives_up_after_max_attempts():
    run = run_machine(Scripted(plan=[E.NO_GRASP] * 10), max_attempts=3)
    assert states(run) == ["PERCEIVE", "PLAN"] * 3 + ["FAILED"]
    assert run.reason == "gave_up" and run.attempts == 3


def test_every_transition_is_reachable_and_tested():
    # Every (state, event) pair of the table is taken by one of the scripts above.
    taken = set()
    scripts = [{}, {"perceive": [E.EMPTY]}] + [_script_for(s, e) for s, e in RECOVERY_EDGES] + [
        _script_for(s, E.LOST) for s in (State.PRESENT, State.SCAN, State.BAG)] + [
        {"scan": [E.NOT_FOUND, E.FOUND]}, {"grasp": [E.TWO_LIFTED]},
        {"scan": [E.TWO_LIFTED, E.FOUND]}]
    for script in scripts:
        run = run_machine(Scripted(**script))
        taken |= set(zip(run.visited, run.events))
    assert taken == set(TRANSITIONS)


def test_bad_robot_and_arguments():
    class Bad(Scripted):
        def grasp(self):
            return "ok"

    with pytest.raises(ValueError, match="not an Event"):
        run_machine(Bad())

    class Wrong(Scripted):
        def plan(self):
            return E.FOUND

    with pytest.raises(ValueError, match="no transition from PLAN on FOUND"):
        run_machine(Wrong())
    with pytest.raises(ValueError, match="max_attempts"):
        run_machine(Scripted(), max_attempts=0)
