# Radio bridge defaults (docs/radio_protocol.md). Override with -p name:=value.
/**/radio_bridge:
  ros__parameters:
    port: /dev/ttyUSB0          # serial device of the radio, or a pyserial URL
    commander: ''               # the node whose commands are sent ('' = the first matched)
    baud: 9600                  # UART baud rate to the radio module [bit/s]
    protocol: v2                # v2: authenticated (default); v1: UNAUTHENTICATED, old firmware
    key_file: ~/.config/glory/radio.key   # 32 hex digits on one line, mode 0600
    create_key: false           # true only in simulation: generate key_file if missing
    allow_insecure_key_file: false  # true: accept a key file others may read (logged)
    counter_file: ''            # '' = key_file + '.counter'
    frame_clock: system         # v2: frame times from the system clock ('ros': the node clock)
    counter_reserve: 200        # counter ticks (10 ms) reserved per counter_file write
    crc: crc16                  # v1: crc16 (6 B/frame, <= 103 steps/s) or crc32 (8 B, <= 77)
    history: 0                  # v1: 1 = each frame repeats the previous status
    repeat: 1                   # v1: copies of each frame on the wire
    link_bitrate: 6200.0        # air bit rate, paper Sec. 3.3 [bit/s]
    bits_per_byte: 10           # 8N1: start + 8 data + stop
    queue_depth: 8              # steps waiting at most; full queue drops the oldest
    max_age: 0.1                # a queued step older than this is dropped [s]
    heartbeat_period: 0.1       # heartbeat in a planner pause this long [s]; < mcu watchdog
    command_timeout: 0.2        # no command this long: planner silent, nothing sent [s]
    burst_bytes: 12             # bytes written ahead of the air at most (radio buffer)
    batch_steps: 3              # v2: steps per frame (5 for 200 steps/s)
    batch_gap: 0.015            # v2: send a partial batch after this long without a step [s]
    sync_period: 1.0            # v2: a long frame (full counter) at least this often [s]
    stop_period: 0.5            # v2: the same stop sequence is sent again this often [s]
    stop_timeout: 1.0           # v2: not renewed this long (planner commanding): cleared [s]
    reconnect_min: 0.5          # first retry delay for a missing/lost port [s]
    reconnect_max: 5.0          # retry delay cap [s]
    write_timeout: 0.5          # serial write timeout [s]
    diagnostics_period: 1.0     # /diagnostics period [s]
