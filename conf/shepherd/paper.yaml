# Section 4.2: the shepherds' gains and range (r_shepherd is r'), FAT-OCC's theta, OTS's R and d.
d1: 2.5
d2: 100.0
d3: 1.0
d4: 2.0
r_shepherd: 100.0
theta: 0.05
ots_radius: 25.0
ots_offset: 4.0
