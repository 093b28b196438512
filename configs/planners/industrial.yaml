# Seed 003 (Dini & Failli 2000) industrial planner defaults.
# rules: section 4's thresholds (the paper names the symbols, not the values).
rules:
  friction_angle_deg: 17.0        # phi (mu = 0.3)
  safety_factor: 1.5              # k_s of the two-jaw orientation rule
  magnetic_inclination_deg: 30.0  # delta_s
  vacuum_inclination_deg: 30.0    # f_s
  inclination_safety_factor: 1.5  # k_s of the magnetic / vacuum rules
  min_edge_distance: 0.002        # d_min (m)
  min_visible_area: 1.0e-6        # m^2 of S12 that counts as visible
  coaxial_tolerance: 0.05
  samples: 13
# training: Table 5 (error goal = maximum sum-squared error, max_neurons = neuron limit);
# three-jaw and expandable are not in Table 5 and take the magnetic/vacuum values.
training:
  two_jaw:    {error_goal: 4.0, max_neurons: 250}
  magnetic:   {error_goal: 1.0, max_neurons: 150}
  vacuum:     {error_goal: 1.0, max_neurons: 150}
  three_jaw:  {error_goal: 1.0, max_neurons: 150}
  expandable: {error_goal: 1.0, max_neurons: 150}
  common: {spread: 0.3, ridge: 1.0e-6, refine_steps: 200, learning_rate: 0.003,
           initial_train_fraction: 0.4, tolerance_levels: 0,
           validation_fraction: 0.15, max_rounds: 8}
  # the spread is not in the paper: chosen per class among these by an inner validation
  # split of the training pool (never the held-out test split); `spread` above when off.
  # 1.0 is MATLAB newrb's default spread (the paper's tool); usable since the growth is
  # solved in float64 (rbf._grow: the float32 normal equations lost the fit there).
  # require_goal: a spread whose network reaches the error goal first (Table 5); false:
  # the inner accuracy alone (the wide spreads stop above the goal, see README seed 003)
  selection: {spreads: [0.2, 0.3, 0.45, 0.6, 1.0], inner_fraction: 0.2, require_goal: true}
# section 3 (d): post-processing weights (two_jaw, three_jaw, magnetic, vacuum, expandable)
task_weights:
  none:           {two_jaw: 1.0, three_jaw: 1.0, magnetic: 1.0, vacuum: 1.0, expandable: 1.0}
  high_precision: {two_jaw: 1.0, three_jaw: 1.0, magnetic: 0.5, vacuum: 0.5, expandable: 0.8}
