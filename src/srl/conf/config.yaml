# srl defaults: Table 3 of the SRL appendix on the DrQ-v2 backbone. Every key is typed in srl/config.py.
# Override on the command line as DrQ-v2 users do: srl train agent=srl task=dmc/walker_walk seed=3 batch_size=512
defaults:
  - _self_
  - agent: drqv2
  - task: dmc/walker_walk
  - backbone: drqv2  # after the task: backbone=sac sets its own learning rates and widths

experiment: default
runs_dir: runs
seed: 1
device: auto

obs: pixels
frame_stack: 3
action_repeat: 2
image_size: 84
max_episode_frames: 0
fast_render: false
msaa: true
sparsity: 1.0
noise_dims: 1
eval_sparse: false
camera: ''
reward: dense
metaworld_goals: fresh
proprio: false

num_seed_frames: 4000
eval_every_frames: 10000
num_eval_episodes: 10
update_every_steps: 2
num_envs: 1
env_processes: null  # auto

replay_buffer_size: 200000
replay_device: cpu
device_pipeline: null  # auto
nstep: 3
batch_size: 256
discount: 0.99

lr: 1e-4
feature_dim: 50
hidden_dim: 1024
critic_target_tau: 0.01
stddev_clip: 0.3
precision: fp32
channels_last: true
compile: false
cuda_graphs: true
capturable: true

save_video: false
use_tb: true
save_checkpoint: true
checkpoint_every_frames: 100000

# Sections read only by the agents that use them (agent=srl, agent=dbc); typed in srl/config.py.
srl:
  coef: 1.0
  T: 2
  mu_c: 0.5
  c1: 0.1
  latent: trunk
  encoder_step: summed
  distance: l2
  target: unrolled
  eps_mode: joint
  fixed_sigma: 0.1
  model: deterministic
  model_hidden_dim: 512
  noise_hidden_dim: 256
  model_batch_size: 64
dbc:
  coef: 0.5
  latent: pretanh
  encoder_step: after
  distance: huber_elementwise
  model: probabilistic
  model_hidden_dim: 512
  model_batch_size: 0
drm:
  dormant_threshold: 0.025
  target_dormant_ratio: 0.2
  dormant_temp: 10.0
  dormant_std_scale: 1.0
  target_lambda: 0.6
  lambda_temp: 50.0
  lambda_mode: dormant
  expectile: 0.9
  perturb_interval: 100000
  perturb_rate: 2.0
  min_perturb_factor: 0.2
  max_perturb_factor: 1.0
  awaken_after_seed: true
  critic_head: mlp
kemertas:
  coef: 0.5
  c_r: 1.0
  c_t: null
  latent: pretanh
  encoder_step: after
  distance: huber_elementwise
  model: deterministic
  model_hidden_dim: 512
  model_batch_size: 0
  max_norm: false
  ir_weight: 0.0
  ir_max: 0.1
  id_weight: 0.0
sac:
  init_temperature: 0.01
  alpha_lr: 1e-3
  alpha_beta: 0.9
  actor_update_freq: 2
  target_update_freq: 2
  encoder_tau: 0.005
  burst: true
  cadence: env_steps
  fresh_actor_latent: true
  action_scale: 1.0
  log_det: capped
