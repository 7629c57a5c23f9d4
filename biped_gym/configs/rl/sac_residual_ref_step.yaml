# Residual SAC on the stepping controller's references (sac_residual_ref.yaml with the base
# WBCPolicy({"footstep_adjustment": true}) and the strong pushes of push_train_strong.yaml).
# RL Zoo format (see ppo_residual.yaml):
#   python -m rl_zoo3.train --algo sac --env BipedWBC-v0 --gym-packages biped_gym \
#       --conf-file biped_gym/configs/rl/sac_residual_ref_step.yaml
#   biped-gym train --config sac_residual_ref_step --out models/residual_ref_step_sac.zip
BipedWBC-v0:
  policy: MlpPolicy
  n_timesteps: 400000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {scenario: push_train_strong}
  env_wrapper:
    - biped_gym.wrappers.ResidualWBC:
        residual: references
        base_policy: {footstep_adjustment: true}
        decimation: 20
        residual_scale: [0.04, 0.04, 0.15, 0.15]
        offset_tau_s: 0.02
        include_base_action: true
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(log_std_init=-0.5, net_arch=[256, 256])"
biped_gym:
  algo: sac
  vec_env: dummy
  eval: {scenario: push_eval_strong, n_episodes: 8, freq: 20000}
  checkpoint_freq: 20000
