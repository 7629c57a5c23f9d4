# Residual PPO on the controller's references (ResidualWBC residual: references): the agent
# moves the CoM reference (x, y) and the torso pitch/roll reference of WBCPolicy; action 1 =
# residual_scale [0.04 m, 0.04 m, 0.15 rad, 0.15 rad], low-passed with tau 20 ms. Zero action
# is WBCPolicy bit for bit. RL Zoo format (see ppo_residual.yaml):
#   python -m rl_zoo3.train --algo ppo --env BipedWBC-v0 --gym-packages biped_gym \
#       --conf-file biped_gym/configs/rl/ppo_residual_ref.yaml
#   biped-gym train --config ppo_residual_ref --out models/residual_ref_push.zip
# Random actions (Gaussian std 1 of the default ranges, held 20 ms) do not make WBCPolicy
# fall on flat_walk (2/2 walk) nor change push_train's 1/4 survivals: the agent can explore.
BipedWBC-v0:
  policy: MlpPolicy
  n_timesteps: 400000          # agent steps (50 Hz)
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  env_kwargs: {scenario: push_train}
  env_wrapper:
    - biped_gym.wrappers.ResidualWBC:
        residual: references
        base_policy: wbc
        decimation: 20           # 50 Hz agent
        residual_scale: [0.04, 0.04, 0.15, 0.15]   # com_dx, com_dy [m], torso_pitch, torso_roll [rad]
        offset_tau_s: 0.02
        include_base_action: true
  n_steps: 512                 # per env: 2 x 512 agent steps (20 s of simulated time) per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99                  # a 2 s horizon at 50 Hz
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
  eval: {scenario: push_eval, n_episodes: 8, freq: 20000}
  checkpoint_freq: 20000
  max_wall_s: 0
