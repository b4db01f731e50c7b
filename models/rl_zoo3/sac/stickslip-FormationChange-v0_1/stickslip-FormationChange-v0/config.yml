batch_size: 256
buffer_size: 100000
ent_coef: auto
env_kwargs: {}
gamma: 0.98
gradient_steps: 2
learning_rate: 0.0007
learning_starts: 2000
n_envs: 4
n_timesteps: 60000.0
normalize: false
policy: MlpPolicy
policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.0)
tau: 0.02
train_freq: 4
