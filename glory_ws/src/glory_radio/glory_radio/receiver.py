"""The receiving end of either protocol version, and its alarms (pure, time injected).

The emulator node feeds bytes and ticks; a receiver returns the executed steps and judges its
own health for ``/diagnostics``: a v2 receiver raises WARN on any frame that failed
authentication or came from the past, ERROR on a burst of them, on bytes that never
authenticate (wrong key) and on a protocol v1 transmitter; a v1 receiver is always at least
WARN (unauthenticated).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from glory_common.node import DiagLevel

from glory_radio.keys import LinkKey
from glory_radio.mcu import Mcu, McuOptions
from glory_radio.mcu_v2 import McuState, McuV2, McuV2Options, Reason
from glory_radio.nvstore import EepromCounterStore
from glory_radio.protocol import LinkProfile, StreamDecoder
from glory_radio.protocol_v2 import StreamDecoderV2


@dataclass(frozen=True)
class Health:
    level: DiagLevel
    message: str


class ReceiverV1:
    """Protocol v1: StreamDecoder + Mcu. Unauthenticated: anyone on the channel can drive."""

    version = 1

    def __init__(self, profile: LinkProfile, options: McuOptions, now: float) -> None:
        self.profile = profile
        self.decoder = StreamDecoder(profile)
        self.mcu = Mcu(options, now)

    def feed(self, data: bytes, now: float) -> list[tuple[int, int, int, int]]:
        out = []
        for frame in self.decoder.feed(data) if data else ():
            out += [a.directions for a in self.mcu.on_frame(frame, now)]
        return out

    def tick(self, now: float) -> list[tuple[int, int, int, int]]:
        return [a.directions for a in self.mcu.tick(now)]

    def next_event(self, now: float) -> float:
        return now + 0.01

    @property
    def state(self) -> str:
        return self.mcu.state

    def values(self) -> dict[str, Any]:
        return {**self.decoder.stats.as_dict(), **self.mcu.stats.as_dict(), 'authenticated': False}

    def health(self) -> Health:
        v = self.values()
        if v['frames_ok'] == 0 and v['bytes_in'] > 10 * self.profile.wire_len:
            return Health(
                DiagLevel.ERROR,
                f'bytes arrive but no frame is valid ({v["rejected_length"]} wrong length, '
                f'{v["rejected_crc"]} CRC): check that crc/history match the bridge and that '
                'it speaks protocol v1 (it may speak protocol v2, the default: set '
                'protocol:=v1 on both ends only for firmware that cannot be updated); motors held',
            )
        held = '' if self.mcu.state == 'RUNNING' else f'; motors held ({self.mcu.state})'
        return Health(DiagLevel.WARN, 'UNAUTHENTICATED link (protocol v1)' + held)


class ReceiverV2:
    """Protocol v2: StreamDecoderV2 + McuV2 (authentication, counters, stop sequence)."""

    version = 2

    def __init__(
        self,
        key: LinkKey,
        options: McuV2Options,
        store: EepromCounterStore,
        now: float,
        alarm_burst: int = 10,
    ) -> None:
        self.key = key
        self.decoder = StreamDecoderV2()
        self.mcu = McuV2(key, options, store, self._us(now))
        self.alarm_burst = alarm_burst
        self._last = self._snapshot()
        self._health = Health(DiagLevel.WARN, 'waiting for the first authenticated frame')

    @staticmethod
    def _us(now: float) -> int:
        return int(now * 1e6)

    def feed(self, data: bytes, now: float) -> list[tuple[int, int, int, int]]:
        t = self._us(now)
        for frame in self.decoder.feed(data) if data else ():
            self.mcu.on_frame(frame, t)
        return self.tick(now)

    def tick(self, now: float) -> list[tuple[int, int, int, int]]:
        return [a.directions for a in self.mcu.tick(self._us(now))]

    def next_event(self, now: float) -> float:
        return self.mcu.next_event_us() * 1e-6

    @property
    def state(self) -> str:
        return self.mcu.state.name

    def values(self) -> dict[str, Any]:
        s = self.mcu.stats
        return {
            **self.decoder.stats.as_dict(),
            **s.as_dict(),
            'authenticated': True,
            'key_id': self.key.fingerprint,
            'last_counter': self.mcu.last_counter,
            'eeprom_writes': self.mcu.store.writes,
            'eeprom_wear': f'{self.mcu.store.wear:.2e}',
        }

    def _snapshot(self) -> dict[str, int]:
        s = self.mcu.stats
        d = self.decoder.stats
        return {
            'ok': s.frames_ok,
            'mac': s.mac_fail,
            'stale': s.stale_counter,
            'v1': d.v1_frames,
            'bytes': d.bytes_in,
            'rejected': d.rejected,
        }

    def health(self) -> Health:
        """Judge the period since the last call (call once per diagnostics period)."""
        now, last = self._snapshot(), self._last
        self._last = now
        d = {k: now[k] - last[k] for k in now}
        bad = d['mac'] + d['stale']
        if d['v1'] > 0 and d['ok'] == 0:
            h = Health(
                DiagLevel.ERROR,
                f'receiving protocol v1 frames ({d["v1"]} in the last period; unauthenticated): '
                'this receiver speaks v2 and holds the motors; set protocol:=v2 on the bridge',
            )
        elif now['mac'] > 0 and now['ok'] == 0:
            h = Health(
                DiagLevel.ERROR,
                f'{now["mac"]} frames failed authentication and none passed: wrong key_file '
                f'(this key id {self.key.fingerprint}; compare with the bridge) or an attacker; '
                'motors held',
            )
        elif bad >= self.alarm_burst:
            h = Health(
                DiagLevel.ERROR,
                f'burst of {bad} rejected frames in the last period ({d["mac"]} failed '
                f'authentication, {d["stale"]} with counters from the past): an attack, a '
                'replay or a misconfigured transmitter',
            )
        elif bad > 0:
            h = Health(
                DiagLevel.WARN,
                f'{d["mac"]} frames failed authentication, {d["stale"]} had counters from the '
                'past in the last period',
            )
        elif now['ok'] == 0 and now['bytes'] > 64:
            h = Health(
                DiagLevel.ERROR,
                f'bytes arrive but no frame is valid ({now["rejected"]} malformed segments, '
                f'{self.mcu.stats.unsynced} short frames before any long one): check that the '
                'bridge speaks protocol v2; motors held',
            )
        elif self.mcu.state == McuState.RUNNING:
            h = Health(DiagLevel.OK, 'running (authenticated, protocol v2)')
        else:
            h = Health(DiagLevel.WARN, f'motors held ({self.mcu.state.name})')
        self._health = h
        return h


__all__ = ['Health', 'Reason', 'ReceiverV1', 'ReceiverV2']
