# Residual PPO on the stepping planner's next touch-down (ResidualWBC residual: steps); the
# action as sac_residual_step.yaml's (next foothold x, y and touch-down time of
# WBCPolicy({"footstep_adjustment": true}); action 1 = [0.1 m, 0.1 m, 0.1 s]). Zero action is
# the stepping controller bit for bit. Trained on push_train_strong. RL Zoo format:
#   python -m rl_zoo3.train --algo ppo --env BipedWBC-v0 --gym-packages biped_gym \
#       --conf-file biped_gym/configs/rl/ppo_residual_step.yaml
#   biped-gym train --config ppo_residual_step --out models/residual_step_ppo.zip
BipedWBC-v0:
  policy: MlpPolicy
  n_timesteps: 400000          # agent steps (25 Hz)
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.98}
  # the reward pays the distance walked up to the commanded walk's (what success counts),
  # not the speed; a stiffer tilt cost
  env_kwargs: {scenario: push_train_strong, forward_reward_weight: 0.0,
               progress_reward_weight: 2500.0, tilt_cost_weight: 5.0}
  env_wrapper:
    - biped_gym.wrappers.ResidualWBC:
        residual: steps
        # the offsets act only within two step periods of the planner's own answer to a
        # disturbance: an undisturbed walk is the stepping controller's
        base_policy: {footstep_adjustment: true, footstep: {offsets_when_disturbed: true}}
        decimation: 40           # 25 Hz agent
        residual_scale: [0.1, 0.1, 0.1]   # step_dx, step_dy [m], step_dt [s]
        include_base_action: true
  n_steps: 512                 # per env: 2 x 512 agent steps (41 s of simulated time) per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.98                  # a 2 s horizon at 25 Hz
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.03
  policy_kwargs: "dict(log_std_init=-0.5, ortho_init=True, activation_fn=nn.Tanh, net_arch=dict(pi=[128, 128], vf=[128, 128]))"
biped_gym:
  algo: ppo
  vec_env: subproc
  eval: {scenario: push_eval_strong, n_episodes: 8, freq: 10000}
  checkpoint_freq: 10000
  max_wall_s: 0
