"""A small behaviour-tree core whose memory is a plain value, so it can live in a
Drake Context.

Nodes are immutable descriptions; everything a tick changes (the running child
of a composite with memory, a retry count, each node's last status and how
often it succeeded or failed) is a ``TreeMemory``: tuples indexed by node id.
``Tree.tick(board, memory)`` returns the root's status and the next memory,
so a simulation holding the memory as abstract state can be saved, cloned and
replayed (a tree of generators, as ``py_trees`` keeps, cannot be deep-copied
by pydrake).

- ``Sequence`` ticks its children in order until one does not succeed;
  ``Fallback`` until one does not fail. Without memory they start from the
  first child every tick (reactive: a condition before a running action is
  checked again, and a running child that is no longer reached is halted);
  with memory they resume at the child that was running.
- ``Condition`` (a predicate of the board) succeeds or fails; ``Action``
  returns any status.
- ``Retry`` ticks a failing child again, up to N tries in all, in the same
  tick; ``Invert`` swaps success and failure.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


class Status(enum.StrEnum):
    SUCCESS = "success"
    FAILURE = "failure"
    RUNNING = "running"


# A node's last status before it was ever ticked, and after a halt.
IDLE, HALTED = "", "halted"


@dataclass(frozen=True)
class TreeMemory:
    """Per node (by id): slot (a composite's running child or a retry count), the last
    status, and how many ticks ended in success and in failure."""

    slot: tuple[int, ...]
    last: tuple[str, ...]
    successes: tuple[int, ...]
    failures: tuple[int, ...]


class _Tick:
    """One tick in progress: the board, and the memory being written."""

    def __init__(self, board: Any, memory: TreeMemory):
        self.board = board
        self.slot = list(memory.slot)
        self.last = list(memory.last)
        self.successes = list(memory.successes)
        self.failures = list(memory.failures)

    def memory(self) -> TreeMemory:
        return TreeMemory(tuple(self.slot), tuple(self.last), tuple(self.successes),
                          tuple(self.failures))


class Node:
    """A tree node; ``id`` is its preorder index, set by ``Tree``."""

    kind = "node"

    def __init__(self, name: str, children: tuple[Node, ...] = ()):
        self.name, self.children, self.id = name, tuple(children), -1

    def tick(self, run: _Tick) -> Status:
        status = self._tick(run)
        run.last[self.id] = status.value
        if status is Status.SUCCESS:
            run.successes[self.id] += 1
        elif status is Status.FAILURE:
            run.failures[self.id] += 1
        return status

    def _tick(self, run: _Tick) -> Status:
        raise NotImplementedError

    def halt(self, run: _Tick) -> None:
        """Stop a running node: its memory is reset, and so are its running children's."""
        if run.last[self.id] != Status.RUNNING:
            return
        for child in self.children:
            child.halt(run)
        run.slot[self.id] = 0
        run.last[self.id] = HALTED
        self._on_halt(run)

    def _on_halt(self, run: _Tick) -> None:
        pass


class _Composite(Node):
    stop_on: Status  # the child status that ends the composite with that status

    def __init__(self, name: str, *children: Node, memory: bool = False):
        if not children:
            raise ValueError(f"{self.kind} {name!r} needs at least one child")
        super().__init__(name, children)
        self.memory = memory

    def _tick(self, run: _Tick) -> Status:
        start = run.slot[self.id] if self.memory else 0
        for i in range(start, len(self.children)):
            status = self.children[i].tick(run)
            if status is Status.RUNNING or status is self.stop_on:
                for later in self.children[i + 1:]:
                    later.halt(run)  # a running child this tick did not reach
                run.slot[self.id] = i if status is Status.RUNNING and self.memory else 0
                return status
        run.slot[self.id] = 0
        return Status.SUCCESS if self.stop_on is Status.FAILURE else Status.FAILURE


class Sequence(_Composite):
    """Succeeds when every child has succeeded; fails with the first that fails."""

    kind = "sequence"
    stop_on = Status.FAILURE


class Fallback(_Composite):
    """Succeeds with the first child that succeeds; fails when every child has failed."""

    kind = "fallback"
    stop_on = Status.SUCCESS


class Condition(Node):
    """Success if ``predicate(board)`` holds, else failure."""

    kind = "condition"

    def __init__(self, name: str, predicate: Callable[[Any], bool]):
        super().__init__(name)
        self.predicate = predicate

    def _tick(self, run: _Tick) -> Status:
        return Status.SUCCESS if self.predicate(run.board) else Status.FAILURE


class Action(Node):
    """Runs ``step(board)``, which returns a Status; ``halt(board)`` (optional) when a
    running action is preempted."""

    kind = "action"

    def __init__(self, name: str, step: Callable[[Any], Status],
                 on_halt: Callable[[Any], None] | None = None):
        super().__init__(name)
        self.step, self.on_halt = step, on_halt

    def _tick(self, run: _Tick) -> Status:
        return Status(self.step(run.board))

    def _on_halt(self, run: _Tick) -> None:
        if self.on_halt is not None:
            self.on_halt(run.board)


class Retry(Node):
    """Ticks its child again when it fails, up to ``tries`` times in all (in one tick)."""

    kind = "retry"

    def __init__(self, name: str, child: Node, tries: int):
        if tries < 1:
            raise ValueError(f"retry {name!r}: tries={tries}; expected at least 1")
        super().__init__(name, (child,))
        self.tries = tries

    def _tick(self, run: _Tick) -> Status:
        child = self.children[0]
        while True:
            status = child.tick(run)
            if status is Status.RUNNING:
                return status
            if status is Status.SUCCESS or run.slot[self.id] + 1 >= self.tries:
                run.slot[self.id] = 0
                return status
            run.slot[self.id] += 1


class Invert(Node):
    """Success for the child's failure and failure for its success."""

    kind = "invert"

    def __init__(self, name: str, child: Node):
        super().__init__(name, (child,))

    def _tick(self, run: _Tick) -> Status:
        status = self.children[0].tick(run)
        return {Status.SUCCESS: Status.FAILURE,
                Status.FAILURE: Status.SUCCESS}.get(status, status)


class Tree:
    """A behaviour tree: ticks ``root`` against a board, with its memory as a value."""

    def __init__(self, root: Node):
        self.root = root
        self.nodes: list[Node] = []
        stack = [root]
        while stack:
            node = stack.pop()
            if node.id != -1:
                raise ValueError(f"node {node.name!r} appears twice in the tree")
            node.id = len(self.nodes)
            self.nodes.append(node)
            stack.extend(reversed(node.children))

    def initial_memory(self) -> TreeMemory:
        n = len(self.nodes)
        return TreeMemory((0,) * n, (IDLE,) * n, (0,) * n, (0,) * n)

    def tick(self, board: Any, memory: TreeMemory) -> tuple[Status, TreeMemory]:
        if len(memory.slot) != len(self.nodes):
            raise ValueError(f"memory of {len(memory.slot)} nodes for a tree of "
                             f"{len(self.nodes)}")
        run = _Tick(board, memory)
        status = self.root.tick(run)
        return status, run.memory()

    def render(self, memory: TreeMemory | None = None) -> str:
        """The tree as indented text, each node with its last status and its counts of
        successes and failures."""
        memory = memory or self.initial_memory()
        lines: list[str] = []

        def walk(node: Node, depth: int) -> None:
            kind = node.kind + (" (memory)" if getattr(node, "memory", False) else "")
            if isinstance(node, Retry):
                kind += f" x{node.tries}"
            last = memory.last[node.id] or "not ticked"
            lines.append(f"{'  ' * depth}{_MARK.get(last, ' ')} {node.name} [{kind}] "
                         f"{last}, {memory.successes[node.id]} ok / "
                         f"{memory.failures[node.id]} failed")
            for child in node.children:
                walk(child, depth + 1)

        walk(self.root, 0)
        return "\n".join(lines)


_MARK = {Status.SUCCESS.value: "+", Status.FAILURE.value: "x", Status.RUNNING.value: ">",
         HALTED: "-"}
