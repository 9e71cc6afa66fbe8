"""A Foxglove WebSocket protocol client for tests and benchmarks (not the SDK's helpers).

Written against the published protocol (github.com/foxglove/ws-protocol, spec v1, as served
by the Foxglove SDK under the subprotocol ``foxglove.sdk.v1``) with the ``websockets``
package: JSON text frames for ``serverInfo``, ``advertise``, ``status``, ``subscribe``,
client ``advertise``, ``serviceCallFailure``; binary frames for server message data
(opcode 0x01, subscription id u32 LE, receive timestamp u64 LE ns, payload), client message
data (0x01, client channel id u32 LE, payload), service calls (0x02) and their responses
(0x03). Protobuf payloads are decoded with the ``protobuf`` package from the
FileDescriptorSet the server advertised with the channel.
"""

from __future__ import annotations

import base64
import json
import struct
import threading
import time
from typing import Any

from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'


class FoxgloveClient:
    """A connected client; a thread keeps every frame it receives (unless ``read=False``)."""

    def __init__(self, url: str, read: bool = True, timeout: float = 10.0, **kwargs: Any):
        self.ws = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=timeout, **kwargs)
        self.server_info: dict | None = None
        self.channels: dict[int, dict] = {}  # id -> advertised channel
        self.services: dict[str, dict] = {}
        self.status: list[dict] = []
        self.data: list[tuple[int, int, bytes, float]] = []  # (sub id, ts ns, payload, wall)
        self.service_responses: list[tuple[int, bytes]] = []
        self.service_failures: list[dict] = []
        self._subs: dict[int, int] = {}  # subscription id -> channel id
        self._next = 1
        self._lock = threading.Lock()
        self.closed = threading.Event()
        self._thread = None
        if read:
            self._thread = threading.Thread(target=self._read, daemon=True)
            self._thread.start()

    # -------------------------------------------------------------------------- receiving

    def _read(self) -> None:
        try:
            for frame in self.ws:
                self._handle(frame)
        except Exception:  # connection closed or broken: the test sees it via .closed
            pass
        finally:
            self.closed.set()

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            op = msg.get('op')
            with self._lock:
                if op == 'serverInfo':
                    self.server_info = msg
                elif op == 'advertise':
                    for ch in msg['channels']:
                        self.channels[ch['id']] = ch
                elif op == 'unadvertise':
                    for cid in msg['channelIds']:
                        self.channels.pop(cid, None)
                elif op == 'advertiseServices':
                    for s in msg['services']:
                        self.services[s['name']] = s
                elif op == 'status':
                    self.status.append(msg)
                elif op == 'serviceCallFailure':
                    self.service_failures.append(msg)
            return
        op = frame[0]
        if op == 0x01:
            sub, ts = struct.unpack_from('<IQ', frame, 1)
            with self._lock:
                self.data.append((sub, ts, bytes(frame[13:]), time.monotonic()))
        elif op == 0x03:
            _sid, call_id, n = struct.unpack_from('<III', frame, 1)
            enc_end = 13 + n
            with self._lock:
                self.service_responses.append((call_id, bytes(frame[enc_end:])))

    # -------------------------------------------------------------------------- requests

    def channel(self, topic: str) -> dict | None:
        with self._lock:
            for ch in self.channels.values():
                if ch['topic'] == topic:
                    return ch
        return None

    def subscribe(self, topic: str) -> int:
        ch = self.channel(topic)
        if ch is None:
            raise KeyError(f'{topic} not advertised; have {sorted(self.topics())}')
        sid = self._next
        self._next += 1
        self._subs[sid] = ch['id']
        sub = {'op': 'subscribe', 'subscriptions': [{'id': sid, 'channelId': ch['id']}]}
        self.ws.send(json.dumps(sub))
        return sid

    def topics(self) -> list[str]:
        with self._lock:
            return [c['topic'] for c in self.channels.values()]

    def messages(self, sid: int) -> list[tuple[int, bytes, float]]:
        with self._lock:
            return [(ts, p, wall) for s, ts, p, wall in self.data if s == sid]

    def advertise(self, channel_id: int, topic: str, encoding: str, schema_name: str) -> None:
        self.ws.send(
            json.dumps(
                {
                    'op': 'advertise',
                    'channels': [
                        {
                            'id': channel_id,
                            'topic': topic,
                            'encoding': encoding,
                            'schemaName': schema_name,
                        }
                    ],
                }
            )
        )

    def publish(self, channel_id: int, payload: bytes) -> None:
        self.ws.send(b'\x01' + struct.pack('<I', channel_id) + payload)

    def call_service(self, name: str, payload: bytes, encoding: str = 'json', call_id: int = 1):
        sid = self.services[name]['id']
        enc = encoding.encode()
        self.ws.send(b'\x02' + struct.pack('<III', sid, call_id, len(enc)) + enc + payload)

    def close(self) -> None:
        self.ws.close()
        if self._thread is not None:
            self._thread.join(5.0)


def protobuf_class(channel: dict):
    """The message class of a protobuf channel, built from its advertised FileDescriptorSet."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    assert channel['encoding'] == 'protobuf' and channel['schemaEncoding'] == 'protobuf'
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema']))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel['schemaName']))
