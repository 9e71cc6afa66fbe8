"""Proof: a recorded mission replayed into a fresh tracker reproduces the recorded poses.

Real graph: the simulator (Sec. 6.1 fixed weights, the ball rolls ~0.5 m) and the tracker run
under the runner (profile sim-free) while mission.py records every camera frame (raw: byte for
byte; jpeg: the default codec and quality of glory_bag's config/record.yaml); then the runner's
replay profile plays the bag into a fresh tracker at half speed, and every pose it publishes for a
recorded frame must match the live pose on the raw frame (same image stamp) within 1 mm.
Needs glory_sim and glory_vision's entry scripts.
"""

from pathlib import Path
import signal

from geometry_msgs.msg import PoseStamped
from glory_bag import BagReader
from glory_testing import SRC, wait_for
import numpy as np
import pytest

HERE = Path(__file__).parent
BRINGUP = HERE.parent / 'scripts' / 'bringup.py'
MISSION = HERE.parent / 'scripts' / 'mission.py'
NEEDED = [
    SRC / 'glory_sim' / 'scripts' / 'sim_node.py',
    SRC / 'glory_vision' / 'scripts' / 'tracker_node.py',
]

pytestmark = [
    pytest.mark.slow,
    pytest.mark.realtime,
    pytest.mark.skipif(not all(p.exists() for p in NEEDED), reason='sim/tracker not there'),
]


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.mark.parametrize('images', ['raw', 'jpeg'])
def test_replay_into_a_fresh_tracker_reproduces_recorded_poses(
    start_node, ros_node, tmp_path, images
):
    bag = tmp_path / 'mission'
    topics = ['/camera/image_raw', '/camera/camera_info', '/glory/pose']
    rec = start_node(
        MISSION, 'record', str(bag), '--image-every', '1', '--images', images, '--topics', *topics
    )
    rec.wait_log('mission record: ready', 30)
    live = ros_node.collect(PoseStamped, '/glory/pose', 10)
    graph = start_node(
        BRINGUP, 'sim-free', '--param', 'sim.initial_weights:=[0.16,0.21,0.14,0.08]', name='graph'
    )
    # 150 poses (5 s of camera): a loaded recorder drops frames (best effort), and only the
    # poses whose frame is in the bag are compared
    wait_for(lambda: len(live) >= 150 or not graph.alive(), 120)
    assert graph.alive(), graph.log()
    graph.signal(signal.SIGINT)
    assert graph.popen.wait(20) == 0, graph.log()
    rec.signal(signal.SIGINT)
    assert rec.popen.wait(60) == 0, rec.log()

    recorded = {}
    with BagReader(bag) as reader:
        for _topic, _t, msg in reader.decoded(['/glory/pose']):
            recorded[stamp_ns(msg)] = np.array([msg.pose.position.x, msg.pose.position.y])
        stored = ['/camera/image_raw', '/camera/image_raw/compressed']
        frames = {stamp_ns(m) for _t, _s, m in reader.decoded(stored)}
    # best effort: a frame the tracker saw may be missing from the bag; compare the others
    recorded = {s: p for s, p in recorded.items() if s in frames}
    assert len(recorded) >= 40, (len(recorded), len(frames))
    travelled = max(np.linalg.norm(p) for p in recorded.values())
    assert travelled > 0.1  # the ball really rolled

    replayed = ros_node.collect(PoseStamped, '/glory/pose', 100)
    replay = start_node(
        BRINGUP, 'replay', '--set', f'bag={bag}', '--set', 'rate=0.5', name='replay'
    )
    assert replay.popen.wait(120) == 0, replay.log()
    got = {
        stamp_ns(m): np.array([m.pose.position.x, m.pose.position.y]) for m in replayed.messages
    }
    common = sorted(set(got) & set(recorded))
    assert len(common) >= 0.9 * len(recorded), (len(common), len(recorded), len(got))
    err = max(float(np.linalg.norm(got[s] - recorded[s])) for s in common)
    print(f'{images}: {len(common)} recorded poses reproduced, max difference {err * 1e3:.4f} mm')
    assert err < 1e-3
