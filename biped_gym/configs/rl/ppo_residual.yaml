# Residual PPO on top of WBCPolicy (biped_gym.wrappers.ResidualWBC, residual on the torques).
# RL Zoo format: the env id's section goes to rl_zoo3 unchanged
#   python -m rl_zoo3.train --algo ppo --env BipedWBC-v0 --gym-packages biped_gym \
#       --conf-file biped_gym/configs/rl/ppo_residual.yaml
# and biped-gym train reads the same file plus its own section `biped_gym` (which RL Zoo
# ignores): `biped-gym train --config ppo_residual [--timesteps N]`.
# This is the config of the committed models/residual_ppo_push.zip (see docs/rl.md).
BipedWBC-v0:
  policy: MlpPolicy
  n_timesteps: 500000          # agent steps (each = `decimation` control ticks)
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  env_kwargs: {scenario: push_train}
  # residual_scale per joint (robot.JOINT_NAMES: r hip roll, hip pitch, knee, ankle pitch, ankle
  # roll, the same for the left leg, r/l shoulder pitch): 0.2 of the torque limit, 0.05 at the
  # ankles. Measured on flat_walk (4 episodes per group, Gaussian residual std 0.135 x 0.2 =
  # 2.7 % held 20 ms): noise on the ankle pitch joints alone makes WBCPolicy fall 4/4, on the
  # ankle roll 1/4, on the hips, knees or shoulders 0/4.
  env_wrapper:
    - biped_gym.wrappers.ResidualWBC:
        base_policy: wbc
        decimation: 20
        residual_scale: [0.2, 0.2, 0.2, 0.05, 0.05, 0.2, 0.2, 0.2, 0.05, 0.05, 0.2, 0.2]
        include_base_action: true
  # PPO
  n_steps: 1024                # per env: 2 x 1024 agent steps (41 s of simulated time) per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99                  # at 50 Hz: a 2 s horizon
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.03
  # Exploration std exp(-2) = 0.135 of the residual: 2.7 % of the torque limit at the hips,
  # knees and shoulders, 0.7 % at the ankles (flat_walk with this noise: 6/6 survive; with
  # 0.135 x 0.2 on every joint: 0/8; std 0.25: 0/6).
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=True, activation_fn=nn.Tanh, net_arch=dict(pi=[128, 128], vf=[128, 128]))"
biped_gym:                     # biped-gym train only (RL Zoo: --algo, --vec-env, --eval-freq ...)
  algo: ppo
  vec_env: subproc             # subproc | dummy
  eval: {scenario: push_eval, n_episodes: 8, freq: 40000}
  checkpoint_freq: 20000       # agent steps between checkpoints (all envs together)
  max_wall_s: 0                # 0 = no wall-time limit (the committed run used --max-wall-s)
