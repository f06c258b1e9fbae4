# Hyper-MORL on MO-Swimmer-v2: the paper's settings (spec §4.1, Appendix Tables 2-3).
# Options not listed keep their defaults (hypermorl_ros/training/config.py).
env_id: MO-Swimmer-v2
total_steps: 12000000  # env-step budget of warm-up + Pareto-set learning
num_envs: 4  # envs per preference: 4 x 2048 = 8192 steps per iteration
pref_splits: 5  # K = 6 preferences per PSL iteration
warmup_fraction: 0.15  # alpha
hypernet_dim: 10  # d
warmup_lr: 5.0e-5
psl_lr: 5.0e-5
gamma: 0.995
gae_lambda: 0.95
seed: 470241  # the first seed of the reference runs
update_dtype: float32  # the PPO update only (README: the precision A/B); rollouts, statistics and the model stay float64
