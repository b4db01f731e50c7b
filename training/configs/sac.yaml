# SAC on stickslip/DrillString-v0, rl_zoo3's hyperparameter format
stickslip/DrillString-v0:
  n_envs: 4
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  learning_rate: !!float 7e-4
  buffer_size: 100000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.02
  train_freq: 4
  gradient_steps: 2
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"
