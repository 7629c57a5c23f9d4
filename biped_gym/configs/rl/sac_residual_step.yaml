# Residual SAC on the stepping planner's next touch-down (ResidualWBC residual: steps): the
# agent moves the next foothold (x, y) and touch-down time of WBCPolicy({"footstep_adjustment":
# true}) from where its planner has them; action 1 = residual_scale [0.1 m, 0.1 m, 0.1 s],
# re-planned within the step QP's bounds. Zero action is the stepping controller bit for bit.
# Trained on push_train_strong (pushes past what the stepping controller survives).
# RL Zoo format (see ppo_residual.yaml):
#   python -m rl_zoo3.train --algo sac --env BipedWBC-v0 --gym-packages biped_gym \
#       --conf-file biped_gym/configs/rl/sac_residual_step.yaml
#   biped-gym train --config sac_residual_step --out models/residual_step_sac.zip
BipedWBC-v0:
  policy: MlpPolicy
  n_timesteps: 400000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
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
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.98                # a 2 s horizon at 25 Hz
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(log_std_init=-0.5, net_arch=[256, 256])"
biped_gym:
  algo: sac
  vec_env: dummy
  eval: {scenario: push_eval_strong, n_episodes: 8, freq: 10000}
  checkpoint_freq: 10000
