# Published by planner_node (~realtime) while a ~reach runs with ~mode realtime: the
# control thread sends the latest plan's action every control period, the planner
# replans from the latest state as fast as it can.
Header header
int64 commands            # sent so far in this reach
int64 deadline_misses     # commands later than 20 % of a control period
int64 replans
float64 replans_per_s
float64 median_plan_ms    # planning time per replan
float64 median_plan_age_ms  # at each command: now - the stamp of the state its plan was made from
float64 max_plan_age_ms
float64 max_lateness_ms
float64 control_period_ms
