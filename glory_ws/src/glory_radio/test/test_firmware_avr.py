"""The robot's firmware (firmware/avr, ATmega328P at 16 MHz) in the simulator, hardware in the
loop: the UART fed at 6200 bit/s with the Python encoder's byte streams (noisy, forged,
replayed, held back, recorded, rebooted), the STEP and DIR pins traced with their cycle times
and compared with the Python reference on exactly the bytes the firmware received
(``glory_testing.radio_avr``). Skipped, saying what to install, without gcc-avr, avr-libc and
simavr. The longer runs and every figure are in ``bench/bench_firmware.py``.
"""

from __future__ import annotations

import re
import subprocess
import sys

from glory_radio.channel import ChannelOptions, NoisyChannel
from glory_radio.mcu_v2 import McuV2Options
from glory_testing import radio_avr as ra
from glory_testing import radio_freshness as fr
from glory_testing.radio_injection_v2 import (
    end_us,
    frames_of,
    on_time,
    through_channel,
    time_counter,
    transmit,
)
import numpy as np
import pytest

KEY, WRONG = ra.KEY, ra.WRONG_KEY
T0 = fr.T0
BOOT_US = ra.BOOT_US
FLASH_MAX, RAM_MAX = 24 * 1024, 1536  # the targets
# counters in microseconds differ by the RTC read's phase at power-up (the firmware's clock
# starts a few hundred us behind the world's): compared apart
US_COUNTERS = ('clock_forward_us', 'clock_back_us')


def test_the_firmware_settings_equal_the_python_defaults():
    text = (ra.FIRMWARE / 'config.h').read_text()
    d = {
        m[1]: int(m[2]) for m in re.finditer(r'^#define\s+(CFG_\w+|GLORY_\w+)\s+(\d+)', text, re.M)
    }
    o = McuV2Options()
    assert d['GLORY_STEP_RATE'] == o.step_rate
    assert d['CFG_WATCHDOG_US'] == o.us('watchdog_timeout')
    assert d['CFG_STOP_MAX_AGE_US'] == o.us('stop_max_age')
    assert d['CFG_COUNTER_RESERVE'] == o.counter_reserve
    assert d['CFG_PLAYOUT_DEPTH'] == o.playout_depth
    assert d['CFG_MAX_FRAME_AGE_US'] == o.us('max_frame_age')
    assert d['CFG_MAX_CLOCK_LEAD_US'] == o.us('max_clock_lead')
    assert d['CFG_MAX_PULLBACK_US'] == o.us('max_clock_pullback')
    assert d['CFG_DRIFT_PPM'] == o.clock_drift_ppm
    assert d['CFG_SYNC_TIMEOUT_US'] == o.us('sync_timeout')
    assert d['CFG_MAX_LOSS_PERMILLE'] == round(o.max_loss * 1000)
    assert d['CFG_LOSS_WINDOW_US'] == o.us('loss_window')
    assert d['CFG_CATCHUP_PERMILLE'] == round(o.catchup * 1000)
    assert ra.STEP_DELAY_US == int(re.search(r'STEP_DELAY_US (\d+)', text)[1])
    assert ra.KEY_ADDR == int(re.search(r'EE_KEY_ADDR (\d+)', text)[1])
    margin = int(re.search(r'NV_MARGIN (\d+)', text)[1])
    assert ra.NV_LEAD == 2 * o.counter_reserve + margin + o.us('max_frame_age') // 10_000


@pytest.fixture(scope='module')
def fw() -> ra.Build:
    missing = ra.missing_tools()
    if missing:
        pytest.skip(f'AVR firmware tests: {missing}')
    return ra.build()


def run(fw, chunks, world0_us, end_us, image=None, **kw) -> ra.Trace:
    return ra.run(fw, chunks, world0_us, image or ra.eeprom_image(KEY), end_us - world0_us, **kw)


def assert_pins_equal_model(tr: ra.Trace, opts: McuV2Options | None = None):
    """Every step on the pins is the model's, same directions, same order, on time; the
    firmware's counters are the model's. The model's steps."""
    applied, boots = ra.model_steps(tr, KEY, opts)
    m = ra.compare(tr, applied)
    assert m.equal_directions, m.first_mismatch
    period = (opts or McuV2Options()).period_us
    assert m.max_dev_us < 100 < period  # the edges: the receiver's times + the delay, +-100 us
    py, c = boots[-1].counters(), tr.counters
    assert {k: c[k] for k in py if k not in US_COUNTERS} == {
        k: v for k, v in py.items() if k not in US_COUNTERS
    }
    return applied


@pytest.mark.slow
def test_the_pin_trace_equals_the_model_on_a_noisy_stream_and_the_firmware_fits(fw):
    t0 = T0 + BOOT_US
    pauses = {200: 400_000, 330: 700_000}  # the bridge paused: the watchdog trips twice
    tx = transmit(KEY, 420, seed=5, stop_every=20, t0_us=t0, pauses=pauses)
    ch = NoisyChannel(ChannelOptions(ber=2e-3, p_drop=2e-3, p_insert=2e-3, p_burst=2e-3, seed=3))
    chunks = through_channel(tx, ch, seed=6)
    tr = run(fw, chunks, T0, chunks[-1][0] + 1_000_000)
    applied = assert_pins_equal_model(tr)
    c = tr.counters
    assert len(tr.steps()) > 300 and c['watchdog_trips'] >= 2 and c['stop_runs'] >= 1
    assert c['mac_fail'] + c['rejected_length'] + c['rejected_cobs'] > 0  # the noise reached it
    assert sum(a.reason == 4 and any(a.directions) for a in applied) > 0  # stop steps on pins
    # flash and RAM within the targets, the RAM with the stack measured (painted, high water)
    assert fw.flash <= FLASH_MAX
    assert 100 < tr.stack_bytes and fw.ram + tr.stack_bytes <= RAM_MAX
    assert tr.summary['baud'][0].startswith('62')  # 6211 bit/s: UBRR 160, -0.2 % of 6200
    assert int(tr.summary['bytes'][2]) == 0  # every byte received: no lost delimiter


@pytest.mark.slow
def test_forged_and_replayed_frames_toggle_no_step_pin(fw, tmp_path):
    counter, clock = time_counter(None)
    t0 = T0 + BOOT_US
    mission = transmit(KEY, 120, seed=7, counter=counter, clock=clock, t0_us=t0)
    t_attack = end_us(mission) + 500_000
    forged = transmit(WRONG, 120, seed=8, t0_us=t_attack)
    rng = np.random.default_rng(3)
    frames = frames_of(mission)
    attack = on_time(forged) + [
        (t_attack + 20_000 * k, frames[int(i)]) for k, i in enumerate(rng.permutation(len(frames)))
    ]
    attack.sort(key=lambda c: c[0])
    t_live = attack[-1][0] + 1_000_000
    live = transmit(KEY, 60, seed=9, counter=counter, clock=clock, t0_us=t_live)
    chunks = on_time(mission) + attack + on_time(live)
    tr = run(fw, chunks, T0, end_us(live) + 1_000_000)
    assert_pins_equal_model(tr)
    attack_from = (t_attack - T0) * ra.CYC_PER_US
    attack_to = (t_live - T0) * ra.CYC_PER_US
    step_pins = ('B0', 'B1', 'B2', 'B3')
    during = [c for c, pin, _ in tr.pins if pin in step_pins and attack_from < c < attack_to]
    assert during == []  # not one STEP edge while the attacker transmits
    c = tr.counters
    # refused: forged long frames by their MAC, replayed ones by counter or time, and the short
    # ones (the receiver unsynced after the watchdog) before any MAC
    assert c['mac_fail'] > 0 and c['stale_counter'] + c['stale_time'] > 0 and c['unsynced'] > 100
    assert any(attack_to < cyc for cyc, _ in tr.steps())  # the live bridge moves it again


@pytest.mark.slow
@pytest.mark.parametrize('name', ['recorded at power-up', 'held stop frame 2 s'])
def test_the_freshness_scenarios_on_the_firmware(fw, name):
    """Issue 25's cases on the firmware: the recording played at power-up and the held stop
    frame execute nothing (the same steps as the model, none from a held counter)."""
    sc = (
        ra.recorded_at_link_rate(KEY)
        if name.startswith('recorded')
        else fr.held_stop_frame(KEY, 2 * fr.S)
    )
    world0 = sc.power_up_us - BOOT_US
    tr = run(fw, sc.chunks, world0, sc.end_us)
    applied = assert_pins_equal_model(tr)
    moving = [a for a in applied if any(a.directions) and a.reason == 0]
    assert [a for a in moving if a.counter in sc.held] == []
    assert tr.counters['stale_time'] >= 1
    if name.startswith('recorded'):
        assert len([a for a in moving if a.counter in sc.live]) > 50
    else:  # the held sequence never runs
        assert [a for a in applied if a.reason == 4 and a.counter in sc.held] == []


@pytest.mark.slow
@pytest.mark.parametrize('k', [0, 3, 16])
def test_a_reboot_anywhere_in_the_eeprom_window_replays_nothing(fw, k):
    """Power cycles: between writes (0), in the boot's reservation write (byte 3: a torn cell)
    and in a background reservation write while frames run (16: torn); every byte of both
    writes in bench_firmware.py. After each, the recorded mission replayed whole: no counter
    executes twice, none from before the power cycle."""
    tr, _ = ra.reboot_run(fw, KEY, k)
    assert len(tr.resets) == 1 and len(tr.ready) >= 1
    applied, _ = ra.model_steps(tr, KEY)
    m = ra.compare(tr, applied)
    assert m.equal_directions and m.max_dev_us < 100, m.first_mismatch
    reset = tr.world_us(tr.resets[0])
    before = {a.counter for a in applied if a.t_us < reset and a.reason == 0}
    after = [a for a in applied if a.t_us >= reset and a.reason == 0]
    assert not [a for a in after if a.counter in before]  # nothing replayed
    steps = [(a.counter, a.index) for a in applied if a.reason == 0]
    assert len(steps) == len(set(steps))  # no step twice
    assert after and min(a.counter for a in after) > max(before, default=-1)


@pytest.mark.slow
def test_an_rtc_that_lost_time_refuses_everything_and_the_led_says_so(fw):
    tx = transmit(KEY, 40, seed=13, t0_us=T0 + BOOT_US)
    chunks = on_time(tx)
    tr = run(fw, chunks, T0, end_us(tx) + 200_000, extra=['rtc_lost'])
    assert tr.steps() == [] and tr.counters['no_clock'] > 0 and tr.counters['frames_ok'] == 0
    led = tr.led()
    edges = [c for c, _ in led if c > tr.ready[0]]
    periods = np.diff(edges) / ra.CYC_PER_US
    assert len(edges) > 10 and abs(np.median(periods) - 64_000) < 2000  # 8 Hz: 64 ms on/off


@pytest.mark.slow
def test_the_provisioning_image_puts_the_key_where_the_firmware_reads_it(tmp_path):
    """provision.py's Intel HEX, decoded (checksums checked), is the EEPROM the simulated
    robots above boot from: the key at 1008..1023, the counter ring blank."""
    key_file = tmp_path / 'radio.key'
    key_file.write_text(KEY.secret.hex() + '\n')
    out = tmp_path / 'ee.hex'
    script = ra.FIRMWARE / 'provision.py'
    r = subprocess.run([sys.executable, str(script), str(key_file), str(out), '--erase-ring'])
    assert r.returncode == 0 and out.stat().st_mode & 0o077 == 0
    img = bytearray(b'\xff' * 1024)
    for line in out.read_text().split():
        rec = bytes.fromhex(line[1:])
        assert sum(rec) & 0xFF == 0  # the record's checksum
        n, addr, kind = rec[0], rec[1] << 8 | rec[2], rec[3]
        if kind == 0:
            img[addr : addr + n] = rec[4 : 4 + n]
    assert bytes(img) == ra.eeprom_image(KEY)
    # an all-ones key (an erased EEPROM) is refused with the reason
    key_file.write_text('ff' * 16 + '\n')
    r = subprocess.run(
        [sys.executable, str(script), str(key_file), str(out)], capture_output=True, text=True
    )
    assert r.returncode == 2 and 'no key' in r.stderr


def test_a_machine_without_the_toolchain_is_told_how_to_install_it(monkeypatch):
    monkeypatch.setattr(ra.shutil, 'which', lambda name: None)
    msg = ra.missing_tools()
    assert 'avr-gcc (gcc-avr)' in msg and ra.APT in msg


@pytest.mark.slow
def test_the_emulator_node_runs_the_real_firmware_with_backend_avr(
    fw, start_node, ros_node, tmp_path
):
    """bridge -> pty -> mcu_emulator with ``backend: avr``: the steps on /glory/mcu/applied
    are the simulated firmware's STEP pins (the planner's (0, 1, 0, 0)); its counters are on
    /diagnostics beside the Python receiver's; the bridge killed, the firmware holds."""
    from diagnostic_msgs.msg import DiagnosticArray
    from glory_common.qos import COMMANDS
    from glory_msgs.msg import MotorCommand
    from glory_radio.keys import ensure_key_file
    from glory_testing import script_path, wait_for
    from glory_testing.radio_nodes import PlannerThread, diag_values

    key = ensure_key_file(tmp_path / 'radio.key')
    common = {'key_file': str(key), 'diagnostics_period': 0.3}
    applied = ros_node.collect(MotorCommand, '/glory/mcu/applied', COMMANDS)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics')
    pub = ros_node.node.create_publisher(MotorCommand, '/glory/motor_cmd', COMMANDS)
    emu = start_node(
        script_path('glory_radio', 'mcu_emulator.py'),
        params={'create_pty': True, 'pty_link': str(tmp_path / 'rx'), 'backend': 'avr', **common},
    )
    emu.wait_log('pty ready')
    bridge = start_node(
        script_path('glory_radio', 'radio_bridge_node.py'),
        params={'port': str(tmp_path / 'rx'), **common},
    )
    bridge.wait_log('open at')
    wait_for(lambda: pub.get_subscription_count() >= 1, 15)
    planner = PlannerThread(pub)
    planner.running.set()
    try:
        wait_for(lambda: len(applied.messages) >= 100, 40)
        assert {tuple(m.direction) for m in applied.messages} == {(0, 1, 0, 0)}
        name = 'glory_radio: mcu_emulator'
        # the firmware's counters come once per simulated second
        v = wait_for(
            lambda: (d := diag_values(diags, name)) and int(d.get('avr_frames_ok', 0)) > 10 and d,
            10,
        )
        assert v['backend'] == 'avr' and int(v['avr_steps']) > 10
        assert int(v['avr_mac_fail']) == 0
    finally:
        planner.close()
    bridge.stop()
    n = len(applied.messages)
    wait_for(lambda: int(diag_values(diags, name).get('avr_watchdog_trips', 0)) >= 1, 10)
    assert len(applied.messages) - n <= 25  # what was on its way, then nothing: it holds
