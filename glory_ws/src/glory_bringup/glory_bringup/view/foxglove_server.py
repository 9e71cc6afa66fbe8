"""The live view's Foxglove WebSocket server: start, callbacks, the stop service (no rclpy).

Built on the Foxglove SDK (``foxglove-sdk``). :func:`start_viewer_server` starts it on
``host:port`` with the client-publish and service capabilities only when control is allowed
(loopback, or an explicit ``remote_control``), and turns the SDK's refusal (port in use, bad
address) into a one-line :class:`ViewerError`. :class:`ServerCallbacks` hands the SDK's
callbacks (its own threads) to injected functions; :class:`OutboxFullCounter` counts the SDK's
log reports of a slow client's full outbox (its data being dropped, never the graph slowed).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import ipaddress
import json
import logging
import threading
from typing import Any

import foxglove
from foxglove import Capability
from foxglove.websocket import ServerListener
from glory_common.params import set_hint, setting, validate_fields

STOP_SERVICE = '/glory_planner/stop'


class ViewerError(RuntimeError):
    """The server cannot start (port in use, bad address): one line, exit 2."""


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class ViewerServerOptions:
    """Where the WebSocket server listens and what it offers (each field a parameter row)."""

    host: str = setting(
        '127.0.0.1', 'address to listen on (non-loopback: reachable from the network)'
    )
    port: int = setting(8765, 'WebSocket port (0 = any free port)', min=0, max=65535)
    message_backlog: int = setting(
        64, 'messages queued per client before the oldest is dropped', min=2, max=100000
    )
    remote_control: bool = setting(False, 'offer goal publishing and stop on a non-loopback host')
    stop_answer_wait: float = setting(
        30.0,
        "how long a client's stop call waits for the planner's answer (wall s); the planner "
        "answers within its stop_answer_timeout (8 s) of the robot's time, longer in a "
        'simulation slower than real time, at once when its clock stops',
        unit='s',
        min=1.0,
        max=120.0,
    )

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)

    @property
    def control(self) -> bool:
        """Clients may publish goals and call the stop service."""
        return self.loopback or self.remote_control


class OutboxFullCounter(logging.Handler):
    """Counts the SDK's 'outbox full' log records (a slow client's data being dropped).

    :meth:`attach` adds it to the ``foxglove`` logger, :meth:`detach` removes it.
    """

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.outbox_full = 0

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        if 'outbox' in text and 'full' in text:
            self.outbox_full += 1

    def attach(self) -> OutboxFullCounter:
        logging.getLogger('foxglove').addHandler(self)
        foxglove.set_log_level('INFO')
        return self

    def detach(self) -> None:
        logging.getLogger('foxglove').removeHandler(self)


class ServerCallbacks(ServerListener):
    """The server's callbacks (SDK threads), handed to plain functions.

    ``advertise(client_id, channel_id, topic, schema_name, encoding)``,
    ``unadvertise(client_id, channel_id)``, ``message(client_id, channel_id, data)``,
    ``subscribed(client_id, topic)``.
    """

    def __init__(
        self,
        advertise: Callable[[int, int, str, str, str], Any],
        unadvertise: Callable[[int, int], Any],
        message: Callable[[int, int, bytes], Any],
        subscribed: Callable[[int, str], Any],
    ) -> None:
        self._advertise = advertise
        self._unadvertise = unadvertise
        self._message = message
        self._subscribed = subscribed

    def on_subscribe(self, client, channel) -> None:
        self._subscribed(client.id, channel.topic)

    def on_client_advertise(self, client, channel) -> None:
        self._advertise(
            client.id, channel.id, channel.topic, channel.schema_name, channel.encoding
        )

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self._unadvertise(client.id, client_channel_id)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self._message(client.id, client_channel_id, data)


def stop_service(handler: Callable[[Any], bytes], name: str = STOP_SERVICE) -> foxglove.Service:
    """The planner's stop (std_srvs/srv/Trigger, JSON, empty request) as a Foxglove service
    (``name``: an arena robot's planner's, ``/robot2/glory_planner/stop``)."""
    empty = foxglove.Schema(name='std_srvs/srv/Trigger_Request', encoding='ros2msg', data=b'')
    resp = foxglove.Schema(
        name='std_srvs/srv/Trigger_Response',
        encoding='ros2msg',
        data=b'bool success\nstring message\n',
    )
    schema = foxglove.ServiceSchema(
        'std_srvs/srv/Trigger',
        request=foxglove.MessageSchema(encoding='json', schema=empty),
        response=foxglove.MessageSchema(encoding='json', schema=resp),
    )
    return foxglove.Service(name, schema=schema, handler=handler)


def start_viewer_server(
    options: ViewerServerOptions,
    callbacks: ServerCallbacks,
    services: Sequence[foxglove.Service],
    context: foxglove.Context,
) -> Any:
    """The running WebSocket server; ViewerError (one line, with the hint) if it cannot start.

    Without ``options.control`` it offers neither client publishing (json, cdr) nor
    ``services``.
    """
    control = options.control
    try:
        return foxglove.start_server(
            name='glory',
            host=options.host,
            port=options.port,
            capabilities=[Capability.ClientPublish, Capability.Services] if control else [],
            supported_encodings=['json', 'cdr'] if control else None,
            server_listener=callbacks,
            services=list(services) if control and services else None,
            context=context,
            message_backlog_size=options.message_backlog,
        )
    except RuntimeError as exc:
        raise ViewerError(
            f'cannot serve on {options.host}:{options.port}: {exc}; choose another with '
            f'{set_hint("port", "N")}'
        ) from None


def relay_trigger(
    wait_for_service: Callable[[float], bool],
    call_async: Callable[[], Any],
    name: str,
    answer_wait: float,
) -> bytes:
    """Call a std_srvs/Trigger service (``name``) for a client; its answer as JSON bytes.

    ``wait_for_service(timeout)`` and ``call_async()`` are the rclpy client's; a service that
    is not there (2 s) or does not answer within ``answer_wait`` s is a RuntimeError the SDK
    reports to the client. The planner's stop answers once the ball is at rest (or fails after
    its own ``stop_answer_timeout``), so ``answer_wait`` must be longer than that.
    """
    if not wait_for_service(2.0):
        raise RuntimeError(f'the planner stop service {name} is not available')
    done = threading.Event()
    future = call_async()
    future.add_done_callback(lambda _f: done.set())
    if not done.wait(answer_wait):
        raise RuntimeError(
            f'the planner did not answer the stop call ({name}) within {answer_wait:g} s '
            '(stop_answer_wait); is its node alive and its executor free?'
        )
    res = future.result()
    return json.dumps({'success': bool(res.success), 'message': res.message}).encode()
