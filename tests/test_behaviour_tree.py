"""The behaviour-tree core against scripted children."""

import copy

import pytest

from binpick.planning.behaviour_tree import (
    HALTED,
    Action,
    Condition,
    Fallback,
    Invert,
    Retry,
    Sequence,
    Status,
    Tree,
)

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING


class Script:
    """Actions that return scripted statuses, one per tick, and log what ran."""

    def __init__(self):
        self.log, self.halted = [], []

    def action(self, name, *statuses):
        queue = list(statuses)

        def step(board):
            self.log.append(name)
            return queue.pop(0) if len(queue) > 1 else queue[0]
        return Action(name, step, on_halt=lambda board: self.halted.append(name))


def _run(tree, ticks, board=None):
    memory, statuses = tree.initial_memory(), []
    for _ in range(ticks):
        status, memory = tree.tick(board, memory)
        statuses.append(status)
    return statuses, memory


def test_sequence_stops_at_the_first_failure_and_fallback_at_the_first_success():
    s = Script()
    seq = Tree(Sequence("seq", s.action("a", S), s.action("b", F), s.action("c", S)))
    assert _run(seq, 1)[0] == [F] and s.log == ["a", "b"]
    s = Script()
    fb = Tree(Fallback("fb", s.action("a", F), s.action("b", S), s.action("c", S)))
    assert _run(fb, 1)[0] == [S] and s.log == ["a", "b"]
    s = Script()
    assert _run(Tree(Fallback("fb", s.action("a", F), s.action("b", F))), 1)[0] == [F]
    assert _run(Tree(Sequence("seq", s.action("a", S), s.action("b", S))), 1)[0] == [S]


def test_running_propagates_and_memory_resumes_the_running_child():
    s = Script()
    tree = Tree(Sequence("seq", s.action("a", S), s.action("b", R, R, S), s.action("c", S),
                         memory=True))
    statuses, _ = _run(tree, 3)
    assert statuses == [R, R, S]
    assert s.log == ["a", "b", "b", "b", "c"]  # "a" is not ticked again while "b" runs


def test_without_memory_the_conditions_before_a_running_child_are_checked_each_tick():
    s = Script()
    holding = iter([True, True, False])
    tree = Tree(Sequence("reactive", Condition("holding?", lambda b: next(holding)),
                         s.action("carry", R)))
    statuses, memory = _run(tree, 3)
    assert statuses == [R, R, F]
    assert s.log == ["carry", "carry"] and s.halted == ["carry"]  # preempted, then halted
    assert memory.last[tree.nodes[2].id] == HALTED


def test_a_fallback_without_memory_preempts_a_running_lower_priority_child():
    s = Script()
    urgent = iter([False, True])
    tree = Tree(Fallback("fb", Condition("urgent?", lambda b: next(urgent)),
                         s.action("work", R)))
    assert _run(tree, 2)[0] == [R, S] and s.halted == ["work"]


def test_a_halted_memory_sequence_starts_again_from_its_first_child():
    s = Script()
    go = iter([True, True, False, True])
    inner = Sequence("inner", s.action("a", S), s.action("b", R), memory=True)
    tree = Tree(Sequence("outer", Condition("go?", lambda b: next(go)), inner))
    _run(tree, 4)
    assert s.log == ["a", "b", "b", "a", "b"]


def test_retry_ticks_a_failing_child_up_to_n_times():
    s = Script()
    tree = Tree(Retry("retry", s.action("flaky", F, F, S), tries=3))
    assert _run(tree, 1)[0] == [S] and s.log == ["flaky"] * 3
    s = Script()
    tree = Tree(Retry("retry", s.action("broken", F), tries=2))
    assert _run(tree, 1)[0] == [F] and s.log == ["broken"] * 2
    with pytest.raises(ValueError, match="tries=0"):
        Retry("retry", s.action("x", S), tries=0)


def test_invert_swaps_success_and_failure_and_passes_running():
    s = Script()
    assert _run(Tree(Invert("not", s.action("a", S))), 1)[0] == [F]
    assert _run(Tree(Invert("not", s.action("a", F))), 1)[0] == [S]
    assert _run(Tree(Invert("not", s.action("a", R))), 1)[0] == [R]


def test_memory_is_a_plain_value_and_the_tree_renders_last_statuses():
    s = Script()
    tree = Tree(Sequence("seq", s.action("a", S), s.action("b", R), memory=True))
    _, memory = _run(tree, 2)
    assert copy.deepcopy(memory) == memory  # what pydrake does to abstract state
    text = tree.render(memory)
    assert "seq [sequence (memory)] running" in text and "> b [action] running" in text
    assert "+ a [action] success, 1 ok / 0 failed" in text


def test_a_node_cannot_be_in_a_tree_twice():
    s = Script()
    a = s.action("a", S)
    with pytest.raises(ValueError, match="twice"):
        Tree(Sequence("seq", a, a))
    with pytest.raises(ValueError, match="at least one child"):
        Sequence("empty")
