"""The simulator node as a real process: clock, ground truth, images, commands, refusals."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from glory_msgs.msg import MotorCommand, TrackerStatus, WeightState
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

pytestmark = pytest.mark.slow

SIM = script_path('glory_sim', 'sim_node.py')
CMD_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
STEP = 0.06 / 200


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_real_time_mode_runs_the_sec61_roll(start_node, ros_node):
    odom = ros_node.collect(Odometry, '/glory/sim/odom', 100)
    clock = ros_node.collect(Clock, '/clock', 100)
    # Sec. 6.1 weights (shifted onto the travel, docs/dynamic_model.md), no camera, 5x real time.
    proc = start_node(
        SIM,
        params={
            'camera_rate': 0.0,
            'real_time_factor': 5.0,
            'initial_weights': [0.16, 0.21, 0.14, 0.08],
        },
    )
    proc.wait_log('simulator ready')
    # Whenever this reader matched (discovery takes seconds on a loaded machine), 2 s of
    # simulated time from its first message, and at least 3 s since the start.
    first = _t(odom.wait(1, 60)[0].header.stamp)
    wait_for(lambda: _t(odom.messages[-1].header.stamp) >= max(3.0, first + 2.0), 60)
    msgs = odom.messages
    stamps = np.array([_t(m.header.stamp) for m in msgs])
    assert np.all(np.diff(stamps) > 0), 'odometry stamps must increase'
    # One message per step (KEEP_LAST 10 may drop some when this reader falls behind).
    steps = np.diff(stamps) / 0.01
    assert np.allclose(steps, np.round(steps), atol=1e-6) and steps.min() >= 1 - 1e-6
    assert len(stamps) > 20
    p = msgs[-1].pose.pose.position
    assert p.z == 0.29
    # The free roll of Sec. 6.1 (it ends 0.50 m away, R times the initial tilt, after swinging
    # out to 0.65 m at 4 s): where the node's ball is at its stamp, the dynamic model itself
    # has it, step for step (no commands, no disturbances).
    from glory_sim.model import Model, make_params

    model = Model(make_params(), weight_positions=(0.16, 0.21, 0.14, 0.08))
    for _ in range(round(stamps[-1] / 0.01)):
        model.step()
    travelled = float(np.hypot(p.x, p.y))
    model_travelled = float(np.hypot(*model.position[:2]))  # (the node starts yawed 90 deg)
    assert travelled > 0.05 and abs(travelled - model_travelled) < 1e-6, (
        stamps[-1],
        travelled,
        model_travelled,
    )
    q = msgs[-1].pose.pose.orientation
    assert abs(q.w**2 + q.x**2 + q.y**2 + q.z**2 - 1.0) < 1e-9
    assert clock.messages and _t(clock.messages[-1].clock) >= 2.9


def test_commands_move_weights_and_bad_ones_are_refused(start_node, ros_node):
    weights = ros_node.collect(WeightState, '/glory/weights', 100)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 10)
    pub = ros_node.node.create_publisher(MotorCommand, '/glory/motor_cmd', CMD_QOS)
    proc = start_node(SIM, params={'lockstep': True, 'camera_rate': 0.0})
    proc.wait_log('simulator ready')
    wait_for(lambda: pub.get_subscription_count() > 0, 15)
    wait_for(lambda: len(weights) > 0, 15)
    start = np.array(weights.messages[-1].steps)
    sent = [
        [1, 1, 0, 0],
        [1, 1, 0, 0],
        [-1, 0, 0, 0],  # reversal 1 -> -1 in one step: refused, motors hold
        [0, 2, 0, 0],  # not a status: refused
        [0, 1, 0, -1],
        [0, 0, 0, -1],
    ]
    for seq, direction in enumerate(sent):
        msg = MotorCommand(seq=seq)
        msg.direction = np.array(direction, dtype=np.int8)
        pub.publish(msg)
    # The sim waits for each command (a publisher exists), so all six steps are taken.
    expected = start + np.array([2, 3, 0, -2])
    wait_for(lambda: np.array_equal(np.array(weights.messages[-1].steps), expected), 20)
    assert np.allclose(weights.messages[-1].position, expected * STEP, atol=1e-9)
    wait_for(lambda: 'refused motor command' in proc.log(), 10)
    assert proc.alive(), 'bad commands must not kill the simulator'

    def refused() -> int | None:
        for arr in reversed(diags.messages):
            for st in arr.status:
                if st.name == 'glory_sim: simulator':
                    return int({kv.key: kv.value for kv in st.values}['commands_refused'])
        return None

    wait_for(lambda: refused() == 2, 10)
    last = [st for st in diags.messages[-1].status if st.name == 'glory_sim: simulator'][0]
    assert last.level == DiagnosticStatus.WARN


def test_camera_frames_at_30_hz_paced_by_the_tracker_in_lockstep(start_node, ros_node):
    """The test plays the tracker: the sim publishes the next frame only after its status."""
    status_pub = ros_node.node.create_publisher(TrackerStatus, '/glory/tracker/status', 10)
    infos = ros_node.collect(CameraInfo, '/camera/camera_info', qos_profile_sensor_data)
    frames = []

    def on_image(img: Image) -> None:
        frames.append(img)
        status_pub.publish(TrackerStatus(header=img.header, state=TrackerStatus.LOST))

    reliable = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
    ros_node.node.create_subscription(Image, '/camera/image_raw', on_image, reliable)
    params = {
        'lockstep': True,
        'consumer_timeout': 5.0,
        'image_reliability': 'reliable',
        'expect_tracker': True,
    }
    proc = start_node(SIM, params=params)
    proc.wait_log('simulator ready')
    wait_for(lambda: len(frames) >= 20, 60)
    assert _t(frames[0].header.stamp) == 0.0, 'the first frame waits for the tracker'
    img = frames[-1]
    assert (img.width, img.height, img.encoding, img.step) == (800, 600, 'bgr8', 2400)
    assert img.header.frame_id == 'camera_optical_frame'
    frame = np.frombuffer(bytes(img.data), np.uint8).reshape(600, 800, 3)
    # The ball starts at the origin: a blue disc of the predicted size (radius ~ 54 px).
    blue = (frame[:, :, 0].astype(int) - frame[:, :, 2].astype(int)) > 60
    assert 3000 < blue.sum() < 12000
    # Paced by the acknowledgements, no frame is lost: each frame is the first step at or
    # after the next k / 30 s.
    stamps = np.array([_t(m.header.stamp) for m in frames])
    k = np.round(np.floor(stamps * 30.0 + 1e-6))
    assert np.all(np.diff(k) == 1), stamps
    lag = stamps - k / 30.0
    assert np.all((lag > -1e-6) & (lag < 0.01 - 1e-6)), stamps
    info = infos.wait(1)[-1]
    assert (info.width, info.height) == (800, 600)
    assert info.k[0] > 0 and len(info.p) == 12


# every parameter's wrong type and out-of-range value is refused in-process and a sample
# through the entry script (testing/test/test_node_params.py); here a name that is none
@pytest.mark.parametrize(('params', 'name'), [({'no_such_parameter': 1.0}, 'no_such_parameter')])
def test_bad_parameter_exits_with_one_clear_line(start_node, params, name):
    proc = start_node(SIM, params=params)
    wait_for(lambda: not proc.alive(), 30)
    assert proc.popen.returncode == 2
    lines = proc.log().strip().splitlines()
    assert len(lines) == 1 and name in lines[0], lines
    assert 'Traceback' not in proc.log()


def test_an_integer_for_a_float_parameter_is_accepted(start_node):
    proc = start_node(SIM, params={'camera_rate': 0, 'real_time_factor': 2, 'duration': 1})
    proc.wait_log('simulator ready', 30)
    assert proc.alive()


def _sim_status(diags) -> dict | None:
    for arr in reversed(diags.messages):
        for st in arr.status:
            if st.name == 'glory_sim: simulator':
                return {'level': st.level, **{kv.key: kv.value for kv in st.values}}
    return None


def _flood(pub, n: int, direction, stamp_s: float) -> None:
    for seq in range(n):
        msg = MotorCommand(seq=seq)
        msg.header.stamp.sec = int(stamp_s)
        msg.header.stamp.nanosec = max(1, int((stamp_s % 1.0) * 1e9))  # 0 0 = unstamped
        msg.direction = np.array(direction, dtype=np.int8)
        pub.publish(msg)


def test_queue_overflow_is_counted_and_warns(start_node, ros_node):
    """Issue 13 Sec. 4: beyond the queue's depth the oldest are dropped; WARN on /diagnostics."""
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 10)
    pub = ros_node.node.create_publisher(MotorCommand, '/glory/motor_cmd', CMD_QOS)
    # Lockstep for 0.2 s, then the simulator stops stepping: nothing takes from the queue.
    # Each of those steps waits for a command from our (silent) publisher: 50 ms, not 2 s.
    params = {
        'lockstep': True,
        'camera_rate': 0.0,
        'duration': 0.2,
        'command_queue': 20,
        'consumer_timeout': 0.05,
    }
    proc = start_node(SIM, params=params)
    proc.wait_log('simulator ready', 30)
    wait_for(lambda: pub.get_subscription_count() > 0, 30)
    wait_for(lambda: (_sim_status(diags) or {}).get('sim_time') == '0.200', 60)
    _flood(pub, 60, [0, 0, 1, 0], 0.0)

    def received():
        st = _sim_status(diags)
        return st if st and int(st['commands_received']) >= 60 else None

    st = wait_for(received, 30)
    assert int(st['commands_overflowed']) == 40
    assert st['level'] == DiagnosticStatus.WARN
    wait_for(lambda: 'motor commands dropped' in proc.log(), 10)
    assert proc.alive()


def test_stale_commands_are_dropped_not_executed_late(start_node, ros_node):
    """Issue 13 Sec. 4: a command stamped before its step is dropped and counted."""
    weights = ros_node.collect(WeightState, '/glory/weights', 100)
    clock = ros_node.collect(Clock, '/clock', 10)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 10)
    pub = ros_node.node.create_publisher(MotorCommand, '/glory/motor_cmd', CMD_QOS)
    proc = start_node(SIM, params={'camera_rate': 0.0})
    proc.wait_log('simulator ready', 30)
    wait_for(lambda: pub.get_subscription_count() > 0 and len(clock) and len(weights), 60)
    wait_for(lambda: _t(clock.messages[-1].clock) > 1.0, 60)
    start = np.array(weights.messages[-1].steps)
    _flood(pub, 10, [0, 0, 1, 0], 0.0)  # stamped at t = 0: a second too old
    wait_for(lambda: int((_sim_status(diags) or {}).get('commands_stale', 0)) == 10, 30)
    st = _sim_status(diags)
    assert st['level'] == DiagnosticStatus.WARN and int(st['commands_refused']) == 0
    assert np.array_equal(np.array(weights.messages[-1].steps), start), 'no stale step taken'
    # A current command (stamped with the simulator's clock, as the planner does) is applied.
    # stamped ahead: the /clock the test saw may be 0.05 s old when the command arrives on a
    # loaded machine (a future stamp is applied at the next step)
    _flood(pub, 1, [0, 0, 1, 0], _t(clock.messages[-1].clock) + 0.5)
    wait_for(lambda: weights.messages[-1].steps[2] == start[2] + 1, 30)
    assert proc.alive()


def test_sigint_shutdown_is_clean_every_time(start_node, ros_node):
    """Issue 13 Sec. 4: exit 0 and no traceback, stopped while stepping and rendering, in real
    time and in lockstep by turns (six runs; bench/bench_shutdown.py does many)."""
    clock = ros_node.collect(Clock, '/clock', 10)
    for i in range(6):
        lockstep = i % 2 == 1
        params = {'lockstep': lockstep, 'startup_delay': 0.0, 'real_time_factor': 4.0}
        clock.clear()
        proc = start_node(SIM, params=params, name=f'sim{i}')
        proc.wait_log('simulator ready', 60)
        wait_for(lambda: clock.messages and _t(clock.messages[-1].clock) > 0.1, 60)
        code = proc.stop(20.0)
        log = proc.log()
        assert code == 0, (i, code, log)
        assert 'Traceback' not in log and 'rror' not in log, (i, log)
