"""GoalIntake: where each goal is and how it ended, against a bookkeeping of every goal's fate.

Hypothesis drives random sequences of what trajectory_node does (goals arriving, ticks taking
them at node times that may jump back, queueing behind a stop or planning, plans finishing,
starts and stops dropping what waits); a plain dictionary of each goal's fate is the second
method the counters and places are checked against after every step.
"""

from hypothesis import given, settings, strategies as st

from orthowrist_ros.model.goal_intake import GoalIntake, REFUSED, REPLANNED, STARTED

INTERVAL = 20


def test_the_interval_holds_goals_and_a_clock_jump_back_does_not():
    goals = GoalIntake(INTERVAL)
    assert goals.take(0) is None  # nothing pending
    goals.offer((1.0, 0.0, 0.0))
    assert goals.take(100) == (1.0, 0.0, 0.0) and goals.goals_taken == 1
    goals.offer((2.0, 0.0, 0.0))
    assert goals.take(119) is None and goals.pending == (2.0, 0.0, 0.0)
    assert goals.take(120) == (2.0, 0.0, 0.0)
    goals.offer((3.0, 0.0, 0.0))
    assert goals.take(120 - 10 ** 9) == (3.0, 0.0, 0.0)  # the clock went back a second


def test_a_planning_ends_started_refused_or_replanned():
    goals = GoalIntake(INTERVAL)
    assert goals.finish(STARTED) is None and goals.goals_started == 0  # nothing planned
    goals.begin(None)  # its planning could not begin
    assert goals.goals_refused == 1 and goals.planning is None
    goals.begin('plan', (1.0, 0.0, 0.0))
    for k in range(1, 3):  # restarts of the same goal are counted in `replans`, nothing else
        assert goals.finish(REPLANNED) == 'plan' and goals.replans == k
        goals.begin('plan', (1.0, 0.0, 0.0), replan=True)
    assert goals.finish('done') == 'plan'  # no such end: forgotten, counted nowhere
    assert (goals.goals_started, goals.goals_refused, goals.superseded_plans) == (0, 1, 0)
    assert goals.replans == 2
    goals.begin('other', (0.0, 1.0, 0.0))  # a new goal: no restarts yet
    assert goals.replans == 0 and goals.finish(STARTED) == 'other'
    assert goals.goals_started == 1


_OPS = st.lists(st.tuples(st.sampled_from(['offer', 'take', 'finish', 'pop', 'drop',
                                           'begin_failed']),
                          st.integers(-50, 200), st.booleans()), max_size=60)


@settings(max_examples=300, deadline=None)
@given(ops=_OPS)
def test_every_goal_is_in_one_place_and_counted_once(ops):
    goals = GoalIntake(INTERVAL)
    fate = {}  # goal id -> pending, taken-queued, taken-planning, started, superseded-*
    now, next_id = 0, 0
    for op, dt, flag in ops:
        now += dt
        if op == 'offer':
            for k, where in fate.items():
                if where == 'pending':
                    fate[k] = 'superseded-pending'
            fate[next_id] = 'pending'
            goals.offer((float(next_id), 0.0, 0.0))
            next_id += 1
        elif op == 'take':
            v = goals.take(now)
            if v is None:
                continue
            k = int(v[0])
            assert fate[k] == 'pending'
            if flag:  # moving: queued behind the stop
                for j, where in fate.items():
                    if where == 'taken-queued':
                        fate[j] = 'superseded-queued'
                fate[k] = 'taken-queued'
                goals.queue(v)
            else:  # idle or holding: planned a step per tick
                for j, where in fate.items():
                    if where == 'taken-planning':
                        fate[j] = 'superseded-planning'
                fate[k] = 'taken-planning'
                goals.begin(k, v)  # the plan itself is opaque to the intake
        elif op == 'finish':  # the planning passed (flag) or was refused
            plan = goals.finish(STARTED if flag else REFUSED)
            planning = [k for k, where in fate.items() if where == 'taken-planning']
            assert (plan is None) == (not planning)
            if plan is not None:
                assert planning == [plan]
                fate[plan] = 'started' if flag else 'refused'
        elif op == 'begin_failed':  # a taken goal whose planning could not even begin
            v = goals.take(now)
            if v is None:
                continue
            for j, where in fate.items():
                if where == 'taken-planning':
                    fate[j] = 'superseded-planning'
            fate[int(v[0])] = 'refused'
            goals.begin(None)
        elif op == 'pop':
            v = goals.pop_queued()
            queued = [k for k, where in fate.items() if where == 'taken-queued']
            assert (v is None) == (not queued)
            if v is not None:
                assert queued == [int(v[0])]
                fate[int(v[0])] = 'popped'  # the node begins its planning (not modelled)
        else:  # a ~/start or ~/stop
            goals.drop()
            for k, where in fate.items():
                if where in ('pending', 'taken-queued', 'taken-planning'):
                    fate[k] = 'superseded-' + where.split('-')[-1]
        places = list(fate.values())
        assert places.count('pending') <= 1 and places.count('taken-queued') <= 1
        assert places.count('taken-planning') <= 1
        assert (goals.pending is not None) == ('pending' in places)
        assert (goals.queued is not None) == ('taken-queued' in places)
        assert (goals.planning is not None) == ('taken-planning' in places)
        # The goal being planned goes with its plan (trajectory_node plans it again after a
        # parameter change).
        assert goals.planning_goal == (None if goals.planning is None
                                       else (float(goals.planning), 0.0, 0.0))
        assert goals.superseded_goals == (places.count('superseded-pending')
                                          + places.count('superseded-queued'))
        assert goals.superseded_plans == places.count('superseded-planning')
        assert goals.goals_started == places.count('started')
        assert goals.goals_refused == places.count('refused')
        taken = [p for p in places if p not in ('pending', 'superseded-pending')]
        assert goals.goals_taken == len(taken)
        assert goals.goals_taken + places.count('superseded-pending') + (
            goals.pending is not None) == next_id  # every goal offered is somewhere
