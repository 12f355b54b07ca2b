# Sensitivity of RI-APF and ri-apf-plus to the rotation limit alpha_max (Table 1: pi/12 rad,
# 0.2618) on Table 2's random dense map: pi/24, pi/12, pi/8, pi/6, pi/4, seeds 0-4 of 100 maps.
# REPRODUCTION.md cites this table.
#   ripf-nav sweep config/sweeps/alpha_max_sensitivity.yaml --out out/alpha_max --workers 2
scenario: random_dense
model: point
methods: [ri-apf, ri-apf-plus]
trials: 100
seeds: 5
grid:
  alpha_max: [0.1308996938995747, 0.2617993877991494, 0.39269908169872414, 0.5235987755982988,
              0.7853981633974483]
