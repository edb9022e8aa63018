"""Process real-time set-up: option parsing and validation, pinning, helper threads."""

import os
import signal
import subprocess
import sys
import threading

import pytest

from orthowrist_ros.runtime import realtime as rt


def test_parse_cpus():
    assert rt.parse_cpus('') == ()
    assert rt.parse_cpus('1') == (1,)
    assert rt.parse_cpus('0-2, 1') == (0, 1, 2)
    for bad, part in (('x', "'x'"), ('1,a-2', "'a-2'"), ('3-1', "'3-1'"), ('-1', "'-1'")):
        with pytest.raises(ValueError, match=part):
            rt.parse_cpus(bad)


def test_options_name_what_is_wrong():
    allowed = sorted(os.sched_getaffinity(0))
    assert rt.RealtimeOptions().reason() is None
    assert not rt.RealtimeOptions().active
    assert rt.RealtimeOptions((allowed[0],), True, 50).reason() is None
    assert 'CPU [4096] not among the CPUs' in rt.RealtimeOptions((4096,)).reason()
    reason = rt.RealtimeOptions(helper_priority=100).reason()
    assert 'not 0 (off) or a SCHED_FIFO priority' in reason
    env = {'ORTHOWRIST_CPUS': str(allowed[-1]), 'ORTHOWRIST_BUSY_POLL': '1',
           'ORTHOWRIST_HELPER_PRIORITY': '20'}
    assert rt.RealtimeOptions.from_environ(env) == rt.RealtimeOptions((allowed[-1],), True, 20)
    assert rt.RealtimeOptions.from_environ({}) == rt.RealtimeOptions()
    for key, value, text in (('ORTHOWRIST_BUSY_POLL', 'yes', 'ORTHOWRIST_BUSY_POLL'),
                             ('ORTHOWRIST_HELPER_PRIORITY', 'high', 'ORTHOWRIST_HELPER_PRIORITY'),
                             ('ORTHOWRIST_CPUS', '1-x', "'1-x'")):
        with pytest.raises(ValueError, match=text):
            rt.RealtimeOptions.from_environ({key: value})


_CHILD = r'''
import os, sys, threading, time, json
from orthowrist_ros.runtime import realtime as rt
cpu = int(sys.argv[1])
stop = threading.Event()
helper = threading.Thread(target=stop.wait)
helper.start()
setup = rt.RealtimeSetup(rt.RealtimeOptions((cpu,), True, int(sys.argv[2])), settle=0.0)
setup.start(0.0)
late = threading.Thread(target=stop.wait)  # started after the pinning: inherits it
late.start()
try:
    setup.tick(1.0)
    error = None
except rt.RealtimeRefused as exc:
    error = str(exc)
main = threading.get_native_id()
out = {'error': error, 'pinned': setup.pinned, 'raised': setup.raised,
       'timeout': setup.timeout, 'threads': {}}
for t in (helper, late):
    out['threads'][t.native_id] = [sorted(os.sched_getaffinity(t.native_id)),
                                   os.sched_getscheduler(t.native_id)]
out['main'] = [sorted(os.sched_getaffinity(main)), os.sched_getscheduler(main)]
setup.stop()
out['after'] = [[sorted(os.sched_getaffinity(t.native_id)), os.sched_getscheduler(t.native_id)]
                for t in (helper, late)]
stop.set()
print(json.dumps(out))
'''


def test_setup_pins_every_thread_and_raises_the_helpers():
    # In a child process, so this test process keeps its own affinity and scheduling.
    import json
    cpu = sorted(os.sched_getaffinity(0))[-1]
    r = subprocess.run([sys.executable, '-c', _CHILD, str(cpu), '10'], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['timeout'] == 0.0 and out['pinned'] >= 2
    assert out['main'] == [[cpu], os.SCHED_OTHER]  # the executor's thread stays as it was
    if out['error'] is not None:
        assert 'not permitted' in out['error'] and 'CAP_SYS_NICE' in out['error']
        pytest.skip(f'SCHED_FIFO not permitted here: {out["error"]}')
    assert out['raised'] >= 2
    for affinity, policy in out['threads'].values():
        assert affinity == [cpu] and policy == os.SCHED_FIFO
    allowed = sorted(os.sched_getaffinity(0))
    assert out['after'] == [[allowed, os.SCHED_OTHER]] * 2  # stop() undid it all


def test_tick_raises_only_when_due():
    setup = rt.RealtimeSetup(rt.RealtimeOptions(helper_priority=10), settle=0.5, every=2.0)
    calls = []
    original = rt.raise_helper_threads
    rt.raise_helper_threads = lambda priority, keep: calls.append((priority, keep)) or 1
    try:
        setup.start(100.0)
        for now in (100.0, 100.4, 100.5, 101.0, 102.4, 102.5, 104.6):
            setup.tick(now)
    finally:
        rt.raise_helper_threads = original
    assert [p for p, _ in calls] == [10, 10, 10]  # at 100.5, 102.5, 104.6
    assert setup.raised == 3 and setup.timeout == 0.01
    assert calls[0][1] == threading.get_native_id()


def test_timer_slack_is_per_thread():
    result = {}

    def body():
        result['old'] = rt.set_timer_slack(1)
        result['now'] = rt.set_timer_slack(result['old'])
    t = threading.Thread(target=body)
    t.start()
    t.join(10.0)
    assert result['now'] == 1 and result['old'] > 0


_UNPRIVILEGED = r'''
import os, resource, threading
from orthowrist_ros.runtime import realtime as rt
resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
os.setgid(65534)
os.setuid(65534)  # nobody: no CAP_SYS_NICE, and no real-time priority allowed
stop = threading.Event()
threading.Thread(target=stop.wait).start()
setup = rt.RealtimeSetup(rt.RealtimeOptions(helper_priority=10), settle=0.0)
setup.start(0.0)
try:
    setup.tick(1.0)
    print('raised')
except rt.RealtimeRefused as exc:
    print(exc)
stop.set()
'''


def test_helper_priority_refused_without_the_privilege():
    if os.geteuid() != 0:
        pytest.skip('needs root to drop to an unprivileged user')
    r = subprocess.run([sys.executable, '-c', _UNPRIVILEGED], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert 'helper threads at SCHED_FIFO 10: not permitted' in r.stdout
    assert 'CAP_SYS_NICE or RLIMIT_RTPRIO >= 10' in r.stdout


def test_node_executable_reads_the_environment(domain_id):
    # $ORTHOWRIST_CPUS / $ORTHOWRIST_BUSY_POLL in a node process; a bad value refused, status 2.
    from pathlib import Path
    exe = str(Path(sys.executable).parent / 'ik_node')
    cpu = sorted(os.sched_getaffinity(0))[-1]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    bad = subprocess.run([exe], env=dict(env, ORTHOWRIST_CPUS='one'), capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "CPU list 'one'" in bad.stdout + bad.stderr
    p = subprocess.Popen([exe], env=dict(env, ORTHOWRIST_CPUS=str(cpu), ORTHOWRIST_BUSY_POLL='1'),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        def spinning():
            # spin_nodes' handlers are in (SIGHUP caught: before, it is default, then ignored),
            # so the pinning seen is the set-up's, not an affinity the process inherited (the
            # test itself pinned to that one CPU), and a SIGINT now ends the spin.
            with open(f'/proc/{p.pid}/status') as status:
                caught = next(int(line.split()[1], 16) for line in status
                              if line.startswith('SigCgt:'))
            return bool(caught >> (signal.SIGHUP - 1) & 1)

        def pinned():
            tasks = os.listdir(f'/proc/{p.pid}/task')
            return len(tasks) > 3 and spinning() and all(
                os.sched_getaffinity(int(t)) == {cpu} for t in tasks)
        deadline = 30.0
        import time
        start = time.monotonic()
        while not pinned() and time.monotonic() - start < deadline and p.poll() is None:
            time.sleep(0.05)
        assert pinned(), 'the node did not pin its threads'
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=20) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)


def test_lowest_priority_puts_only_the_calling_thread_at_the_bottom():
    got = {}

    def worker():
        got['which'] = rt.lowest_priority()
        tid = threading.get_native_id()
        got['policy'] = os.sched_getscheduler(tid)
        got['nice'] = os.getpriority(os.PRIO_PROCESS, tid)
    before = os.sched_getscheduler(0)
    thread = threading.Thread(target=worker)
    thread.start()
    thread.join(10.0)
    assert got['which'] in ('SCHED_IDLE', 'nice 19')
    if got['which'] == 'SCHED_IDLE':
        assert got['policy'] == os.SCHED_IDLE
    else:
        assert got['nice'] == 19
    assert os.sched_getscheduler(0) == before  # the caller's thread (here: main) unchanged
