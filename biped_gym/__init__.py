"""biped_gym: Gymnasium environment and whole-body MPC/QP baseline for biped push recovery."""
