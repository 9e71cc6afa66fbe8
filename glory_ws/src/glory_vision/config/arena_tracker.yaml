# Parameters of the Glory arena tracker node (glory_vision/arena_tracker_params.py: PARAMS;
# issue 26). Every row is listed with its default (test/test_config.py checks it); ranges: the
# node's --help. Units: m, m/s, m/s^2, s, px, deg; HSV in OpenCV units (H 0..179, S, V 0..255).
# The options' defaults are the arena's (ArenaTrackerOptions): every saturated hue is
# silhouette (detect.blue_hue [0, 179]: the shell and every stripe colour), 12 candidates.
/**/glory_arena_tracker:
  ros__parameters:
    # the node: robots, files, the shared image topic
    arena_robots: [robot1, robot2, robot3]  # the robots tracked, by their namespaces /robotK
    arena_balls_file: ''          # the robots' ball appearances YAML
    camera_file: ''               # camera calibration YAML
    source: ''                    # OpenCV source instead of the image topic (arena-real: 0)
    source_rate: 30.0             # frames per second read from source [Hz]
    exit_at_end: true             # exit when a video/image source ends
    image_topic: '/camera/image_raw'  # input image topic (the shared camera)
    image_reliability: 'best_effort'  # QoS reliability of the images
    diagnostics_period: 1.0       # period of /diagnostics [s]
    # the appearance: which robot a ball is (ArenaTrackerOptions)
    min_stripe_pixels: 25         # fewer stripe pixels in a disc leave its robot to motion
    stripeless_share: 0.002       # fewer stripe pixels (share of the disc): no stripes
    max_hue_error_deg: 30.0       # a stripe hue this near a robot's can be that robot's [deg]
    min_hue_margin_deg: 12.0      # IDENTIFIED: the second nearest robot this much further [deg]
    ambiguous_hue_deg: 45.0       # AMBIGUOUS: the robots this near are its candidates [deg]
    stripe_min_chroma: 25.0       # a stripe pixel is at least this far from grey [grey levels]
    shell_hue_gap_deg: 40.0       # a stripe pixel's hue this far from the shell's at least [deg]
    disc_inset_px: 3.0            # the disc's pixels are this far inside the silhouette [px]
    stripe_hue_window_deg: 24.0   # orientation fit: pixels this near the stripe hue [deg]
    appearance_period: 5          # a robot's own ball kept by continuity this long [frames]
    full_search_period: 10        # the whole frame searched every this many frames [frames]
    # the Kalman filter and the search (TrackerOptions)
    meas_sigma: 0.0015            # standard deviation of one position measurement [m]
    accel_sigma: 3.0              # white-acceleration process noise of the Kalman filter [m/s^2]
    init_vel_sigma: 1.0           # velocity uncertainty of a new track [m/s]
    gate_chi2: 16.0               # innovation gate, squared Mahalanobis distance
    gate_floor: 0.02              # a measurement this close is always accepted [m]
    max_coast_frames: 1           # frames without a measurement before the track is LOST
    roi_margin_px: 10.0           # margin of the ROI around the predicted silhouette [px]
    max_dt: 1.0                   # a longer gap between frames [s]
    # detection (DetectOptions, the arena defaults)
    detect.blue_hue: [0, 179]     # inclusive hue range of the shell
    detect.blue_sat_min: 60       # minimum saturation of shell pixels
    detect.blue_val_min: 12       # minimum value of shell pixels
    detect.red_hue_low_max: 12    # red band 1 is hue 0..red_hue_low_max
    detect.red_hue_high_min: 165  # red band 2 is hue red_hue_high_min..179
    detect.red_sat_min: 60        # minimum saturation of stripe pixels
    detect.red_val_min: 12        # minimum value of stripe pixels
    detect.coarse_factor: 4       # shrink factor of the full search
    detect.min_size_ratio: 0.8    # smallest accepted size against the camera model's
    detect.max_size_ratio: 1.25   # largest accepted size ratio
    detect.size_ratio_sigma: 0.1  # confidence: exp(-((size_ratio - 1) / sigma)^2)
    detect.max_residual_px: 1.5   # roundness: RMS outline residual [px]
    detect.outlier_px: 2.0        # outline points further than this from the fit are trimmed [px]
    detect.min_inlier_fraction: 0.6  # smallest fraction of outline points kept after trimming
    detect.min_coverage: 0.45     # smallest fraction of the outline
    detect.roi_margin_px: 10      # margin around a candidate's box for the fit [px]
    detect.max_candidates: 12     # candidates fitted at most per full search
    detect.max_blob_area_ratio: 12.0  # candidate blobs up to this many ball areas (merged)
    detect.min_arc_coverage: 0.6  # a ball found as an arc of a merged outline: coverage
    detect.max_fit_points: 120    # outline points used by the fit at most
    detect.min_blob_area_px: 20.0  # a blob smaller than this is not fitted [px^2]
    detect.min_outline_points: 12  # fewest outline points
    detect.open_kernel: 3         # size of the morphological opening that removes speckle [px]
    detect.subpixel: true         # refine the outline to the sub-pixel edge
    detect.edge_window_px: 4      # half length of the sub-pixel edge search line [px]
    detect.min_edge_contrast: 12.0  # an outline point shows a clear edge when the colour score
    detect.min_edge_fraction: 0.5  # outline fraction that must show a clear edge
    detect.bridge_hues: true      # count the purple hues between blue and red
    detect.min_confidence: 0.3    # detections with a lower shape confidence are not reported
    # stripe orientation (StripeOptions, the one-ball tracker's): each robot from its own stripes
    stripes.enabled: true         # estimate the orientation from the stripes at all
    stripes.max_points: 150       # stripe pixels used at most per frame
    stripes.min_points: 25        # fewer usable stripe points than this: no estimate
    stripes.max_incidence_deg: 72.0  # drop points seen at a larger incidence [deg]
    stripes.inlier_factor: 1.8    # on a stripe: within this many half widths
    stripes.ransac_pairs: 96      # RANSAC hypotheses for the first circle
    stripes.ransac_points: 48     # RANSAC hypotheses for the second circle
    stripes.icp_iterations: 4     # refinement iterations
    stripes.min_circle_points: 12 # support needed to call a stripe visible
    stripes.max_reference_deg: 40.0  # refit from scratch beyond this from the reference [deg]
    stripes.min_confidence: 0.4   # below this the orientation is reported as yaw only or not known
    stripes.seed: 1               # seed of the RANSAC sampling
