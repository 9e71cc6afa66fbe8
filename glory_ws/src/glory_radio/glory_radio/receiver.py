"""The receiving end of either protocol version, and its alarms (pure, time injected).

The emulator node feeds bytes and ticks; a receiver returns the executed steps and judges its
own health for ``/diagnostics``. A v2 receiver raises ERROR when it cannot work (its clock lost
time, the counter is exhausted, the EEPROM write failed), on a protocol v1 transmitter, on
bytes that never authenticate (wrong key), on a burst of refused frames and on the loss-rate
watchdog; WARN on any refused frame, saying what was refused and why (failed authentication,
a counter from the past, a time too old: delayed or replayed, a time too far ahead) and when
its clock followed the base station's forward (a bridge restart, a clock step). A v1 receiver
is always at least WARN (unauthenticated).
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
from glory_radio.robot_clock import Rtc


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
        rtc: Rtc | None = None,
    ) -> None:
        self.key = key
        self.decoder = StreamDecoderV2()
        self.mcu = McuV2(key, options, store, self._us(now), rtc)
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
        clock = self.mcu.clock
        now = clock.now_us()
        return {
            **self.decoder.stats.as_dict(),
            **s.as_dict(),
            **{k: v for k, v in clock.stats.__dict__.items() if not k.startswith('worst')},
            **self.mcu.loss.stats.__dict__,
            'authenticated': True,
            'key_id': self.key.fingerprint,
            'last_counter': self.mcu.last_counter,
            'robot_clock_us': 'lost' if now is None else now,
            'eeprom_writes': self.mcu.store.writes,
            'eeprom_wear': f'{self.mcu.store.wear:.2e}',
        }

    def _snapshot(self) -> dict[str, int]:
        s, d = self.mcu.stats, self.decoder.stats
        c, loss = self.mcu.clock.stats, self.mcu.loss.stats
        return {
            'ok': s.frames_ok,
            'mac': s.mac_fail,
            'stale': s.stale_counter,
            'old': c.stale_time,
            'ahead': c.ahead_time,
            'no_clock': c.no_clock,
            'jumps': c.clock_jumps,
            'nv_fail': s.nv_fail,
            'trips': loss.loss_trips,
            'v1': d.v1_frames,
            'bytes': d.bytes_in,
            'rejected': d.rejected,
        }

    def _refused(self, d: dict[str, int]) -> str:
        """What was refused in the period and why (empty: nothing)."""
        c = self.mcu.clock.stats
        parts = []
        if d['mac']:
            parts.append(f'{d["mac"]} failed authentication (forged, or a wrong key)')
        if d['stale']:
            parts.append(f'{d["stale"]} had counters from the past (replayed)')
        if d['old']:
            parts.append(
                f"{d['old']} were up to {c.worst_lag_us / 1e6:.1f} s older than the robot's "
                "clock allows (held back, recorded or replayed; or the base station's clock is "
                'behind)'
            )
        if d['ahead']:
            parts.append(
                f"{d['ahead']} were up to {c.worst_lead_us / 1e6:.1f} s ahead of the robot's "
                "clock, more than max_clock_lead (the base station's clock is ahead: check it)"
            )
        c.worst_lag_us = c.worst_lead_us = 0
        return '; '.join(parts)

    def _error(self, now: dict[str, int], d: dict[str, int], refused: str) -> str | None:
        """The ERROR message of the period, or None."""
        m = self.mcu
        if m.exhausted:
            return 'frame counter at its top: everything refused; provision a new key (rekey)'
        if d['no_clock'] or m.clock.now_us() is None:
            return (
                "the robot's clock (RTC) lost its time: no frame can be judged fresh, motors "
                "held; set the RTC from the base station's clock (docs/radio_protocol.md, "
                '"Provisioning")'
            )
        if d['nv_fail']:
            return (
                f'{d["nv_fail"]} frames refused: the EEPROM counter reservation could not be '
                'written (storage_file); motors held'
            )
        if d['v1'] > 0 and d['ok'] == 0:
            return (
                f'receiving protocol v1 frames ({d["v1"]} in the last period; unauthenticated): '
                'this receiver speaks v2 and holds the motors; set protocol:=v2 on the bridge'
            )
        if now['mac'] > 0 and now['ok'] == 0:
            return (
                f'{now["mac"]} frames failed authentication and none passed: wrong key_file '
                f'(this key id {self.key.fingerprint}; compare with the bridge) or an attacker; '
                'motors held'
            )
        if d['trips']:
            loss = m.loss.stats
            return (
                f'loss-rate watchdog: {loss.worst_loss_permille / 10:.0f} % of the frames sent '
                f'were lost over a window (more than max_loss): jamming or a failing link; '
                'motors held until a window with less loss'
            )
        bad = d['mac'] + d['stale'] + d['old'] + d['ahead']
        if bad >= self.alarm_burst:
            return f'burst of {bad} refused frames in the last period: {refused}'
        if now['ok'] == 0 and now['bytes'] > 64 and not refused:
            return (
                f'bytes arrive but no frame is valid ({now["rejected"]} malformed segments, '
                f'{m.stats.unsynced} short frames before any long one): check that the '
                'bridge speaks protocol v2; motors held'
            )
        return None

    def health(self) -> Health:
        """Judge the period since the last call (call once per diagnostics period)."""
        now, last = self._snapshot(), self._last
        self._last = now
        d = {k: now[k] - last[k] for k in now}
        refused = self._refused(d)
        error = self._error(now, d, refused)
        c = self.mcu.clock.stats
        jumped = (
            f"the robot's clock followed the base station's forward by "
            f'{c.last_jump_us / 1e6:.2f} s (a bridge restart or a base station clock step)'
            if d['jumps']
            else ''
        )
        if error:
            if refused and refused not in error:  # what was refused, and why, is never hidden
                error = f'{error}; refused in the last period: {refused}'
            h = Health(DiagLevel.ERROR, error)
        elif refused or jumped:
            parts = [f'refused in the last period: {refused}'] if refused else []
            h = Health(DiagLevel.WARN, '; '.join([*parts, jumped] if jumped else parts))
        elif self.mcu.state == McuState.RUNNING:
            h = Health(DiagLevel.OK, 'running (authenticated, protocol v2)')
        else:
            h = Health(DiagLevel.WARN, f'motors held ({self.mcu.state.name})')
        self._health = h
        return h


__all__ = ['Health', 'Reason', 'ReceiverV1', 'ReceiverV2']
