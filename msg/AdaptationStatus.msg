# Published by planner_node (~adaptation) after every executed step while ~adapt is on:
# the forward model's one-step residual on that step, and what online adaptation is doing.
Header header
string phase             # calibrating | healthy | fault | recovered
int64 step               # executed steps seen since the models were loaded
float64 residual_m       # RMS over the fingertip coordinates of (observed - predicted) next state
float64 smoothed_m       # its moving average over ~adapt_window steps
float64 threshold_m      # learned from healthy steps (0 while calibrating)
bool fault_declared      # on this step
bool fine_tuning         # a fine-tune is running in the background
int64 buffered           # transitions kept since the fault
int32 swaps              # adapted models swapped in so far
string message           # the last fine-tune's outcome, when there was one on this step
