"""The model set (model/model_set.py), without ROS: names, peers, differences, digest, follow.

What a peer's change asks a node to apply, the bound on following, and the `<node>: model`
status of a node's view: OK with the digest while its peers hold the same, ERROR naming the
parameter, the peer and both values when one differs (after the settling time) or a change
was refused (at once).
"""

import hashlib
import heapq
import json

import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.interface import ERROR, OK
from orthowrist_ros.model.model_set import (
    differences, digest, echoes, FOLLOW_LIMIT, FOLLOW_WINDOW_S, FollowGuard, format_value,
    FRICTION_NAMES, is_model_parameter, is_peer, MODEL_NAMES, MODEL_NODES, model_values,
    ModelView, refusal, RETURN_LIMIT, RETURN_WINDOW_S, SETTLE_S, split_name, to_follow,
    unfollowed, WRIST_NAMES)
from orthowrist_ros.model.parameters import default_parameters, PARAMETERS

DEFAULTS = default_parameters().to_flat()
MOTOR = dict(DEFAULTS, **{'friction.viscous': 0.05, 'friction.coulomb': 0.3,
                          'friction.smoothing_speed': 0.01, 'plant.payload.mass': 0.5,
                          'kp': 400.0, 'friction_compensation': True})


def test_the_model_set_is_the_wrist_table_and_the_friction_compensation_never_the_plant():
    assert set(WRIST_NAMES) == {spec.name for spec in PARAMETERS}
    assert MODEL_NAMES == set(WRIST_NAMES) | set(FRICTION_NAMES)
    assert all(is_model_parameter(n) for n in MODEL_NAMES)
    for name in ('plant.payload.mass', 'plant.friction.viscous', 'plant.mass_scale', 'kp',
                 'friction_compensation', 'rms_window', 'use_sim_time', 'tool'):
        assert not is_model_parameter(name), name
    # motor_node's own values: the model ones in the table's order, the rest left out.
    values = model_values(MOTOR)
    assert list(values) == list(WRIST_NAMES) + list(FRICTION_NAMES)
    assert 'plant.payload.mass' not in values and 'kp' not in values


def test_peers_are_the_model_nodes_of_the_same_namespace_but_the_node_itself():
    assert split_name('/dynamics_node') == ('/', 'dynamics_node')
    assert split_name('/left/arm/motor_node') == ('/left/arm', 'motor_node')
    for name in MODEL_NODES:
        assert is_peer('/ik_node', f'/{name}') == (name != 'ik_node')
        assert is_peer('/left/ik_node', f'/left/{name}') == (name != 'ik_node')
        assert not is_peer('/ik_node', f'/left/{name}')
        assert not is_peer('/left/ik_node', f'/{name}')
    for other in ('/identifier_node', '/recorder', '/player', '/wrist_bringup', '/peer'):
        assert not is_peer('/ik_node', other)
    # A node of another name holds the set too and follows the model nodes.
    assert is_peer('/dyn2', '/dynamics_node') and not is_peer('/dynamics_node', '/dyn2')


def test_differences_name_each_model_parameter_both_hold_with_both_values_in_order():
    peer = dict(DEFAULTS, **{'tool.length': 0.25, 'gravity': (0.0, 0.0, -9.8)})
    assert differences(DEFAULTS, peer) == [('gravity', [0.0, 0.0, -9.81], [0.0, 0.0, -9.8]),
                                           ('tool.length', 0.15, 0.25)]
    assert differences(DEFAULTS, dict(DEFAULTS)) == []
    # Names only one holds (motor_node's friction, the plant) are no difference; nor an int
    # for the same float, a tuple for the same list.
    motor = dict(MOTOR, **{'plant.payload.mass': 2.0, 'friction.viscous': 0.5})
    assert differences(DEFAULTS, motor) == []
    assert differences(MOTOR, dict(MOTOR, **{'plant.payload.mass': 2.0})) == []
    assert differences({'actuators.max_torque': 74}, {'actuators.max_torque': 74.0}) == []
    assert differences({'gravity': (0, 0, -9.81)}, {'gravity': [0.0, 0.0, -9.81]}) == []


def test_the_digest_is_the_sha256_of_the_wrist_values_and_tells_each_change_apart():
    # The documented form, written out again: [[name, value], ...] in the table's order.
    items = [[n, DEFAULTS[n]] for n in WRIST_NAMES]
    text = json.dumps(items, separators=(',', ':'))
    assert digest(DEFAULTS) == hashlib.sha256(text.encode()).hexdigest()[:8]
    assert digest(dict(reversed(list(DEFAULTS.items())))) == digest(DEFAULTS)
    # motor_node's friction and plant (only it holds them) leave the digest the others show.
    assert digest(MOTOR) == digest(DEFAULTS)
    changed = set()
    for name in WRIST_NAMES:
        value = DEFAULTS[name]
        other = [x + 1e-9 for x in value] if isinstance(value, list) else value + 1e-9
        changed.add(digest(dict(DEFAULTS, **{name: other})))
    assert len(changed) == len(WRIST_NAMES) and digest(DEFAULTS) not in changed


def test_a_peer_change_asks_for_what_differs_and_is_declared_here_only():
    own = model_values(DEFAULTS)
    assert to_follow(own, {'tool.length': 0.25}) == {'tool.length': 0.25}
    # The node's own change coming back from a peer that followed it: nothing (no echo).
    assert to_follow(own, {'tool.length': 0.15}) == {}
    # The gate's atomic set: those that differ, as one.
    asked = {'terminal.mass': 1.2, 'terminal.com': [0.0, 0.0, -0.05], 'distal.mass': 0.8}
    assert to_follow(own, asked) == {'terminal.mass': 1.2, 'distal.mass': 0.8}
    # friction.* is motor_node's: a node that does not declare it is not asked; plant.*,
    # a node's own settings: never.
    assert to_follow(own, {'friction.viscous': 0.1}) == {}
    assert to_follow(model_values(MOTOR), {'friction.viscous': 0.1}) == {'friction.viscous': 0.1}
    assert to_follow(MOTOR, {'plant.payload.mass': 1.0, 'kp': 100.0}) == {}


def test_following_one_parameter_is_bounded_in_a_window():
    guard = FollowGuard(limit=3, window=1.0)
    assert [guard.blocked({'tool.length': 0.2 + 0.01 * k}, 0.1 * k) for k in range(3)] == \
        [{}, {}, {}]
    assert guard.blocked({'tool.length': 0.3, 'gravity': [0, 0, -9.8]}, 0.3) == {
        'tool.length': 'followed 3 times within 1 s'}
    assert guard.blocked({'gravity': [0, 0, -9.8]}, 0.3) == {}  # each name its own count
    assert guard.blocked({'tool.length': 0.4}, 1.05) == {}  # the first left the window
    assert guard.blocked({'tool.length': 0.5}, 1.06) == {
        'tool.length': 'followed 3 times within 1 s'}
    # The defaults let the gate through (at most ten sets a second, new values each).
    assert FOLLOW_LIMIT / FOLLOW_WINDOW_S > 10.0
    default = FollowGuard()
    for k in range(100):
        assert not default.blocked({'terminal.mass': 1.0 + 0.001 * k}, 0.1 * k)
        default.held('terminal.mass', 1.0 + 0.001 * k, 0.1 * k)


def test_following_back_to_a_value_held_is_bounded_however_slow():
    # Two peers set 0.2 and 0.3 at once: a node follows one, then the other, and back.
    guard = FollowGuard()
    guard.held('tool.length', 0.15, 0.0)
    guard.held('tool.length', 0.2, 0.0)  # its own set
    t = 0.0
    follows = 0
    for value in [0.3, 0.2, 0.3, 0.2, 0.3, 0.2]:
        t += 2.0  # slower than the rate bound sees
        if guard.blocked({'tool.length': value}, t):
            break
        guard.held('tool.length', value, t)
        follows += 1
    assert follows == 1 + RETURN_LIMIT
    why = guard.blocked({'tool.length': 0.3 if value == 0.2 else 0.2}, t)['tool.length']
    assert why == f'back to a value held within 10 s for the {RETURN_LIMIT + 1}. time'
    # A rollback (back to the configured values once) passes; so does the same much later.
    rollback = FollowGuard()
    rollback.held('terminal.mass', 0.9, 0.0)
    assert not rollback.blocked({'terminal.mass': 1.2}, 1.0)
    rollback.held('terminal.mass', 1.2, 1.0)
    assert not rollback.blocked({'terminal.mass': 0.9}, 2.0)
    rollback.held('terminal.mass', 0.9, 2.0)
    later = FollowGuard(returns=0)
    later.held('tool.length', 0.15, 0.0)
    later.held('tool.length', 0.25, 1.0)
    assert later.blocked({'tool.length': 0.15}, 5.0)
    assert not later.blocked({'tool.length': 0.15}, 1.0 + RETURN_WINDOW_S)


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 5), st.lists(st.floats(0.0, 0.5), min_size=1, max_size=30),
       st.lists(st.floats(0.1, 0.3), min_size=5, max_size=5))
def test_peers_set_to_different_values_at_once_stop_following_each_other(n, delays, starts):
    # n nodes each set their own tool.length at once; each change of a node reaches every
    # other after a delay [s] the strategy picks (any order, any interleaving). Each node
    # follows what differs (to_follow) unless its guard blocks it: the exchange ends, every
    # node following at most once per other value and RETURN_LIMIT times back.
    values = [starts[i] + i for i in range(n)]
    guards = [FollowGuard() for _ in range(n)]
    for i in range(n):
        guards[i].held('tool.length', values[i], 0.0)
    events, sent = [], [0]

    def change(node: int, value: float, now: float) -> None:
        for other in range(n):
            if other != node:
                heapq.heappush(events, (now + delays[sent[0] % len(delays)] + 1e-6, sent[0],
                                        other, value))
                sent[0] += 1
    for i in range(n):
        change(i, values[i], 0.0)
    follows = [0] * n
    while events and sent[0] < 10_000:
        now, _, node, value = heapq.heappop(events)
        asked = to_follow({'tool.length': values[node]}, {'tool.length': value})
        if not asked or guards[node].blocked(asked, now):
            continue
        values[node] = value
        guards[node].held('tool.length', value, now)
        follows[node] += 1
        change(node, value, now)
    assert not events  # ended
    assert max(follows) <= n - 1 + RETURN_LIMIT


def _view():
    return ModelView(model_values(DEFAULTS))


def test_alone_or_agreeing_the_status_is_ok_with_the_digest():
    view = _view()
    level, text, values = view.status(0.0)
    assert (level, text) == (OK, f'model {digest(DEFAULTS)}, no peer seen')
    view.hear('/dynamics_node', DEFAULTS, 0.0, whole=True)
    view.hear('/motor_node', MOTOR, 0.0, whole=True)
    level, text, values = view.status(0.0)
    assert level == OK
    assert text == f'model {digest(DEFAULTS)}, as on /dynamics_node, /motor_node'
    assert values['digest'] == digest(DEFAULTS) and values['peers'] == 2
    assert values['differing'] == ''


def test_a_peer_that_differs_is_an_error_naming_the_parameter_and_both_values():
    view = _view()
    # First heard with another tool.length (its start values): an error at once.
    view.hear('/visualization_node', dict(DEFAULTS, **{'tool.length': 0.25}), 10.0, whole=True)
    level, text, values = view.status(10.0)
    assert level == ERROR
    assert text == 'differs from /visualization_node: tool.length 0.25 (here 0.15)'
    assert values['differing'] == '/visualization_node: tool.length'
    # A peer heard of before changes: it may be ahead of this node's following (the event on
    # its way), a disagreement only once settled.
    view.hear('/dynamics_node', DEFAULTS, 10.0, whole=True)
    view.hear('/dynamics_node', {'actuators.max_torque': 50.0}, 11.0)
    level, text, _ = view.status(11.0 + 0.5 * SETTLE_S)
    assert '/dynamics_node following a change' not in text  # the other one is an error
    assert 'differs from /dynamics_node' not in text
    assert 'differs from /dynamics_node: actuators.max_torque 50.0 (here 74.0)' in \
        view.status(11.0 + SETTLE_S)[1]
    # More than three names: the first three, and how many more.
    many = dict(DEFAULTS, **{'tool.length': 0.25, 'gravity': [0.0, 0.0, -9.8],
                             'terminal.mass': 1.0, 'distal.mass': 1.5})
    view.hear('/ik_node', many, 10.0, whole=True)
    text = view.status(20.0)[1]
    assert ('differs from /ik_node: gravity [0.0, 0.0, -9.8] (here [0.0, 0.0, -9.81]), '
            'terminal.mass 1.0 (here 0.9), distal.mass 1.5 (here 1.0) and 1 more') in text
    # The peer takes the node's values again: OK.
    view.hear('/visualization_node', DEFAULTS, 30.0, whole=True)
    view.hear('/ik_node', DEFAULTS, 30.0, whole=True)
    view.hear('/dynamics_node', {'actuators.max_torque': 74.0}, 30.0)
    assert view.status(30.0)[0] == OK


def test_a_refused_change_is_an_error_at_once_until_the_values_agree():
    view = _view()
    view.hear('/dynamics_node', DEFAULTS, 0.0, whole=True)
    view.hear('/dynamics_node', {'actuators.inertia_at_joint': 0.0001}, 5.0)
    view.refuse(refusal('/dynamics_node', {'actuators.inertia_at_joint': 0.0001}, view.own,
                        'actuators.inertia_at_joint: too small'))
    level, text, values = view.status(5.0)
    assert level == ERROR and values['refused'] == 1
    assert text.startswith("refused /dynamics_node's actuators.inertia_at_joint = 0.0001 "
                           '(here 0.00262): actuators.inertia_at_joint: too small')
    assert 'differs from /dynamics_node: actuators.inertia_at_joint 0.0001 (here 0.00262)' \
        in text
    # The peer is set back: the refusal is over.
    view.hear('/dynamics_node', {'actuators.inertia_at_joint': 0.00262}, 6.0)
    assert view.status(6.0)[0] == OK and not view.refused


def test_an_own_change_the_peers_follow_settles_to_ok_and_a_peer_gone_is_forgotten():
    view = _view()
    view.hear('/ik_node', DEFAULTS, 0.0, whole=True)
    view.set_own(dict(DEFAULTS, **{'actuators.max_torque': 50.0}), 100.0)
    assert view.status(100.0)[0] == OK  # the peer is following
    assert view.status(100.0 + SETTLE_S)[0] == ERROR  # it did not
    view.hear('/ik_node', {'actuators.max_torque': 50.0}, 100.2)
    level, text, _ = view.status(100.0 + SETTLE_S)
    assert level == OK and text.endswith('as on /ik_node')
    view.forget('/ik_node')
    assert view.status(200.0)[1].endswith('no peer seen')


@pytest.mark.parametrize('value, text', [(0.25, '0.25'), (74.0, '74.0'), (True, 'True'),
                                         ((0, 0, -9.81), '[0.0, 0.0, -9.81]')])
def test_values_are_shown_as_their_shortest_repr(value, text):
    assert format_value(value) == text


def test_a_peers_late_follow_of_an_earlier_own_set_is_an_echo_a_set_back_is_not():
    guard = FollowGuard()
    for t, value in enumerate((0.15, 0.2, 0.25)):  # start, then two sets of this node's
        guard.held('tool.length', value, float(t))
    own = {'tool.length': 0.25}
    # The peer still held the start value: its change to 0.2 follows the earlier set.
    assert echoes(own, {'tool.length': 0.15}, {'tool.length': 0.2}, guard, 3.0) == [
        'tool.length']
    # It held the present value and then changed back (a rollback, a user's set): no echo;
    # nor a value never held here, nor a peer never heard of.
    assert echoes(own, {'tool.length': 0.25}, {'tool.length': 0.2}, guard, 3.0) == []
    assert echoes(own, {'tool.length': 0.15}, {'tool.length': 0.3}, guard, 3.0) == []
    assert echoes(own, None, {'tool.length': 0.2}, guard, 3.0) == []
    # Out of the guard's memory, an old value is a new one again.
    assert echoes(own, {'tool.length': 0.15}, {'tool.length': 0.2}, guard,
                  2.0 + RETURN_WINDOW_S) == []


def test_unfollowed_names_each_peer_that_does_not_hold_what_was_set_and_only_what_it_holds():
    sent = {'terminal.mass': 1.2, 'terminal.inertia': [1.0, 2.0, 3.0, 0.0, 0.0, 0.0]}
    peers = {'/ik_node': {'terminal.mass': 1.2, 'terminal.inertia': [1, 2, 3, 0, 0, 0]},
             '/motor_node': {'terminal.mass': 1,
                             'terminal.inertia': [1.0, 2.0, 3.0, 0.0, 0.0, 0.0]},
             '/visualization_node': {'terminal.inertia': [1.0, 2.0, 3.5, 0.0, 0.0, 0.0]},
             '/trajectory_node': {}}
    # Integers and floats alike (a parameter file's 1 for 1.0); a name not held not judged.
    assert unfollowed(sent, peers) == {'/motor_node': ['terminal.mass'],
                                       '/visualization_node': ['terminal.inertia']}
    assert unfollowed(sent, {}) == {} and unfollowed({}, peers) == {}
