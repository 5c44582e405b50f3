# Eq. (3) with the configured alpha (the paper's alpha = 1).
name: proposed
alpha: 1.0
