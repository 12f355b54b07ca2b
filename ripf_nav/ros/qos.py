"""QoS profiles of the loop, named once (INTERFACES.md, Topics)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Motion capture: best effort, depth 5 (rclpy's qos_profile_sensor_data).
POSE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
#: LaserScan: sensor data, best effort, depth 5 (as scanner drivers publish it).
SCAN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
#: Odometry: sensor data, best effort, depth 5 (rclpy's qos_profile_sensor_data; a best-effort
#: subscriber also matches the Turtlebot3 bringup's reliable odom publisher).
ODOM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
#: amcl_pose as nav2_amcl publishes it: KeepLast(1), reliable, transient local (a late
#: subscriber gets the last pose).
AMCL_POSE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Goals: reliable, volatile, depth 5 (as RViz publishes them).
GOAL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: Static lists and snapshots late joiners must see: reliable, transient local, depth 1.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: What the planner took (``~/scan_taken``): reliable, transient local, depth 100 (20 s of 5 Hz
#: scans), so a recorder that matches late still gets the first ones (bag replay feeds exactly
#: those scans).
TAKEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The poses the planner took (``~/pose_taken``, 100 Hz): reliable, depth 1000 (10 s), so a
#: recorder that stalls keeps every one (bag replay feeds exactly those poses).
POSE_TAKEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
#: Commands, diagnostics, markers: reliable, depth 10.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: /clock as rosgraph publishes it.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
