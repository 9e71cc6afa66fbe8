# A short stop sequence the microcontroller runs on its own when commands stop arriving
# (planner or link loss, docs/radio_protocol.md section "Stop sequence"): per-step motor
# statuses, executed one per step period after the watchdog fires, then all motors hold.
# The planner keeps it current (the braking steps for the present motion); the radio bridge
# sends it ahead, authenticated like the commands. An empty sequence clears it (plain hold).

# The shared contract of the planner, the radio protocol (v2 stop frames) and the firmware
# (glory_rx2.h GRX2_MAX_STOP_STEPS, GRX2_MAX_RUNS; tested equal): at most MAX_STEPS steps, in
# at most MAX_RUNS runs of equal statuses of at most MAX_RUN_LENGTH steps each.
uint16 MAX_STEPS=500
uint8 MAX_RUNS=8
uint8 MAX_RUN_LENGTH=255

std_msgs/Header header
# Statuses of spokes 1..4 for each step, flattened 4 per step: step k is
# direction[4*k : 4*k+4], each in {-1, 0, 1} (MotorCommand.HOLD/FORWARD/BACKWARD).
# At most MAX_STEPS steps; the bridge refuses a longer or malformed sequence (counted, logged).
int8[] direction
