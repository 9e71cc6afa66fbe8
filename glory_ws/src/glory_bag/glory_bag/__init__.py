"""Glory's mission bags (rosbag2 version 9, MCAP or sqlite3) with rosbags, one concern a module.

Libraries (no rclpy):

- :mod:`glory_bag.typestore`: Jazzy's standard types plus glory_msgs, other installed types
  registered from their definitions, the types derived from actions and services too
  (:mod:`glory_bag.derived_types`);
- :mod:`glory_bag.images`: camera frames <-> JPEG/PNG ``CompressedImage``;
- :mod:`glory_bag.writer`: :class:`~glory_bag.writer.BagRecorder` writes serialized messages,
  through :mod:`glory_bag.storage` (rosbag2's files: chunk CRCs, ``ros_distro``);
- :mod:`glory_bag.reader`: :class:`~glory_bag.reader.BagReader` and the bag-or-not checks;
- :mod:`glory_bag.integrity`: every MCAP chunk against its CRC, what a damaged one held;
- :mod:`glory_bag.info`: the whole-bag check and ``ros2 bag info``'s summary;
- :mod:`glory_bag.reindex`: a bag rebuilt from its MCAP file (unclosed, cut off, damaged).

The ROS side (rclpy imported when used): :mod:`glory_bag.qos` (rclpy <-> rosbags QoS),
:mod:`glory_bag.topic_recorder` (raw subscriptions feeding a recorder). The verbs
(``record``, ``play``, ``info``, ``reindex``: one function each, taking ros2bag's option names,
returning an exit code; :mod:`glory_bag.cli` holds what they share) are the one implementation
behind ``ros2 bag`` (glory_cli) and ``mission.py`` (glory_bringup).

The library's API in one import (``from glory_bag import BagReader, verify_bag``); the image
codecs are :mod:`glory_bag.images`.
"""

from .errors import BagError
from .info import BagSummary, DamagedBagError, TopicSummary, format_info, summarize, verify_bag
from .integrity import McapCheck, check_mcap
from .reader import BagReader, bag_dir
from .reindex import Recovery, reindex_bag
from .typestore import make_typestore, register_type
from .writer import BagRecorder, RecordOptions

__all__ = [
    'BagError',
    'BagReader',
    'BagRecorder',
    'BagSummary',
    'DamagedBagError',
    'McapCheck',
    'RecordOptions',
    'Recovery',
    'TopicSummary',
    'bag_dir',
    'check_mcap',
    'format_info',
    'make_typestore',
    'register_type',
    'reindex_bag',
    'summarize',
    'verify_bag',
]
