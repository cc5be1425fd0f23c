name: avoiding
max_steps: 150
action_limit: 0.02
