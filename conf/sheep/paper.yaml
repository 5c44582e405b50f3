# Section 4.1: the flock and Eq. (1)'s gains.
N: 50
sheep_radius: 80.0
c1: 100.0
c2: 0.5
c3: 2.0
c4: 400.0
r: 20.0
alignment_sign: -1
