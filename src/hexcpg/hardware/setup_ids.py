"""Give factory-fresh servos the IDs and baud rate of a robot description (``hexcpg setup-ids``).

A guided procedure, one servo at a time: for each joint still to do it asks the owner to
connect that joint's new servo (the servos already set up may stay on the bus), finds it
(first at the factory ID and baud rate, then by a scan of IDs 0-30 at every rate of the
protocol), writes its ID and then its baud rate, and verifies it answers there with the
model the description expects.

* **Resumable.** Before the first prompt, the joints whose servo already answers at its ID
  and the target rate are done, and are not asked again; the joint whose ID is the factory
  ID (1) comes last, so that a fresh servo at ID 1 never shares the line with it.
* **Refuses to write an ID already on the bus**: before a servo's ID is written, that ID is
  pinged at the servo's rate and at the target rate; an answer there ends the procedure
  (:class:`SetupError`) with nothing written.
* **Answers.** Each prompt is answered by a line: empty or ``ok`` (connected), ``skip``
  (leave this joint) or ``quit`` (stop here, resumable). An answers file
  (:func:`read_answers`) must hold exactly one valid line per prompt, checked before
  anything is written.

Writes go out with no status awaited (a servo answers a new ID or rate from its new
settings) and are verified by PING and READ.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import ConfigError, HexcpgError
from ..legs import LEG_NAMES
from ..robot import Robot
from ..servos import ServoModel, robot_protocol, servo_model
from .bauds import baud_register, protocol_bauds, register_baud
from .scan import ScanPort, plan_scan

FACTORY_ID = 1  # e-manual: every Dynamixel ships at ID 1
VERIFY_TRIES = 3  # PINGs of a servo just written before it is said not to have taken its settings
ANSWERS = {"": "ok", "ok": "ok", "skip": "skip", "quit": "quit"}


class SetupError(HexcpgError):
    """The procedure cannot go on: no new servo, several, an ID taken, or a servo that did not take its settings."""

    def __init__(self, joint: str, message: str):
        self.joint = joint
        super().__init__(f"{joint}: {message}")


@dataclass(frozen=True)
class Prompt:
    """One question to the owner."""

    leg: str
    joint: int  # 1-based
    target_id: int
    text: str


@dataclass(frozen=True)
class Assigned:
    leg: str
    joint: int
    from_id: int
    from_baud_bps: int
    to_id: int
    to_baud_bps: int


@dataclass(frozen=True)
class SetupResult:
    """What the procedure did: the servos set, those already right, those skipped, and whether it was stopped."""

    assigned: tuple[Assigned, ...]
    already: tuple[str, ...]
    skipped: tuple[str, ...]
    stopped: bool
    baud_bps: int

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["assigned"] = [asdict(a) for a in self.assigned]
        return d

    def summary(self) -> str:
        lines = [
            f"{a.leg} joint {a.joint}: ID {a.from_id} at {a.from_baud_bps} bps -> ID {a.to_id} at {a.to_baud_bps} bps"
            for a in self.assigned
        ]
        lines.append(
            f"{len(self.assigned)} set, {len(self.already)} already right, {len(self.skipped)} skipped"
            + (" (stopped: run again to go on)" if self.stopped else "")
        )
        return "\n".join(lines)


def read_answers(text: str, where: str) -> list[str]:
    """The answers of a file, one a line (ConfigError on a line that is none of them)."""
    out = []
    for n, line in enumerate(text.splitlines(), start=1):
        word = line.strip().lower()
        if word not in ANSWERS:
            raise ConfigError(where, f"line {n}", f"an answer: empty or ok, skip or quit (not {line.strip()!r})")
        out.append(ANSWERS[word])
    return out


def answer_source(path: str | None) -> tuple[Callable[[Any], str], int | None]:
    """``ask`` and the answers there are: from a file (read and checked whole, first), or the
    owner at the terminal (each prompt on stderr, a line from stdin; its end is ``quit``)."""
    import sys

    from ..inputs import read_text

    if path is not None and path != "-":
        answers = read_answers(read_text(path, "--answers"), path)
        queue = iter(answers)

        def from_file(prompt: Prompt) -> str:
            sys.stderr.write(f"{prompt.text}: {(answer := next(queue))}\n")
            return answer

        return from_file, len(answers)

    def from_owner(prompt: Prompt) -> str:
        sys.stderr.write(prompt.text + ": ")
        sys.stderr.flush()
        line = sys.stdin.readline()
        return "quit" if not line else read_answers(line, "stdin")[0] if line.strip() else "ok"

    return from_owner, None


def _joints(robot: Robot) -> list[tuple[int, int]]:
    """(leg, joint) in the order asked: leg by leg, the factory ID's joint last."""
    order = [(i, j) for i in range(len(LEG_NAMES)) for j in range(robot.n_joints)]
    return sorted(order, key=lambda ij: int(robot.servo_id[ij]) == FACTORY_ID)


def _name(robot: Robot, i: int, j: int) -> str:
    return f"{LEG_NAMES[i]} joint {j + 1} (ID {int(robot.servo_id[i, j])}, {robot.servo_models[j]})"


def plan_setup(robot: Robot, line: ScanPort, baud_bps: int) -> tuple[list[tuple[int, int]], list[str]]:
    """The joints still to do, and those whose servo already answers at its ID and ``baud_bps``."""
    protocol = robot_protocol(robot)
    line.set_baud(baud_bps)
    ids = sorted({int(s) for s in robot.servo_id.ravel()})
    on_bus = {sid for sid, _ in line.answering(protocol, ids, tries=VERIFY_TRIES)}
    todo: list[tuple[int, int]] = []
    done: list[tuple[int, int]] = []
    for i, j in _joints(robot):
        (done if int(robot.servo_id[i, j]) in on_bus else todo).append((i, j))
    return todo, [_name(robot, i, j) for i, j in done]


def prompt_for(robot: Robot, i: int, j: int) -> Prompt:
    text = (
        f"Connect the new servo for {_name(robot, i, j)} to the bus (servos already set up may stay on it), "
        "then press Enter ('skip' leaves this joint, 'quit' stops here)"
    )
    return Prompt(LEG_NAMES[i], j + 1, int(robot.servo_id[i, j]), text)


def setup_ids(
    robot: Robot,
    port: str,
    ask: Callable[[Prompt], str],
    baud_bps: int = 1_000_000,
    latency_ms: float = 8.0,
    expected_prompts: int | None = None,
) -> SetupResult:
    """Run the procedure on ``port`` (see the module's docstring). ``ask`` answers each prompt;
    ``expected_prompts``: the answers there are (an answers file), refused unless equal to the
    prompts the procedure will ask, before anything is written."""
    protocol = robot_protocol(robot)
    models = [servo_model(m) for m in robot.servo_models]
    for m in models:
        if baud_register(m, baud_bps) is None:
            raise SetupError("--baud", f"{baud_bps} bps is not a rate {m.name} runs: {protocol_bauds(protocol)}")
    plan = plan_scan([protocol], ids=range(0, 31), latency_ms=latency_ms)
    with ScanPort(port, plan) as line:
        todo, already = plan_setup(robot, line, baud_bps)
        if expected_prompts is not None and expected_prompts != len(todo):
            raise ConfigError(
                "--answers",
                "lines",
                f"{len(todo)} answers, one for each servo still to set up (it has {expected_prompts})",
            )
        assigned: list[Assigned] = []
        skipped: list[str] = []
        for i, j in todo:
            answer = ask(prompt_for(robot, i, j))
            if answer == "quit":
                return SetupResult(tuple(assigned), tuple(already), tuple(skipped), True, baud_bps)
            if answer == "skip":
                skipped.append(_name(robot, i, j))
                continue
            assigned.append(_assign(robot, line, i, j, models[j], baud_bps))
    return SetupResult(tuple(assigned), tuple(already), tuple(skipped), False, baud_bps)


def _find_new(robot: Robot, line: ScanPort, i: int, j: int, model: ServoModel, baud_bps: int) -> tuple[int, int]:
    """(ID, bps) of the one new servo on the bus: at the factory settings, else by a scan."""
    protocol = model.protocol
    factory = register_baud(model, model.register("baud_rate").initial or 0)
    line.set_baud(factory)
    if line.ping_ids(protocol, [FACTORY_ID], tries=VERIFY_TRIES):
        line.details(protocol, factory, FACTORY_ID, model.model_number)  # a collision raises here
        return FACTORY_ID, factory
    set_up = {int(s) for s in robot.servo_id.ravel()}
    found = []
    for baud in protocol_bauds(protocol):
        line.set_baud(baud)
        found += [(sid, baud) for sid, _ in line.ping(protocol, baud) if not (baud == baud_bps and sid in set_up)]
    if len(found) != 1:
        what = "no new servo answers" if not found else f"{len(found)} new servos answer ({found})"
        raise SetupError(_name(robot, i, j), f"{what} at IDs 0-30: connect exactly one new servo")
    return found[0]


def _assign(robot: Robot, line: ScanPort, i: int, j: int, model: ServoModel, baud_bps: int) -> Assigned:
    name, protocol = _name(robot, i, j), model.protocol
    sid, baud = _find_new(robot, line, i, j, model, baud_bps)
    target = int(robot.servo_id[i, j])
    if target != sid:
        for rate in sorted({baud, baud_bps}):
            line.set_baud(rate)
            if line.ping_ids(protocol, [target]):
                raise SetupError(name, f"ID {target} already answers at {rate} bps: refusing to write it twice")
        line.set_baud(baud)
        line.write(protocol, sid, model, "id", target)
    if baud != baud_bps:
        raw = baud_register(model, baud_bps)
        assert raw is not None  # checked by setup_ids
        line.write(protocol, target, model, "baud_rate", raw)
    line.set_baud(baud_bps)
    answered = dict(line.ping_ids(protocol, [target], tries=VERIFY_TRIES))
    if answered.get(target) != model.model_number:
        raise SetupError(name, f"the servo does not answer at ID {target} and {baud_bps} bps after the writes")
    return Assigned(LEG_NAMES[i], j + 1, sid, baud, target, baud_bps)


__all__ = ["Assigned", "Prompt", "SetupError", "SetupResult", "answer_source", "read_answers", "setup_ids"]
