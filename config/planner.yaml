# RI-APF planner parameters: the paper's Table 3 (fixed local-minima map) and SPEC.md's
# defaults where the paper is silent. Load with
#   ros2 run ripf_nav planner_node --ros-args --params-file config/planner.yaml
#   ripf-nav plan --params config/planner.yaml
ripf_planner:
  ros__parameters:
    method: ri-apf
    k_att: 3.0
    k_rep: 100.0
    d_safe: 1.0
    alpha_max: 0.2617993877991494   # pi / 12
    sigma: fixed_map
    sigma_lambda: [3.0, 1.0, 5.0]
    distance_mode: center
    rotation_trigger: in_range
    stall_window: 20
    stall_distance: 0.05
    # ri-apf-plus remedies (ignored by the paper's methods)
    goal_repulsion_range: 2.0
    goal_repulsion_exponent: 1.0
    rotation_hysteresis: 0.1
    safe_step: true
    safe_step_clearance: 0.025
    safe_step_time: 1.0
    k_v: 0.05
    k_omega: 3.0
    v_max: 0.22
    omega_max: 2.84
    max_accel: [0.0, 0.0]
    goal_tolerance: 0.05
    pose_timeout: 0.25
    pose_restart_threshold: 1.0
    robot_radius: 0.105
    clearance_margin: 0.05
    clearance_guard: true
    goal_approach_limit: true
    workspace_bounds: []
    mocap_offset: [0.0, 0.0, 0.0]
    frame_id: world
    # pose from odometry (frame_id odom) or from odometry corrected by AMCL (frame_id map)
    pose_source: pose
    use_odom_velocity: false      # pose_source pose: the filter's measured velocity from odom
    pose_max_std: 0.1             # amcl: poses with a larger position std are not used [m]
    max_pose_jump: 0.2            # a larger odometry step moved the origin (restart) [m]
    enable_stamped_cmd_vel: false
    # obstacles from the LiDAR (scan) besides the obstacles topic; off reproduces the paper
    use_scan: false
    scan_offset: [-0.032, 0.0, 0.0]   # Burger's base_scan in the axle frame
    scan_frame_id: base_scan
    scan_timeout: 1.0
    scan_known_margin: 0.1
    scan_group_distance: 0.1
    scan_group_proportion: 0.05
    scan_max_radius: 0.25
    scan_max_range: 3.5
    obstacle_tracker: difference  # the obstacles lists' tracks (kalman: opt-in, BENCHMARKS.md)
    scan_tracker: kalman        # Kalman tracks of scan clusters (difference: as before)
    scan_track_inherit: true    # a re-keyed person keeps her velocity
    scan_track_rejoin: true     # a split person seen whole again goes on in her nearest track
    scan_surface_length: 1.0    # longer clusters (walls) are at rest: their view slides
    scan_point_length: 0.1      # shorter ones (grazing wall hits) at rest too; 0: none
    scan_wall_sides: true       # each side of a cluster (a hall's walls) repels, not the nearest
    scan_carry_unswept: true    # a person in the sector a turning sweep missed stays
    scan_watchdog: true         # no scan for scan_timeout (LiDAR silent): no forward motion
    # progress monitor: state STUCK
    progress_timeout: 10.0
    progress_distance: 0.1
    stuck_action: report
    # moving obstacles: velocities from the obstacles markers' ns/id tracks
    moving_obstacles: predict
    prediction_horizon: 2.0
    predict_at_stamp: true
    # ri-apf-plus escape (issue 12): d* and d* / v_max units
    escape: true
    escape_progress_distance: 0.25
    escape_progress_time: 0.5
    escape_time: 0.5
    safe_step_goal_relief: true
    rotation_dwell: 4.0           # ri-apf-plus: D of (15) kept this many d* / v_max once chosen
    # passive safety among people (issue 18): the last layer on the command, after the clamp
    safety_filter: true
    pose_latency: 0.02            # the filter's bound on a pose's age at arrival
    stopping_model: closed_loop   # the simulated closed loop's measured bound; decel: a
    max_decel: 2.5                # robot that tracks cmd_vel (Nav2's Turtlebot3 value)
    person_max_accel: 2.0         # walking people (Helbing and Molnar 1995), README
    person_min_speed: 0.05
    person_memory: 3.0            # a track once at 0.2 m/s stays a person this long
    track_sigma_scale: 2.0
    max_track_speed: 3.0
    safety_intervals: 4
    safety_bisection_steps: 8
    yield_horizon: 6.0
    yield_margin: 0.1
    yield_min_spread: 0.1       # m: a lane counts at least this much track uncertainty
    yield_min_speed: 0.2
    yield_intervals: 12
    yield_turn_gain: 3.0
    yield_turn_limit: 1.5       # rad/s: leaving a lane, use_scan only (0: omega_max)
    yield_pass_bias: 2.0        # leave a lane on her left (keep right); 0: the quicker exit
    yield_keep_bias: true       # keep the side chosen while leaving the same lane
    yield_leave_nominal: true   # leaving a lane, every walker nominal if stuck
    yield_escape: 0.1           # s: leaving a lane, drive out of her path if out this early
