# The standard suite of hyperloop_env: named conditions, each with its env arguments
# (over the env's defaults), its scenario and its own held-out seeds.
#
#   python -m hyperloop_env.benchmark --suite standard [--model PATH.zip] [--backend local]
#
# Seeds: condition k (counted from 0 in this file) uses 3_000_000 + 1000 k + (0 .. 4).
# Nothing in the project trains, tunes or explores on seeds >= 2_000_000 (training draws
# its episodes below 1_000_000, the LQR tuning uses 0-9, the in-training evaluations
# 1_000_000 + i), so every figure of this suite is held out.
#
# A condition's `env` is a dict of env arguments (hyperloop_env.envs.config.PodConfig);
# `speed_ramp` is the suite's shorthand for a speed profile: the episode starts at
# `start_m_s` and changes at `rate_m_s2` ("max" / "-max": the largest acceleration /
# deceleration the env accepts, hyperloop_env.envs.limits.max_acceleration_m_s2).
name: standard
version: 1
env_id: hyperloop_env/HyperloopPod-v1
# the score's 0: passive; its 1: the best of these references in each condition
zero: passive
references: [lqr, lqg, preview_lqr, mpc]
seeds_per_condition: 5
seed_base: 3000000
seed_stride: 1000
conditions:
  - name: nominal
    description: the paper's roughness (A = 1e-6 m) at 150 m/s
  - name: speed_50
    description: 50 m/s
    env: {speed_m_s: 50.0}
  - name: speed_100
    description: 100 m/s
    env: {speed_m_s: 100.0}
  - name: speed_250
    description: 250 m/s
    env: {speed_m_s: 250.0}
  - name: roughness_x0.5
    description: half the roughness level
    env: {roughness_A_m: 5.0e-7}
  - name: roughness_x2
    description: twice the roughness level
    env: {roughness_A_m: 2.0e-6}
  - name: roughness_x4
    description: four times the roughness level
    env: {roughness_A_m: 4.0e-6}
  - name: randomized_20pct
    description: m_p, m_s and the lift constant each drawn within ±20 % per episode
    env: {domain_randomization: 0.2}
  - name: sensor_noise_x10
    description: ten times the sensor noise
    env: {sensor_noise: 10.0}
  - name: sensor_delay_1
    description: readings one control step (5 ms) old
    env: {sensor_delay_steps: 1}
  - name: sensor_delay_4
    description: readings four control steps (20 ms) old
    env: {sensor_delay_steps: 4}
  - name: actuator_force_-20pct
    description: the primary actuator's force limit 20 % lower (4 kN)
    env: {actuators: {mode: physical, physical_force_limit_N: 4000.0}}
  - name: flat_track
    description: no roughness (the noise floor)
    env: {roughness_A_m: 0.0}
  - name: accelerating
    description: speeding up from 150 m/s at the largest rate the env accepts
    speed_ramp: {start_m_s: 150.0, rate_m_s2: max}
  - name: braking
    description: slowing down from 150 m/s at the largest rate the env accepts
    speed_ramp: {start_m_s: 150.0, rate_m_s2: -max}
  - name: step_1mm
    description: the paper's 1 mm guideway step
    scenario: step_1mm
  - name: bump_5mm
    description: the paper's 5 mm bump
    scenario: bump_5mm
  - name: white_noise_1mm
    description: 1 mm white-noise guideway
    scenario: white_noise_1mm
  - name: combined_sines
    description: the paper's combined sines
    scenario: combined_sines
