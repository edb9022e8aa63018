"""bench.cpu.CallbackCpu: own CPU per step, nested steps excluded, sampled without bias.

A fake CPU clock that the callbacks themselves advance makes every figure exact: the tests
know what each call cost. No ROS: the nodes, entities and links are stand-ins with the
attributes CallbackCpu reads.
"""

import math
import random
import threading

from hypothesis import given, settings, strategies as st
import pytest

from orthowrist_ros.bench.cpu import CallbackCpu, SLACK


class _Clock:
    def __init__(self) -> None:
        self.ns = 0

    def __call__(self) -> int:
        return self.ns

    def burn(self, ns: int) -> None:
        self.ns += ns


class _Entity:
    def __init__(self, callback) -> None:
        self.callback = callback


class _Node:
    def __init__(self, name: str, timers=(), subscriptions=()) -> None:
        self._name = name
        self.timers = list(timers)
        self.subscriptions = list(subscriptions)
        self.services = []

    def get_name(self) -> str:
        return self._name


class _Link:
    def __init__(self, consumer, take, slack=None) -> None:
        self.consumer, self.take, self.slack = consumer, take, slack


class _Chain:
    """trajectory tick -> ik step -> motor step, costs in fake ns, as a chained cycle."""

    def __init__(self, clock: _Clock, costs=(300, 200, 500)) -> None:
        self.clock, self.costs, self.ticks = clock, costs, 0
        self.tick_timer = _Entity(self.tick)
        self.traj = _Node('trajectory_node', timers=[self.tick_timer])
        self.ik, self.motor = _Node('ik_node'), _Node('motor_node')
        self.to_ik = _Link(self.ik, self.ik_step)
        self.to_motor = _Link(self.motor, self.motor_step)

    def tick(self) -> None:
        self.ticks += 1
        self.clock.burn(self.costs[0])
        self.to_ik.take('setpoint', 0.0)

    def ik_step(self, value, now: float) -> None:
        self.clock.burn(self.costs[1])
        self.to_motor.take(value, now)

    def motor_step(self, value, now: float) -> None:
        # A slow command every 10th cycle: periodic work that a regular sampling could alias.
        self.clock.burn(self.costs[2] + (5000 if self.ticks % 10 == 0 else 0))

    def accounted(self, **kwargs) -> CallbackCpu:
        return CallbackCpu([self.traj, self.ik, self.motor], [self.to_ik, self.to_motor],
                           clock=self.clock, **kwargs)


def test_every_call_timed_gives_each_step_its_own_work_exactly():
    clock = _Clock()
    chain = _Chain(clock)
    cpu = chain.accounted(sample=1.0)
    for _ in range(100):
        chain.tick_timer.callback()
    assert cpu.calls == {'trajectory_node': 100, 'ik_node': 100, 'motor_node': 100}
    assert cpu.timed == cpu.calls
    # Own work only: the tick's 300 without the chained steps it runs.
    assert cpu.cpu_ns == {'trajectory_node': 30000, 'ik_node': 20000,
                          'motor_node': 100 * 500 + 10 * 5000}
    assert cpu.us_per_call('motor_node') == pytest.approx(1e-3 * 1000)
    assert cpu.max_ns['motor_node'] == 5500 and cpu.max_ns['trajectory_node'] == 300
    assert sum(cpu.cpu_ns.values()) == clock.ns  # nothing counted twice, nothing lost
    cpu.reset()
    assert set(cpu.cpu_ns.values()) == {0} and set(cpu.calls.values()) == {0}


def test_sampled_steps_are_timed_with_their_cycle_and_estimated_without_bias():
    clock = _Clock()
    chain = _Chain(clock)
    cpu = chain.accounted(sample=0.125, draw=random.Random(12).random)
    n = 20000
    for _ in range(n):
        chain.tick_timer.callback()
    assert all(calls == n for calls in cpu.calls.values())  # every call counted
    # A chained step is timed exactly when its cycle is.
    assert cpu.timed['ik_node'] == cpu.timed['motor_node'] == cpu.timed['trajectory_node']
    assert 0.1 * n < cpu.timed['trajectory_node'] < 0.15 * n
    # The tick's and the IK's cost is constant: their estimate is exact whatever was drawn.
    assert cpu.us_per_call('trajectory_node') == pytest.approx(0.3)
    assert cpu.us_per_call('ik_node') == pytest.approx(0.2)
    # The motor's slow tenth (mean 1000 ns) is neither always nor never drawn.
    true_total = n * 500 + n // 10 * 5000
    assert cpu.cpu_ns['motor_node'] == pytest.approx(true_total, rel=0.1)
    assert cpu.max_ns['motor_node'] == 5500


def test_another_sample_of_cycles_is_timed_whole_with_one_clock_pair():
    # Draws in [sample, 2 sample) time the tick alone, with its chained steps inside it and
    # none of them timed: the whole cycle, as one clock pair sees it.
    clock = _Clock()
    chain = _Chain(clock)
    reads = []

    def counting_clock():
        reads.append(1)
        return clock()
    cpu = CallbackCpu([chain.traj, chain.ik, chain.motor], [chain.to_ik, chain.to_motor],
                      clock=counting_clock, sample=0.125, draw=random.Random(3).random)
    n = 20000
    for _ in range(n):
        chain.tick_timer.callback()
    whole, timed = cpu.whole['trajectory_node'], cpu.timed['trajectory_node']
    assert 0.1 * n < whole < 0.15 * n and 0.1 * n < timed < 0.15 * n
    assert cpu.whole['ik_node'] == cpu.whole['motor_node'] == 0  # never outermost
    assert len(reads) == 2 * whole + 2 * 3 * timed  # a pair a whole cycle, three a broken one
    # The whole cycle: the three steps' work (the motor's slow tenth drawn as often as not).
    assert cpu.whole_us_per_call('trajectory_node') == pytest.approx(1.5, rel=0.1)
    assert math.isnan(cpu.whole_us_per_call('ik_node'))
    other = _Chain(_Clock())
    exact = other.accounted(sample=1.0)
    for _ in range(10):
        other.tick_timer.callback()
    # Every call broken down: no whole band.
    assert exact.timed['trajectory_node'] == 10 and exact.whole['trajectory_node'] == 0
    cpu.reset()
    assert cpu.whole['trajectory_node'] == cpu.whole_ns['trajectory_node'] == 0


def test_an_exception_leaves_the_accounting_ready_for_the_next_cycle():
    clock = _Clock()

    def failing(data: bytes) -> None:
        clock.burn(40)
        raise RuntimeError('step failed')

    node = _Node('ik_node', subscriptions=[_Entity(failing)])
    draws = iter([0.9, 0.0, 0.9])  # untimed, timed, untimed
    cpu = CallbackCpu([node], sample=0.5, draw=lambda: next(draws), clock=clock)
    for _ in range(3):
        with pytest.raises(RuntimeError):
            node.subscriptions[0].callback(b'x')
    assert cpu.calls['ik_node'] == 3 and cpu.timed['ik_node'] == 1
    assert cpu.timed_ns['ik_node'] == 40


def test_the_chain_slack_is_accounted_under_its_own_name():
    clock = _Clock()

    class _Slack:
        def slot(self) -> None:
            clock.burn(70)

    slack = _Slack()
    consumer = _Node('ik_node')
    link = _Link(consumer, lambda data: clock.burn(10), slack)
    cpu = CallbackCpu([consumer], [link], sample=1.0, clock=clock)
    slack.slot_callback()
    assert cpu.cpu_ns[SLACK] == 70 and cpu.calls[SLACK] == 1


@pytest.mark.parametrize('sample', [0.0, -0.5, 1.5, float('nan'), '0.5'])
def test_a_sample_outside_zero_to_one_is_refused_by_name(sample):
    with pytest.raises(ValueError, match='CallbackCpu sample must be in'):
        CallbackCpu([], sample=sample)


def test_a_callback_of_another_thread_is_neither_nested_in_nor_sampled_with_the_main_ones():
    # The bench spins the recorder on a thread of its own (recorder_thread) with its
    # callbacks accounted by the same CallbackCpu. Each thread's calls nest on their own: a
    # main-thread call overlapping a recorder call is drawn for itself, neither takes the
    # other's time, and the later sampling of the main thread is its own draws'.
    clocks = {}  # a fake thread CPU clock per thread

    def clock() -> int:
        return clocks.setdefault(threading.get_ident(), 0)

    def burn(ns: int) -> None:
        clocks[threading.get_ident()] = clock() + ns

    main = threading.get_ident()
    inside, done = threading.Event(), threading.Event()

    def record(data: bytes) -> None:
        burn(100)
        inside.set()
        assert done.wait(10.0)
        burn(100)

    def step(data: bytes) -> None:
        burn(50)
        if not done.is_set():  # the first call: the recorder's call ends during it
            done.set()
            thread.join(10.0)

    recorder = _Node('recorder', subscriptions=[_Entity(record)])
    ik = _Node('ik_node', subscriptions=[_Entity(step)])
    # The recorder's calls drawn timed, the main thread's drawn untimed.
    cpu = CallbackCpu([recorder, ik], sample=0.5, clock=clock,
                      draw=lambda: 0.0 if threading.get_ident() != main else 0.9)
    thread = threading.Thread(target=recorder.subscriptions[0].callback, args=(b'x',))
    thread.start()
    try:
        assert inside.wait(10.0)
        for _ in range(4):
            ik.subscriptions[0].callback(b'x')  # the first while the recorder's call runs
    finally:
        done.set()
        thread.join(10.0)
    assert not thread.is_alive()
    assert cpu.calls == {'recorder': 1, 'ik_node': 4}
    assert cpu.timed == {'recorder': 1, 'ik_node': 0}
    assert cpu.timed_ns['recorder'] == 200


def test_a_reset_during_a_call_keeps_the_timed_calls_among_the_calls():
    clock = _Clock()
    cpu = None

    def step(data: bytes) -> None:
        clock.burn(30)
        cpu.reset()  # the window starts while this call runs (a reset from another thread)
        clock.burn(70)

    node = _Node('ik_node', subscriptions=[_Entity(step)])
    cpu = CallbackCpu([node], sample=1.0, clock=clock)
    node.subscriptions[0].callback(b'x')
    assert cpu.timed['ik_node'] <= cpu.calls['ik_node']
    # The call that ended in the window is accounted in it, whole: the estimate is its time.
    assert cpu.cpu_ns['ik_node'] == cpu.timed_ns['ik_node'] == 100


_NAMES = ('trajectory_node', 'ik_node', 'motor_node')


def _call_tree(depth: int = 3):
    # (name index, work before the nested calls, work after, nested calls, raises)
    nested = st.lists(st.deferred(lambda: _call_tree(depth - 1)), max_size=3) if depth else \
        st.just([])
    return st.tuples(st.integers(0, 2), st.integers(0, 1000), st.integers(0, 1000), nested,
                     st.booleans())


def _own_work(tree, into: dict) -> None:
    name, before, after, nested, _ = tree
    into[_NAMES[name]] += before + after
    for call in nested:
        _own_work(call, into)


def _calls(tree, into: dict) -> None:
    into[_NAMES[tree[0]]] += 1
    for call in tree[3]:
        _calls(call, into)


@settings(max_examples=200, deadline=None)
@given(trees=st.lists(_call_tree(), min_size=1, max_size=8),
       sample=st.sampled_from([1.0, 0.5, 0.125]), seed=st.integers(0, 2**32 - 1))
def test_any_nesting_of_calls_and_exceptions_is_accounted_exactly_when_timed(
        trees, sample, seed):
    # Callbacks of three nodes calling each other's, some raising: each name's timed own
    # work is exactly the work of its calls in the timed outermost calls, every call counted.
    clock = _Clock()
    wrapped = {}

    def body(tree) -> None:
        _, before, after, nested, raises = tree
        clock.burn(before)
        for call in nested:
            try:
                wrapped[_NAMES[call[0]]](call)
            except RuntimeError:
                pass
        clock.burn(after)
        if raises:
            raise RuntimeError('callback failed')

    nodes = [_Node(name, subscriptions=[_Entity(body)]) for name in _NAMES]
    rng, drawn = random.Random(seed), []

    def draw() -> float:
        drawn.append(rng.random())
        return drawn[-1]

    cpu = CallbackCpu(nodes, sample=sample, draw=draw, clock=clock)
    cpu.rewrap()  # twice: nothing wrapped again
    wrapped.update({node.get_name(): node.subscriptions[0].callback for node in nodes})
    for tree in trees:
        try:
            wrapped[_NAMES[tree[0]]](tree)
        except RuntimeError:
            pass
    calls, own, timed = ({name: 0 for name in _NAMES} for _ in range(3))
    for i, tree in enumerate(trees):
        _calls(tree, calls)
        if sample >= 1.0 or drawn[i] < sample:
            _own_work(tree, own)
            _calls(tree, timed)
    assert len(drawn) == (0 if sample >= 1.0 else len(trees))  # outermost calls only
    assert cpu.calls == calls and cpu.timed == timed and cpu.timed_ns == own
    if sample >= 1.0:
        assert sum(cpu.cpu_ns.values()) == clock.ns


def test_a_chain_nodes_callbacks_outside_its_cycle_are_accounted_apart():
    # trajectory_node's joint_states and action timers must not dilute its tick's figures.
    clock = _Clock()

    def timer_callback():
        clock.burn(300)

    def joint_states_callback(data):
        clock.burn(10)

    tick, states = _Entity(timer_callback), _Entity(joint_states_callback)
    node = _Node('trajectory_node', timers=[tick], subscriptions=[states])
    node.timed_callbacks = frozenset(('timer_callback',))
    cpu = CallbackCpu([node], clock=clock, sample=1.0)
    for _ in range(10):
        tick.callback()
        states.callback(b'x')
    other = 'trajectory_node (other callbacks)'
    assert cpu.calls == {'trajectory_node': 10, other: 10}
    assert cpu.us_per_call('trajectory_node') == pytest.approx(0.3)
    assert cpu.us_per_call(other) == pytest.approx(0.01)
