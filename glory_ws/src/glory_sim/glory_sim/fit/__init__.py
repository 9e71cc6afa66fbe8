"""Fit the robot's parameters to a recorded mission; predict a mission open loop (no rclpy).

Modules (docs/fit.md):
    bagio    read a mission bag (rosbags) into a MissionRecord; BagWriter for synthetic bags
    replay   the mission on the simulator's step grid (ReplayPlan), FitParams, rollouts
    solver   multiple-shooting least squares, uncertainties, identifiability (fit_plan)
    predict  open-loop prediction and drift against the track
    override the output YAML (robot.yaml keys + node parameters) and its loader
    report   the Fig. 6/7 figure: experiment vs nominal vs fitted model
    excite   the 60 s excitation mission
    synth    synthetic missions of a hidden robot (tests, benchmarks)
    api      bag-level checks (bad input) and load_plan
"""
