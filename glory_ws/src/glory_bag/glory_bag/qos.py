"""QoS translation between rclpy, rosbags and the recorder's subscriptions (rclpy imported lazily).

- :func:`to_rosbags`: an rclpy ``QoSProfile`` (an offered profile from the graph) -> a rosbags
  ``Qos`` for the bag's ``offered_qos_profiles``;
- :func:`from_rosbags`: a recorded ``Qos`` -> the rclpy profile a player publishes with;
- :func:`named`: the contract's names (``reliable``, ``sensor``) -> a subscription profile;
- :func:`adapted`: the subscription that matches every offered profile, as ``ros2 bag record``
  chooses it (best effort if any publisher is, transient local if all are).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def to_rosbags(profile: Any) -> Any:
    """rclpy QoSProfile -> rosbags Qos (the numeric enum values are rmw's in both)."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def t(d: Any) -> Any:
        ns = d.nanoseconds
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    def enum(cls: Any, value: Any) -> Any:
        try:
            return cls(int(value))
        except ValueError:
            return cls.UNKNOWN

    return Qos(
        enum(QosHistory, profile.history),
        int(profile.depth),
        enum(QosReliability, profile.reliability),
        enum(QosDurability, profile.durability),
        t(profile.deadline),
        t(profile.lifespan),
        enum(QosLiveliness, profile.liveliness),
        t(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def from_rosbags(qos: Any) -> Any:
    """rosbags Qos (first offered profile of a topic) -> rclpy QoSProfile for a publisher."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    def policy(cls: Any, value: int, default: Any) -> Any:
        try:
            p = cls(int(value))
        except ValueError:
            return default
        return default if p.name in ('UNKNOWN', 'SYSTEM_DEFAULT', 'BEST_AVAILABLE') else p

    def dur(t: Any) -> Any:
        ns = t.sec * 1_000_000_000 + t.nsec
        # rmw's "infinite" is 0x7FFFFFFF s 0x7FFFFFFF ns (or 0): publish without the limit.
        return None if ns <= 0 or t.sec >= 0x7FFFFFFF else Duration(nanoseconds=ns)

    kwargs: dict[str, Any] = dict(
        history=policy(HistoryPolicy, qos.history.value, HistoryPolicy.KEEP_LAST),
        depth=max(1, int(qos.depth) or 10),
        reliability=policy(ReliabilityPolicy, qos.reliability.value, ReliabilityPolicy.RELIABLE),
        durability=policy(DurabilityPolicy, qos.durability.value, DurabilityPolicy.VOLATILE),
        liveliness=policy(LivelinessPolicy, qos.liveliness.value, LivelinessPolicy.AUTOMATIC),
    )
    for name, value in (('deadline', qos.deadline), ('lifespan', qos.lifespan)):
        d = dur(value)
        if d is not None:
            kwargs[name] = d
    return QoSProfile(**kwargs)


def named(name: str, depth: int = 100) -> Any:
    """``sensor`` -> best effort, anything else -> reliable; volatile, KEEP_LAST ``depth``."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    rel = ReliabilityPolicy.BEST_EFFORT if name == 'sensor' else ReliabilityPolicy.RELIABLE
    return QoSProfile(depth=depth, reliability=rel, durability=DurabilityPolicy.VOLATILE)


def is_reliable(profile: Any) -> bool:
    from rclpy.qos import ReliabilityPolicy

    return profile.reliability == ReliabilityPolicy.RELIABLE


def is_latched(profile: Any) -> bool:
    from rclpy.qos import DurabilityPolicy

    return profile.durability == DurabilityPolicy.TRANSIENT_LOCAL


def adapted(offered: Sequence[Any], depth: int = 100) -> Any:
    """The subscription profile that matches every offered profile and loses nothing it could.

    Reliable only if every publisher is reliable, transient local only if every publisher is
    (a latched sample sent before the subscriber existed is then delivered).
    """
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(is_reliable(p) for p in offered)
    latched = all(is_latched(p) for p in offered)
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def compatible(subscription: Any, offered: Sequence[Any]) -> bool:
    """True when ``subscription`` matches every offered profile (reliability and durability)."""
    return all(
        (is_reliable(p) or not is_reliable(subscription))
        and (is_latched(p) or not is_latched(subscription))
        for p in offered
    )


def describe(profile: Any) -> str:
    """'reliable, volatile' for a log line."""
    return f'{profile.reliability.name.lower()}, {profile.durability.name.lower()}'
