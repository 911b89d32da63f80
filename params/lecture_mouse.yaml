# Seed 002 §2.1.1, the mouse in the maze: the mouse starts in state 1 and walks to the
# junction at state 4; left goes through the puddle (state 5, −20) to the cheese
# (state 7, +100), right past two empty states to the toffee (state 10, +20).
#   left:  R = −20 + γ·0 + γ²·100    right: R = 0 + γ·0 + γ²·20
# γ = 0.1 → left −19, right 0.2: turns right.  γ = 0.9 → left 61, right 16.2: turns left.
# Run with --gamma 0.1 to see the short-sighted mouse.
gamma: 0.9
start: s1
mdp:
  states: [s1, s2, s3, s4, s5, s6, s7, s8, s9, s10]
  terminal: [s7, s10]
  transitions:
    - {from: s1, action: forward, to: s2, reward: 0}
    - {from: s2, action: forward, to: s3, reward: 0}
    - {from: s3, action: forward, to: s4, reward: 0}
    - {from: s4, action: left, to: s5, reward: -20}
    - {from: s4, action: right, to: s8, reward: 0}
    - {from: s5, action: forward, to: s6, reward: 0}
    - {from: s6, action: forward, to: s7, reward: 100}
    - {from: s8, action: forward, to: s9, reward: 0}
    - {from: s9, action: forward, to: s10, reward: 20}
