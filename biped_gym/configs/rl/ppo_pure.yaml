# Pure PPO (no base policy) with the same interface as ppo_residual.yaml (ResidualWBC with
# base_policy: null, residual_scale 1: action = agent's). RL Zoo format (see ppo_residual.yaml).
BipedWBC-v0:
  policy: MlpPolicy
  n_timesteps: 150000
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  env_kwargs: {scenario: push_train}
  env_wrapper:
    - biped_gym.wrappers.ResidualWBC:
        base_policy: null
        decimation: 20
        residual_scale: 1.0
        include_base_action: false
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-0.5, activation_fn=nn.Tanh, net_arch=dict(pi=[128, 128], vf=[128, 128]))"
biped_gym:
  algo: ppo
  vec_env: subproc
  eval: {scenario: push_eval, n_episodes: 6, freq: 10000}
  checkpoint_freq: 10000
