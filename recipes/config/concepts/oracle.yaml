kind: oracle          # the demonstrator's phase labels (privileged; diagnostic only)
n_concepts: 4         # phases: before the first obstacle row, between rows, past the last
