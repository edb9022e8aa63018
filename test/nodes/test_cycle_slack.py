"""CycleSlack: the steps' reports, the links' watches and collections in the chain's slots."""

import pytest

from orthowrist_ros.runtime.cycle_slack import CycleSlack, SLOT_BUDGET_NS


class _Publisher:
    # DiagnosticsPublisher's slack: the node's.
    def __init__(self, node):
        self.node = node

    @property
    def slack(self):
        return getattr(self.node, 'cycle_slack', None)


class _Node:
    def __init__(self):
        self.diagnostics = _Publisher(self)
        self.after_tick = None


@pytest.fixture
def small_gc():
    """Collection on with small thresholds (a few hundred lists make it due); restored after."""
    import gc
    was_enabled, thresholds = gc.isenabled(), gc.get_threshold()
    gc.enable()
    gc.set_threshold(50, 5, 5)
    try:
        yield gc
    finally:
        gc.set_threshold(*thresholds)
        (gc.enable if was_enabled else gc.disable)()


class _Clock:
    def __init__(self):
        self.ns = 0

    def __call__(self):
        return self.ns


def _cycling():
    # A slack whose chain has just ended a cycle (clock at 0 ns).
    clock = _Clock()
    slack = CycleSlack(50_000_000, clock)
    slack.after_cycle()
    return slack, clock


def test_a_slot_runs_the_jobs_oldest_first_within_its_budget():
    (slack, clock), ran, faults = _cycling(), [], []

    def job(name, cost_ns):
        def run():
            ran.append(name)
            clock.ns += cost_ns
        return run
    slack.submit(job('a', SLOT_BUDGET_NS // 2), faults.append)
    slack.submit(job('b', SLOT_BUDGET_NS), faults.append)
    slack.submit(job('c', 0), faults.append)
    assert ran == []
    clock.ns += 1_000_000
    slack.after_cycle()  # notes the cycle: the jobs wait for a slot
    assert ran == []
    slack.slot()  # a within the budget, so b too; b ends past it: c waits
    assert ran == ['a', 'b']
    slack.after_cycle()
    slack.slot()
    slack.slot()  # nothing left
    assert ran == ['a', 'b', 'c'] and slack.run == 3 and slack.run_at_once == 0 and not faults


def test_no_wait_when_the_chain_does_not_cycle():
    # Never cycled; then cycling; then the source hangs: jobs run when submitted.
    clock, ran = _Clock(), []
    slack = CycleSlack(50_000_000, clock)

    def job():
        ran.append(clock.ns)
    slack.submit(job, print)
    assert ran == [0] and slack.run_at_once == 1
    slack.after_cycle()
    slack.submit(job, print)  # waits for the next cycle, which does not come
    assert ran == [0]
    clock.ns = 30_000_000
    slack.submit(job, print)  # submitted again while waiting: runs now, once
    assert ran == [0, 30_000_000] and not slack._jobs
    clock.ns = 60_000_000  # no cycle for more than max_wait
    slack.submit(job, print)
    assert ran == [0, 30_000_000, 60_000_000] and slack.run == 0


def test_a_failing_job_goes_to_its_fault_handler_and_the_next_still_runs():
    (slack, _), faults, ran = _cycling(), [], []

    def bad():
        raise ZeroDivisionError('boom')
    slack.submit(bad, faults.append)
    slack.submit(lambda: ran.append(1), faults.append)
    slack.slot()
    slack.slot()
    assert [type(f) for f in faults] == [ZeroDivisionError] and ran == [1]


def test_attach_and_detach():
    # A held clock: on the steady one a report submitted more than max_wait (50 ms) after
    # the cycle runs at once, and a loaded host made `ran == []` fail.
    slack, traj, steps = CycleSlack(50_000_000, _Clock()), _Node(), [_Node(), _Node()]
    steps.append(type('Unconfigured', (), {'diagnostics': None})())
    slack.attach(traj, [traj] + steps)
    assert traj.after_tick == slack.after_cycle
    assert all(n.diagnostics.slack is slack for n in [traj] + steps[:2])
    ran = []
    slack.after_cycle()
    slack.submit(lambda: ran.append(1), print)
    assert ran == []
    slack.detach()  # what waits runs now; the publishers have their timers back
    assert ran == [1] and traj.after_tick is None
    assert all(n.diagnostics.slack is None for n in [traj] + steps[:2])


@pytest.mark.ros
def test_bringup_direct_publishes_the_steps_diagnostics_after_cycles(ros_context, spin):
    # Direct chain: the steps' diagnostics timers submit to the slack, trajectory ticks run
    # them; every step still reports on /diagnostics. Unchained: back on their own timers.
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from orthowrist_ros.bringup.wrist_bringup import Suite
    from orthowrist_ros.runtime.direct_link import unchain
    from orthowrist_ros.runtime.spin import make_executor

    rate = [Parameter('diagnostics_rate', value=20.0)]
    suite = Suite(ros_context, {name: rate for name in ('trajectory_node', 'ik_node',
                                                        'dynamics_node', 'motor_node')},
                  record=False, chain='direct', summary=False, visualization=False)
    listener = Node('listener', context=ros_context)
    seen = set()
    listener.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: seen.update(s.name.split(':')[0] for s in m.status),
                                 10)
    ex = make_executor(ros_context)
    for node in suite.nodes + [listener]:
        ex.add_node(node)
    try:
        slack = suite.links[0].slack
        assert slack is not None and suite.trajectory.after_tick == slack.after_cycle
        assert all(hop.slack is slack for hop in suite.links)
        steps = {'trajectory_node', 'ik_node', 'dynamics_node', 'motor_node'}
        # Some reports may run at once (no cycle for 50 ms on a loaded host): wait for slots.
        assert spin(ex, lambda: steps <= seen and slack.run >= 4, timeout=10.0), seen
        assert slack._slot_timer is not None
        # The slots are phase-locked to the ticks: a whole number of tick periods.
        tick = suite.trajectory._timer.timer_period_ns
        assert slack._slot_timer.timer_period_ns % tick == 0
        unchain(suite.links)
        assert slack._slot_timer is None
        assert suite.trajectory.after_tick is None
        assert suite.ik.diagnostics.slack is None
        before, seen_after = slack.run, set()
        listener.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: seen_after.update(s.name.split(':')[0] for s in m.status), 10)
        assert spin(ex, lambda: steps <= seen_after, timeout=10.0), seen_after
        assert slack.run == before
        suite.links = []
    finally:
        for node in suite.nodes + [listener]:
            ex.remove_node(node)
        suite.destroy()
        listener.destroy_node()
        ex.shutdown(timeout_sec=0.5)


def test_garbage_collected_in_the_slack_while_attached(small_gc):
    gc = small_gc
    clock = _Clock()
    slack, traj = CycleSlack(50_000_000, clock), _Node()
    slack.attach(traj, [traj])
    assert not gc.isenabled()  # taken: CPython no longer collects on its own
    keep = [[k] for k in range(500)]  # tracked containers: gc's count grows
    assert gc.get_count()[0] > 50
    slack.after_cycle()
    slack.slot()  # a slot without a job: the young generation collected
    assert sum(slack.collections) == 1 and gc.get_count()[0] <= 50
    for _ in range(400):  # generation 1 and then 2 collections come due (bounded)
        keep += [[k] for k in range(60)]
        slack.slot()
        if slack.collections[1] and slack.collections[2]:
            break  # (gc's generation-2 count may be due already: a full one first)
    assert slack.collections[1] >= 1 and slack.collections[2] >= 1
    slack.after_cycle()
    clock.ns += 100_000_000  # the chain stopped: the next job gives collection back
    slack.submit(lambda: None, print)
    assert gc.isenabled()
    slack.after_cycle()  # cycling again: taken again
    assert not gc.isenabled()
    slack.detach()
    assert gc.isenabled()
    gc.disable()  # a process that runs without collection keeps it so
    other = CycleSlack(50_000_000, clock)
    other.attach(traj, [traj])
    other.detach()
    assert not gc.isenabled() and len(keep) >= 560


@pytest.mark.ros
def test_a_reconfigured_motor_keeps_its_diagnostics_in_the_slack_without_a_fault(ros_context,
                                                                                 spin):
    # A publication waiting in the slack when motor_node is cleaned up must not run on the
    # destroyed publisher (InvalidHandle: a fault, and the safe stop latched); the publisher
    # the next configure makes reports in the slack as the first did, until unchained.
    from orthowrist_ros.bringup.wrist_bringup import Suite
    from orthowrist_ros.runtime.direct_link import unchain
    from orthowrist_ros.runtime.spin import make_executor

    suite = Suite(ros_context, record=False, chain='direct', summary=False,
                  visualization=False)
    ex = make_executor(ros_context)
    for node in suite.nodes:
        ex.add_node(node)
    try:
        slack, motor = suite.links[0].slack, suite.motor
        assert spin(ex, lambda: slack.run >= 2, timeout=10.0)
        # From here on the slack reads a held clock, just after a cycle: a slot runs its job
        # however long the test takes (on the steady clock a slot more than half a tick after
        # the cycle runs nothing, and a loaded host made this loop spin for ever in CI).
        clock = _Clock()
        slack.clock_ns = clock
        slack.after_cycle()
        for _ in range(len(slack._jobs)):
            slack.slot()
        assert not slack._jobs
        motor.diagnostics.timer_callback()  # the motor's report waits for a slot
        assert len(slack._jobs) == 1
        assert motor.trigger_deactivate() and motor.trigger_cleanup()
        slack.slot()
        assert motor.faults == 0 and motor.safe_stop.trips == 0, motor.safe_stop.reason
        motor.trigger_configure()
        motor.trigger_activate()
        assert motor.diagnostics.slack is slack
        unchain(suite.links)
        suite.links = []
        assert motor.diagnostics.slack is None
        motor.trigger_deactivate()
        motor.trigger_cleanup()
        motor.trigger_configure()
        assert motor.diagnostics.slack is None
    finally:
        for node in suite.nodes:
            ex.remove_node(node)
        suite.destroy()
        ex.shutdown(timeout_sec=0.5)


def test_two_slacks_in_one_process_share_the_collector(small_gc):
    # Two direct chains (two suites) in one process: the second must collect in its slots
    # too (collection is off, by the first: not the process's choice), and the first one's
    # detach must not turn CPython's collection on under the second.
    gc = small_gc
    clock = _Clock()
    (first, t1), (second, t2) = [(CycleSlack(50_000_000, clock), _Node()) for _ in '12']
    first.attach(t1, [t1])
    second.attach(t2, [t2])
    assert not gc.isenabled()
    keep = [[k] for k in range(500)]
    second.after_cycle()
    second.slot()  # the first chain does not cycle (never spun, or stopped)
    assert sum(second.collections) == 1 and gc.get_count()[0] <= 50
    first.detach()
    assert not gc.isenabled()
    keep += [[k] for k in range(500)]
    second.after_cycle()
    second.slot()
    assert sum(second.collections) == 2
    second.detach()
    assert gc.isenabled() and len(keep) == 1000


def test_detach_unhooks_a_trajectory_without_diagnostics():
    # No step with a diagnostics publisher: detach still unhooks the cycle (it kept
    # after_tick, and a tick rate change then made a slot timer for a detached slack).
    slack, traj = CycleSlack(), type('Bare', (), {'after_tick': None})()
    slack.attach(traj, [traj])
    assert traj.after_tick == slack.after_cycle
    slack.detach()
    assert traj.after_tick is None


def test_detach_runs_what_waits_whatever_the_phase():
    # Slots skip when they come long after a cycle; detach must still run (and end) the queue.
    clock = _Clock()
    slack, traj = CycleSlack(50_000_000, clock), _Node()
    traj.tick_period_ns = 1_000_000
    slack.attach(traj, [traj])
    slack.after_cycle()
    slack._tick_ns = 1_000_000  # as after the slots were set on a real trajectory node
    ran = []
    slack.submit(lambda: ran.append(1), print)
    clock.ns += 5_000_000  # long after the cycle: a slot now skips
    slack.slot()
    assert ran == [] and slack.missed_slots == 1
    slack.detach()
    assert ran == [1]


def test_bringup_direct_draws_the_visualization_in_the_slack(ros_context, spin):
    # wrist_bringup composes visualization_node with the direct chain: its timer hands the
    # drawing to the chain's slack, which draws in a slot after a cycle; a drawing that
    # raises goes to the node's fault count, not the executor. Unchained: drawn by its timer.
    from rclpy.parameter import Parameter

    from orthowrist_ros.bringup.wrist_bringup import Suite
    from orthowrist_ros.runtime.direct_link import unchain
    from orthowrist_ros.runtime.spin import make_executor

    suite = Suite(ros_context, {'trajectory_node': [Parameter('trajectory', value='two'),
                                                    Parameter('autostart', value=True)]},
                  record=False, chain='direct', summary=False, visualization=True)
    viz = suite.visualization
    ex = make_executor(ros_context)
    for node in suite.nodes:
        ex.add_node(node)
    try:
        slack = suite.links[0].slack
        assert viz.cycle_slack is slack and viz in slack.steps
        in_slack, at_once = [], []
        draw = viz.draw

        def counted():
            draw()
        viz.draw = counted
        call, run_at_once = slack._call, slack._run_at_once
        # Every job the slack runs goes through _call: in a slot, or at once (before the first
        # cycle, the motor's holding states drawn).
        slack._call = lambda job, on_fault: (in_slack.append(job), call(job, on_fault))
        slack._run_at_once = lambda job, on_fault: (at_once.append(job),
                                                    run_at_once(job, on_fault))
        assert spin(ex, lambda: in_slack.count(counted) - at_once.count(counted) >= 5,
                    timeout=10.0)
        # A drawing that raises: counted and logged, the chain goes on.
        viz.draw = lambda: 1 / 0
        published = suite.trajectory.published
        viz._latest = (viz._latest[0][0] + 1, 0), viz._latest[1], viz._latest[2]
        assert spin(ex, lambda: viz.faults >= 1, timeout=10.0)
        assert spin(ex, lambda: suite.trajectory.published > published + 50, timeout=10.0)
        viz.draw = draw
        unchain(suite.links)
        suite.links = []
        assert viz.cycle_slack is None
        before = viz.published
        assert spin(ex, lambda: viz.published > before, timeout=10.0)  # by its own timer
    finally:
        for node in suite.nodes:
            ex.remove_node(node)
        suite.destroy()
        ex.shutdown(timeout_sec=0.5)


def test_slots_come_at_a_bad_phase_are_reset_not_made_anew():
    # The slots re-phase after a missed one: the one slot timer is reset at the new phase
    # (the EventsExecutor keeps every timer made on the clock; made anew at each re-phase,
    # a loaded run made hundreds and rclpy warned of them on stdout).
    clock = _Clock()
    made, destroyed = [], []

    class _Timer:
        def __init__(self, period):
            self.period, self.resets = period, 0

        def reset(self):
            self.resets += 1

    class _Traj(_Node):
        tick_period_ns, last_stamp_ns = 1_000_000, 0

        def clock_ns(self):
            return clock.ns

        def create_timer(self, period, callback):
            made.append(_Timer(period))
            return made[-1]

        def destroy_timer(self, timer):
            destroyed.append(timer)

    slack, traj = CycleSlack(50_000_000, clock), _Traj()
    slack.attach(traj, [traj])
    try:
        slack.after_cycle()
        assert len(made) == 1
        for k in range(1, 4):
            clock.ns += 5_000_000  # long after the cycle: the slot skips, asks for a re-phase
            slack.slot()
            traj.last_stamp_ns = clock.ns  # a cycle that ends early in its period
            slack.after_cycle()
            assert slack.missed_slots == k and made[0].resets == k
        assert len(made) == 1 and destroyed == []
        traj.tick_period_ns = 2_000_000  # a new tick rate: new slots
        slack.after_cycle()
        assert len(made) == 2 and destroyed == [made[0]]
    finally:
        slack.detach()


@pytest.mark.ros
def test_a_diagnostics_publication_in_the_slack_is_five_jobs_of_one_report(ros_context):
    # Each step a job of its own, one per slot when each takes a slot's budget; the report is
    # the one a direct publication makes (the node's statuses, the graph's, timing and model
    # where the node has them); a slack gone meanwhile lets the rest run at once.
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from diagnostic_msgs.msg import DiagnosticArray

    from orthowrist_ros.interface import OK
    from orthowrist_ros.runtime.diagnostics import DiagnosticsPublisher, status

    node = Node('staged_report', context=ros_context)
    clock = _Clock()
    try:
        def costly(name):
            def report(*_):
                clock.ns += SLOT_BUDGET_NS  # each step costs a slot's budget
                return status(f'staged_report: {name}', OK, 'fine', {})
            return report
        node.timing_report = costly('timing')
        node.model_sync = type('Sync', (), {'report': costly('model')})()
        publisher = DiagnosticsPublisher(node, 1.0, lambda now: [costly('own')()])
        graph = publisher.graph.statuses
        publisher.graph.statuses = lambda: (costly('graph')(), graph())[1]
        sent = []
        publisher.pub = type('Pub', (), {'publish': lambda self, data: sent.append(
            deserialize_message(data, DiagnosticArray))})()

        def names():
            return [s.name for s in sent[-1].status]
        publisher.publish()  # directly: all at once
        direct = names()
        assert direct == ['staged_report: own', 'staged_report: name', 'staged_report: timing',
                          'staged_report: model']
        slack = CycleSlack(50_000_000, clock)
        node.cycle_slack = slack
        slack.after_cycle()
        publisher.publish_soon()
        slots = 0
        while len(sent) < 2 and slots < 10:
            slack.after_cycle()
            slack.slot()
            slots += 1
        assert slots == 5 and names() == direct and slack.run == 5
        publisher.publish_soon()
        slack.after_cycle()
        slack.slot()  # the first step; then the slack goes: the rest now
        node.cycle_slack = None
        slack.after_cycle()
        slack.slot()
        assert len(sent) == 3 and names() == direct
        node.cycle_slack = slack = CycleSlack(50_000_000, clock)
        slack.after_cycle()
        publisher.publish_soon()
        slack.slot()  # the first step; then no slot comes (a chain cycling late)
        publisher.publish_soon()  # the next report due: the waiting one is sent at once
        assert len(sent) == 4 and names() == direct and len(slack._jobs) == 2
        slack.slot()  # the finished one's stale job does nothing; the new one starts
        assert len(sent) == 4 and slack.run == 3
    finally:
        node.destroy_node()
