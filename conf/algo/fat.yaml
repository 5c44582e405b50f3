# Farthest-agent targeting: Eq. (2) with alpha = 0 (any alpha given is ignored).
name: fat
alpha: 0.0
