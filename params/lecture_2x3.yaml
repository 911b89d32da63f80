# The lecture's 2×3 Q-learning example (seed 000, "A Simple RL Algorithm: Q-learning"):
#   S1 S2 S3        +100 for getting to S6, 0 for every other transition, γ = 0.5.
#   S4 S5 S6        Expected Q: S3 down = S5 right = 100; S2 right = S2 down = S4 right = 50;
#                   S1 right = S1 down = S3 left = S5 left = S5 up = 25; S2 left = S4 up = 12.5.
# States are named r<row>c<col> (S1 = r0c0 … S6 = r1c2). Moves off the grid stay put with
# reward 0 (DESIGN.md), so they also get a value (e.g. S1 up = 0.5 · V(S1) = 12.5).
gamma: 0.5
gridworld:
  rows: ["...", "..G"]
  actions: [N, S, E, W]
  walls: ["#"]
  terminal: [G]
  enter_reward: {G: 100}
  step_reward: 0
  bump_reward: 0
