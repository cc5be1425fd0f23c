"""The E-step and P_CE maths of CoRDE (pure functions on tensors)."""
