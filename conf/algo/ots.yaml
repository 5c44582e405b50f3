# Strombom's online target switching as the paper prints it (global knowledge).
name: ots
alpha: 0.0
