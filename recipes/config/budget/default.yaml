# The full budget: the values in the other groups.
