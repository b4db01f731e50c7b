batch_size: 512
clip_range: 0.2
ent_coef: 0.0
env_kwargs: {}
gae_lambda: 0.95
gamma: 0.98
learning_rate: 0.0003
max_grad_norm: 0.5
n_envs: 16
n_epochs: 5
n_steps: 256
n_timesteps: 1000000.0
normalize: false
policy: MlpPolicy
policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)
vf_coef: 0.5
