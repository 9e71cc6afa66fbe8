# Microcontroller emulator defaults (docs/radio_protocol.md). Override with -p name:=value.
/**/mcu_emulator:
  ros__parameters:
    port: /dev/ttyUSB0          # serial device or pyserial URL to read
    create_pty: false           # true: create a pty pair, bridge writes to pty_link
    pty_link: /tmp/glory_radio_pty
    baud: 9600                  # UART baud rate [bit/s]
    protocol: v2                # must match the bridge
    key_file: ~/.config/glory/radio.key   # the robot's key (the bridge's)
    create_key: false           # true only in simulation: generate key_file if missing
    allow_insecure_key_file: false  # true: accept a key file others may read (logged)
    storage_file: ''            # modelled EEPROM and RTC; '' = key_file + '.eeprom'
    rtc_world: system           # the RTC's world: the system clock ('ros': the node clock)
    rtc_drift_ppm: 2.0          # the modelled RTC's drift (DS3231: within +-2 ppm)
    backend: python             # v2 receiver: python, or avr (the firmware in simavr)
    eeprom_slots: 64            # counter ring cells (wear levelling)
    eeprom_endurance: 100000    # rated writes per cell
    alarm_burst: 10             # rejected frames per diagnostics period -> ERROR
    crc: crc16                  # v1: must match the bridge
    history: 0                  # v1: must match the bridge
    watchdog_timeout: 0.3       # stop sequence / hold after this long without a valid frame [s]
    step_rate: 100.0            # stepper clock [steps/s]; the planner's step rate
    stop_max_age: 1.0           # run a stop sequence only if at most this old [s]
    counter_reserve: 256        # counter ticks (10 ms) per EEPROM write (wear vs. reboot gap)
    max_frame_age: 0.5          # refuse a frame whose time lags the robot's clock more [s]
    max_clock_lead: 10.0        # refuse a frame further ahead; less: the clock follows it [s]
    clock_drift_ppm: 5          # the clock moves back at most this fast [ppm]
    max_clock_pullback: 2.0     # ... and at most this much since it last agreed [s]
    sync_timeout: 2.5           # no long frame this long: unsynced [s]
    max_loss: 0.25              # more frames lost over loss_window: stop (jamming)
    loss_window: 1.0            # the loss rate is judged over at least this long [s]
    catchup: 0.25               # a backlog drains at a clock this fraction faster
    playout_depth: 20           # steps waiting for the step clock at most
    max_gap: 32                 # v1: largest accepted sequence jump [frames]
    reconnect_min: 0.5
    reconnect_max: 5.0
    diagnostics_period: 1.0
