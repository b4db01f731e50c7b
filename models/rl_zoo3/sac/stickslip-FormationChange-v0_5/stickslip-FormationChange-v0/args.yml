algo: sac
conf_file: training/configs/sac.yaml
env: stickslip/FormationChange-v0
env_kwargs: {}
gym_packages:
- stickslip
n_timesteps: 60000
seed: 4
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
