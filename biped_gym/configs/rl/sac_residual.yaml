# Residual SAC on top of WBCPolicy (torque residual). RL Zoo format (see ppo_residual.yaml):
#   python -m rl_zoo3.train --algo sac --env BipedWBC-v0 --gym-packages biped_gym \
#       --conf-file biped_gym/configs/rl/sac_residual.yaml
BipedWBC-v0:
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {scenario: push_train}
  env_wrapper:
    - biped_gym.wrappers.ResidualWBC:
        base_policy: wbc
        decimation: 20
        residual_scale: 0.2
        include_base_action: true
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=[256, 256])"
biped_gym:
  algo: sac
  vec_env: dummy
  eval: {scenario: push_eval, n_episodes: 6, freq: 10000}
  checkpoint_freq: 10000
