# Parameters of the wheeled-robot (WMR) node, shared by every robot (/** matches any namespace):
#   ros2 run coopsearch_agent wmr_node --ros-args -r __ns:=/agent_2 \
#       --params-file install/coopsearch_agent/share/coopsearch_agent/config/wmr_params.yaml
# or  ros2 launch coopsearch_agent wmr.launch.py robot_id:=2
# Every parameter is read-only: restart the node to change one.  The limits are placeholders
# for a Quanser QBot (spec O4-10: the thesis does not give them); set them to your base's.
/**:
  ros__parameters:
    xi0: 0.05               # [m/s] initial and reset value of xi (= v), in (0, v_max]; non-zero
    xi_min: 0.02            # [m/s] floor of |xi| in the divisor of w, sign kept
    v_max: 0.5              # [m/s] |v| limit (QBot placeholder)
    w_max: 3.0              # [rad/s] |w| limit (QBot placeholder)
    cmd_timeout_s: 0.3      # [s] no accel_cmd for this long: v = w = 0, xi := xi0; >= dt_s
    substeps: 10            # xi substeps per command period (realtime: timer at substeps / dt_s)
    dt_s: 0.1               # [s] period of accel_cmd (the thesis's 0.1 s sampling time)
    twist_stamped: true     # cmd_vel as TwistStamped (Jazzy diff_drive_controller); false: Twist
    mode: realtime          # a real base; 'lockstep' with the coopsearch simulator
    resync_from_odom: false # true: xi := odom twist.linear.x before each step
    odom_reliability: best_effort  # matches best-effort and reliable odometry publishers
    odom_depth: 10
    map_frame: map          # the frame of accel_cmd (and of the odometry yaw)
    base_frame: base_link   # frame_id of the published TwistStamped
    liveliness_lease_s: 2.0 # [s] the mission's timing.liveliness_lease_s (lockstep failure rule)
