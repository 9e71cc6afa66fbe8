#!/usr/bin/env python3
"""Virtual noisy radio: two pseudo-terminals joined through a seeded noisy channel.

The bridge writes to --in, the receiver (mcu_emulator.py -p port:=OUT) reads --out.
Example: radio_channel.py --in /tmp/radio_tx --out /tmp/radio_rx --ber 1e-4 --p-burst 1e-4
Runs until Ctrl-C, then prints what it did. No ROS involved.
"""

import argparse
import signal
import threading

from glory_radio.channel import ChannelOptions
from glory_radio.relay import NoisyPtyRelay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        '--in',
        dest='in_link',
        default='/tmp/glory_radio_tx',
        help='symlink the transmitter opens (default %(default)s)',
    )
    parser.add_argument(
        '--out',
        dest='out_link',
        default='/tmp/glory_radio_rx',
        help='symlink the receiver opens (default %(default)s)',
    )
    parser.add_argument('--ber', type=float, default=0.0, help='bit error rate')
    parser.add_argument('--p-drop', type=float, default=0.0, help='P(byte dropped)')
    parser.add_argument('--p-insert', type=float, default=0.0, help='P(random byte inserted)')
    parser.add_argument('--p-burst', type=float, default=0.0, help='P(garbage burst) per byte')
    parser.add_argument('--burst-max', type=int, default=32, help='longest burst [bytes]')
    parser.add_argument('--seed', type=int, default=0)
    a = parser.parse_args()
    try:
        options = ChannelOptions(a.ber, a.p_drop, a.p_insert, a.p_burst, a.burst_max, a.seed)
    except ValueError as err:
        parser.error(str(err))
    done = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    with NoisyPtyRelay(a.in_link, a.out_link, options) as relay:
        print(f'radio channel ready: {a.in_link} -> {a.out_link} ({options})', flush=True)
        done.wait()
        print(
            f'bytes in {relay.bytes_in}, out {relay.bytes_out}, channel {relay.channel.stats}',
            flush=True,
        )


if __name__ == '__main__':
    main()
