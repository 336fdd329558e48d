# One chapter 6 agent's view after computing its command of one control step (spec 3.3): the law
# it applies, its target, the aggregates of its limited-range cell (6-15)-(6-28) and the command.
#
# Published on /agent_<id>/vorsearch/status (reliable, transient local) with its accel_cmd of
# the same stamp, for tools and viewers; `coopsearch launch` rebuilds agents.csv from it.

std_msgs/Header header          # stamp: simulated time t_k = step * dt_s; frame_id: "map"
uint32 agent_id                 # 1-based; its namespace is /agent_<agent_id>
uint32 step                     # control step k

uint8 MODE_NOMINAL = 0          # (6-34): to the centroid C'_i of its limited-range cell
uint8 MODE_PERTURB = 1          # (6-35): to q* = argmax of phi over V''_i (6-28)
uint8 MODE_CONFLICT = 2         # (6-35): to a q* redrawn after a stall (conflict rule, L2280)
uint8 mode                      # one of MODE_*: the law of this step's command (6-36)
bool stalled                    # Cbar' held this step, so the conflict rule ran
bool has_q_star                 # false in MODE_NOMINAL (q_star is then 0, 0, 0)
geometry_msgs/Point q_star      # the latched target q*_i [m], frame map (z = 0)
float64 mass                    # M'_i = mass_scale * sum over V'_i of phi A_c [phi m^2] (6-15)
geometry_msgs/Point centroid    # C'_i (6-16) [m], frame map (z = 0); its position when M'_i = 0
uint32 n_cells                  # grid cells in V'_i (owned and within r_gamma)
float64 error_inner             # e'_i: sum over V'_i of max(0, phi - phi*) A_c [phi m^2] (6-26)
float64 error_total             # e_i: the same over all of V_i [phi m^2] (6-24)
geometry_msgs/Vector3 accel     # the command sent on accel_cmd [m/s^2], frame map (z = 0)
float64 accel_norm              # |accel| [m/s^2], <= vorsearch.u_max
float64 accel_raw_norm          # |u| of the law before the saturation [m/s^2]
bool saturated                  # the law exceeded u_max and was scaled to it (L2361)
bool governed                   # vorsearch.safety 'brake': the braking governor replaced it
bool governor_infeasible        # no command within u_max met every braking limit
uint32 collisions               # known teammates at d <= 2 r_o (the potential's clip, O6-9)
float64 min_distance            # to the nearest known teammate [m]; +inf when it knows none
uint32[] known_ids              # the teammates whose positions it used this step, ascending
