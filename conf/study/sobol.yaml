# @package sensitivity
# Sobol' indices S1, ST (and S2) from Saltelli's sampling of a scrambled Sobol' sequence.
method: sobol
