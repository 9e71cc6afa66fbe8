# Microcontroller emulator defaults (docs/radio_protocol.md). Override with -p name:=value.
mcu_emulator:
  ros__parameters:
    port: /dev/ttyUSB0          # serial device or pyserial URL to read
    create_pty: false           # true: create a pty pair, bridge writes to pty_link
    pty_link: /tmp/glory_radio_pty
    baud: 9600                  # UART baud rate [bit/s]
    protocol: v2                # must match the bridge
    key_file: ~/.config/glory/radio.key   # the robot's key (the bridge's)
    create_key: false           # true only in simulation: generate key_file if missing
    storage_file: ''            # modelled EEPROM; '' = key_file + '.eeprom'
    eeprom_slots: 64            # counter ring cells (wear levelling)
    eeprom_endurance: 100000    # rated writes per cell
    alarm_burst: 10             # rejected frames per diagnostics period -> ERROR
    crc: crc16                  # v1: must match the bridge
    history: 0                  # v1: must match the bridge
    watchdog_timeout: 0.3       # stop sequence / hold after this long without a valid frame [s]
    step_rate: 100.0            # stepper clock [steps/s]; the planner's step rate
    stop_max_age: 1.0           # run a stop sequence only if at most this old [s]
    counter_reserve: 64         # frames per EEPROM write (wear vs. reboot gap)
    catchup: 0.25               # a backlog drains at a clock this fraction faster
    playout_depth: 20           # steps waiting for the step clock at most
    max_gap: 32                 # v1: largest accepted sequence jump [frames]
    reconnect_min: 0.5
    reconnect_max: 5.0
    diagnostics_period: 1.0
