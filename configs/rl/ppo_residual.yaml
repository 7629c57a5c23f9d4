# RL-Zoo-style hyperparameters: residual PPO on top of WBCPolicy (biped_gym.wrappers.ResidualWBC).
# Top-level key = env id; keys that are not ResidualWBC/training settings go to PPO(...).
# `biped-gym train --config configs/rl/ppo_residual.yaml [--timesteps N]` (N overrides n_timesteps).
BipedWBC-v0:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 150000          # agent steps (each = `decimation` control ticks)
  n_envs: 2
  vec_env: subproc             # subproc | dummy
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  env_kwargs: {scenario: push_train}
  wrapper_kwargs: {base_policy: wbc, decimation: 20, residual_scale: 0.2, include_base_action: true}
  eval: {scenario: push_eval, n_episodes: 6, freq: 10000}
  checkpoint_freq: 10000       # agent steps between checkpoints (all envs together)
  # PPO
  n_steps: 512                 # per env: 2 x 512 = 1024 agent steps (~20 s of simulated time) per update
  batch_size: 128
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    log_std_init: -1.0         # exploration std 0.37 of the residual (x residual_scale)
    ortho_init: true
    activation_fn: tanh
    net_arch: {pi: [128, 128], vf: [128, 128]}
