"""The live view's pure parts, without ROS processes: client goals, the camera feed, the server
options, the SDK log counter, the phase table (test_viewer.py runs the node itself)."""

from __future__ import annotations

import json
import logging
import math
import threading
from types import SimpleNamespace

import cv2
from glory_bringup.planner_phase import PlannerPhase, phase_name
from glory_bringup.view.camera_feed import CameraFeed, CameraFeedSettings
from glory_bringup.view.client_goal import (
    GOAL_MATCH_TIMEOUT_S,
    ClientGoal,
    ClientGoalGate,
    GoalGateIO,
    GoalRefusedError,
    check_goal,
    goal_from_json,
    goal_from_pose,
    to_pose_stamped,
)
from glory_bringup.view.foxglove_server import (
    OutboxFullCounter,
    ViewerServerOptions,
    is_loopback,
    relay_trigger,
)
from glory_common.params import ParamError
from glory_msgs.msg import PlannerStatus
import numpy as np
import pytest


def _goal_json(**pose) -> bytes:
    return json.dumps({'header': {'frame_id': 'map'}, 'pose': pose}).encode()


# ----------------------------------------------------------------------------- client goals


def test_goal_from_json_reads_a_pose_stamped():
    data = json.dumps(
        {
            'header': {'frame_id': 'odom', 'stamp': {'sec': 12, 'nsec': 5}},
            'pose': {'position': {'x': 1.25, 'y': -2}, 'orientation': {'z': 1.0, 'w': 0}},
        }
    ).encode()
    goal = goal_from_json(data)
    assert goal == ClientGoal('odom', 12_000_000_005, (1.25, -2.0, 0.0), (0.0, 0.0, 1.0, 0.0))


@pytest.mark.parametrize(
    ('data', 'why'),
    [
        (b'{not json', 'not JSON'),
        (b'[1, 2]', 'no "pose" object'),
        (_goal_json(position={'x': None, 'y': 0}), 'x = None is not a number'),
        (_goal_json(position={'x': True, 'y': 0}), 'x = True is not a number'),
        (_goal_json(position={'x': '1', 'y': 0}), "x = '1' is not a number"),
        (
            json.dumps({'header': {'stamp': {'sec': 2**40}}, 'pose': {}}).encode(),
            'does not fit builtin_interfaces/Time',
        ),
    ],
)
def test_goal_from_json_refuses_what_is_no_pose(data, why):
    with pytest.raises(GoalRefusedError, match=why):
        goal_from_json(data)


def test_non_finite_goal_is_refused():
    goal = goal_from_json(b'{"pose": {"position": {"x": NaN, "y": 1}}}')
    assert math.isnan(goal.position[0])
    with pytest.raises(GoalRefusedError, match='not finite'):
        check_goal(goal)
    check_goal(ClientGoal('map', 0, (1.0, 2.0, 0.0)))


def test_pose_stamped_round_trip():
    goal = ClientGoal('map', 3_000_000_007, (0.5, -0.25, 0.0), (0.0, 0.0, 0.6, 0.8))
    msg = to_pose_stamped(goal)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 7)
    assert goal_from_pose(msg) == goal


class FakeWorld:
    """The gate's I/O: a fake clock and subscriber count, and everything it said."""

    def __init__(self, subscribers: int = 1) -> None:
        self.t = 100.0
        self.subs = subscribers
        self.subs_after: float | None = None  # the planner appears at this time
        self.published: list[ClientGoal] = []
        self.told: list[tuple[str, str]] = []
        self.infos: list[str] = []
        self.warns: list[str] = []

    def sleep(self, dt: float) -> None:
        self.t += dt
        if self.subs_after is not None and self.t >= self.subs_after:
            self.subs = 1

    def io(self, decode_cdr=None) -> GoalGateIO:
        return GoalGateIO(
            decode_cdr=decode_cdr or (lambda data: goal_from_json(data)),
            subscribers=lambda: self.subs,
            publish=self.published.append,
            now_ns=lambda: 42_000_000_000,
            tell_clients=lambda text, key: self.told.append((text, key)),
            info=self.infos.append,
            warn=self.warns.append,
            warn_throttled=self.warns.append,
            monotonic=lambda: self.t,
            sleep=self.sleep,
        )


def test_gate_allows_only_the_goal_topic():
    world = FakeWorld()
    gate = ClientGoalGate('/goal_pose', world.io())
    assert not gate.advertise(1, 5, '/glory/motor_cmd', 'glory_msgs/msg/MotorCommand', 'json')
    assert not gate.advertise(1, 6, '/goal_pose', 'geometry_msgs/msg/Pose', 'json')
    assert not gate.advertise(1, 7, '/goal_pose', 'geometry_msgs/msg/PoseStamped', 'protobuf')
    assert gate.advertise(1, 8, '/goal_pose', 'geometry_msgs/msg/PoseStamped', 'json')
    assert gate.snapshot()['publish_refused'] == 3
    assert [key for _, key in world.told] == ['refused-(1, 5)', 'refused-(1, 6)', 'refused-(1, 7)']
    assert '/glory/motor_cmd' in world.told[0][0] and 'only /goal_pose' in world.told[0][0]
    # a message on a refused channel goes nowhere
    assert gate.message(1, 5, b'{}') is None
    assert gate.snapshot()['publish_refused'] == 4 and not world.published


def test_gate_fills_frame_and_stamp_and_publishes():
    world = FakeWorld()
    gate = ClientGoalGate('/goal_pose', world.io())
    gate.advertise(2, 1, '/goal_pose', 'geometry_msgs/msg/PoseStamped', 'json')
    goal = gate.message(2, 1, b'{"pose": {"position": {"x": 1.5, "y": 2.5}}}')
    assert goal == ClientGoal('map', 42_000_000_000, (1.5, 2.5, 0.0))
    assert world.published == [goal]
    assert gate.snapshot() == {'goals_published': 1, 'goals_refused': 0, 'publish_refused': 0}
    assert world.infos[-1] == 'goal from client 2: (1.500, 2.500) m in map'
    gate.unadvertise(2, 1)
    assert gate.message(2, 1, b'{"pose": {}}') is None and len(world.published) == 1


def test_gate_refuses_bad_goals_and_tells_the_client():
    world = FakeWorld()

    def bad_cdr(data: bytes) -> ClientGoal:
        raise RuntimeError('truncated buffer')

    gate = ClientGoalGate('/goal_pose', world.io(decode_cdr=bad_cdr))
    gate.advertise(1, 1, '/goal_pose', 'geometry_msgs/msg/PoseStamped', 'json')
    gate.advertise(1, 2, '/goal_pose', 'geometry_msgs/msg/PoseStamped', 'cdr')
    assert gate.message(1, 1, b'{"pose": {"position": {"x": NaN}}}') is None
    assert gate.message(1, 2, b'\x00\x01') is None
    assert gate.snapshot()['goals_refused'] == 2 and not world.published
    texts = [text for text, key in world.told if key == 'goal']
    assert 'not finite' in texts[0] and 'bad CDR (truncated buffer)' in texts[1]


def test_gate_waits_for_a_subscriber_like_ros2_topic_pub():
    world = FakeWorld(subscribers=0)
    gate = ClientGoalGate('/goal_pose', world.io())
    gate.advertise(1, 1, '/goal_pose', 'geometry_msgs/msg/PoseStamped', 'json')
    t0 = world.t
    assert gate.message(1, 1, _goal_json(position={'x': 1, 'y': 1})) is None
    assert world.t - t0 == pytest.approx(GOAL_MATCH_TIMEOUT_S, abs=0.05)
    assert 'nothing subscribes /goal_pose' in world.told[-1][0] and not world.published
    world.subs_after = world.t + 1.0  # the planner comes up within the wait
    assert gate.message(1, 1, _goal_json(position={'x': 1, 'y': 1})) is not None
    assert len(world.published) == 1


# ----------------------------------------------------------------------------- camera feed


def _frame(encoding: str, pixels: np.ndarray, stamp_s: int = 7) -> bytes:
    """A stand-in for a serialized Image: the feed's injected decode reads it back."""
    h, w = pixels.shape[:2]
    ch = 1 if pixels.ndim == 2 else pixels.shape[2]
    return json.dumps(
        {
            'encoding': encoding,
            'height': h,
            'width': w,
            'step': w * ch,
            'data': pixels.tobytes().hex(),
            'stamp': stamp_s,
        }
    ).encode()


def _decode(raw: bytes) -> SimpleNamespace:
    d = json.loads(raw)
    header = SimpleNamespace(stamp=SimpleNamespace(sec=d['stamp'], nanosec=5), frame_id='')
    return SimpleNamespace(
        encoding=d['encoding'],
        height=d['height'],
        width=d['width'],
        step=d['step'],
        data=bytes.fromhex(d['data']),
        header=header,
    )


class FeedClock:
    def __init__(self) -> None:
        self.t = 10.0

    def __call__(self) -> float:
        return self.t


def test_feed_sends_at_most_image_rate_and_decodes_only_sent_frames():
    decoded = []
    clock = FeedClock()
    feed = CameraFeed(
        CameraFeedSettings(jpeg_quality=90, image_rate=10.0),
        decode=lambda raw: decoded.append(raw) or _decode(raw),
        draw=None,
        warn=print,
        clock=clock,
    )
    red = np.zeros((6, 8, 3), np.uint8)
    red[..., 2] = 200
    raw = _frame('bgr8', red)
    assert feed.offer(raw, has_client=False) is None
    sent = feed.offer(raw, has_client=True)
    clock.t += 0.05  # half the period: skipped
    assert feed.offer(raw, has_client=True) is None
    clock.t += 0.06
    assert feed.offer(raw, has_client=True) is not None
    assert len(decoded) == 2
    assert feed.counts == {
        'frames_received': 4,
        'frames_sent': 2,
        'skipped_rate': 1,
        'skipped_no_client': 1,
        'bad_frames': 0,
    }
    assert sent.stamp_ns == 7_000_000_005 and sent.frame_id == 'camera_optical_frame'
    back = cv2.imdecode(np.frombuffer(sent.jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert back.shape == (6, 8, 3) and abs(int(back[..., 2].mean()) - 200) <= 3
    # a new setting takes effect at the next frame
    feed.settings = CameraFeedSettings(jpeg_quality=90, image_rate=1.0)
    clock.t += 0.5
    assert feed.offer(raw, has_client=True) is None and feed.counts['skipped_rate'] == 2


def test_feed_overlay_mono_and_bad_frames():
    drawn = []

    def draw(img: np.ndarray) -> None:
        assert img.flags.writeable
        img[0, 0] = (255, 0, 255)
        drawn.append(img.shape)

    warnings = []
    clock = FeedClock()
    settings = CameraFeedSettings(jpeg_quality=100, image_rate=60.0, overlay=True)
    feed = CameraFeed(settings, decode=_decode, draw=draw, warn=warnings.append, clock=clock)
    grey = np.full((8, 8), 120, np.uint8)
    sent = feed.offer(_frame('mono8', grey), has_client=True)
    assert drawn == [(8, 8, 3)]
    back = cv2.imdecode(np.frombuffer(sent.jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert abs(int(back[4, 4, 0]) - 120) <= 2 and back[4, 4, 0] == back[4, 4, 2]
    clock.t += 1.0
    assert feed.offer(_frame('16UC1', grey), has_client=True) is None
    assert feed.counts['bad_frames'] == 1 and 'camera frame refused' in warnings[0]
    assert '16UC1' in warnings[0]
    with pytest.raises(ParamError, match='jpeg_quality'):
        CameraFeedSettings(jpeg_quality=0, image_rate=1.0)


def test_feed_latency_percentiles():
    feed = CameraFeed(CameraFeedSettings(), decode=_decode, draw=None, warn=print)
    assert all(math.isnan(v) for v in feed.latency_percentiles())
    frame = feed.offer(_frame('bgr8', np.zeros((2, 2, 3), np.uint8), stamp_s=1), True)
    for dt_ms in (10, 20, 30):
        feed.note_latency(frame.stamp_ns + dt_ms * 1_000_000, frame)
    median, p95 = feed.latency_percentiles()
    assert median == pytest.approx(0.020) and p95 == pytest.approx(0.029)


# ----------------------------------------------------------------------------- server, phases


def test_server_options_and_loopback():
    assert is_loopback('127.0.0.5') and is_loopback('::1') and is_loopback('localhost')
    assert not is_loopback('0.0.0.0') and not is_loopback('192.168.1.4')
    assert not is_loopback('not-an-address')
    assert ViewerServerOptions().control
    assert not ViewerServerOptions(host='0.0.0.0').control
    assert ViewerServerOptions(host='0.0.0.0', remote_control=True).control
    with pytest.raises(ParamError, match='port'):
        ViewerServerOptions(port=70000)


def test_outbox_full_counter_counts_the_sdk_reports():
    counter = OutboxFullCounter().attach()
    try:
        log = logging.getLogger('foxglove.websocket')
        log.warning('client 3: outbox full, dropping message')
        log.warning('client 3 connected')
        log.error('outbox of client 4 is full')
        assert counter.outbox_full == 2
    finally:
        counter.detach()
    logging.getLogger('foxglove').warning('outbox full')
    assert counter.outbox_full == 2


def test_phase_table_is_the_messages_constants():
    constants = {
        n: getattr(PlannerStatus, n)
        for n in dir(PlannerStatus)
        if n.isupper() and isinstance(getattr(PlannerStatus, n), int)
    }
    assert {p.name: int(p) for p in PlannerPhase} == constants
    assert phase_name(PlannerStatus.CRUISING) == 'CRUISING' and phase_name(17) == '17'


def _answer_after(delay: float, success: bool = True):
    """A future (as rclpy's client gives) that a Trigger answer completes after ``delay`` s."""
    from concurrent.futures import Future

    future: Future = Future()
    answer = SimpleNamespace(success=success, message='at rest: (1.000, 2.000) m')
    threading.Timer(delay, future.set_result, (answer,)).start()
    return future


def test_relay_trigger_waits_for_a_late_answer_and_says_when_none_came():
    """The planner's stop answers once the ball is at rest: a relay waits ``answer_wait``."""
    got = relay_trigger(lambda t: True, lambda: _answer_after(0.3), '/glory_planner/stop', 5.0)
    assert json.loads(got) == {'success': True, 'message': 'at rest: (1.000, 2.000) m'}
    with pytest.raises(RuntimeError, match=r'/robot2/glory_planner/stop\) within 0.2 s'):
        relay_trigger(
            lambda t: True, lambda: _answer_after(2.0), '/robot2/glory_planner/stop', 0.2
        )
    with pytest.raises(RuntimeError, match='not available'):
        relay_trigger(lambda t: False, lambda: _answer_after(0.0), '/glory_planner/stop', 5.0)
