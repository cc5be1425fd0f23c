backend: csv
project: corde_rl
