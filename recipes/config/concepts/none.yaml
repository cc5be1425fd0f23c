kind: none            # uniform p(c|o): gamma = 0, so lambda = 0 (evidence-only responsibilities)
n_concepts: 8
