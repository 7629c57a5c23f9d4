# RL-Zoo-style hyperparameters: residual SAC on top of WBCPolicy (biped_gym.wrappers.ResidualWBC).
BipedWBC-v0:
  algo: sac
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 1
  vec_env: dummy
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {scenario: push_train}
  wrapper_kwargs: {base_policy: wbc, decimation: 20, residual_scale: 0.2, include_base_action: true}
  eval: {scenario: push_eval, n_episodes: 6, freq: 10000}
  checkpoint_freq: 10000
  # SAC
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    log_std_init: -2.0
    net_arch: [256, 256]
