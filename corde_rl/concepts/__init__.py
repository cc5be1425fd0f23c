"""Label-free concept encoders p(c|o), trained on demonstrations alone, then frozen."""
