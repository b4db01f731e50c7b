algo: ppo
conf_file: training/configs/ppo.yaml
env: stickslip/DeepWell-v0
env_kwargs: {}
gym_packages:
- stickslip
n_timesteps: 1000000
seed: 0
trained_by:
- training/benchmark.py
- --suite
- all
- --seeds
- '5'
- --episodes
- '100'
- --validation
- '16'
- --workers
- '2'
- --out
- out/suite
- --models
- models
