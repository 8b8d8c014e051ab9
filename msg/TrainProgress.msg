# Published by trainer_node after every epoch.
string job              # the output model file
int32 epoch
int32 epochs
float64 train_loss
float64 validation_loss
float64 validation_mse_m2   # forward: one-step MSE in metres^2; inverse: action MAE
float64 learning_rate
float64 elapsed_s
float64 eta_s
