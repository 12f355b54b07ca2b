# Table 2's random dense map (point model), the attractive gain k_att and the influence range
# d_safe around Table 1's values (0.3, 20 m), for the paper's three methods and ri-apf-plus.
# 4 methods x 9 grid points x 5 seeds x 100 maps = 18,000 trials; the (0.3, 20.0) rows equal
# `ripf-nav bench --seed S --trials 100 --method M` (seeds 0-4).
#   ripf-nav sweep config/sweeps/table2_gains.yaml --out out/table2_gains --workers 2
scenario: random_dense
model: point
methods: [tapf, rt-apf, ri-apf, ri-apf-plus]
trials: 100
seeds: 5
grid:
  k_att: [0.15, 0.3, 0.6]
  d_safe: [10.0, 20.0, 30.0]
