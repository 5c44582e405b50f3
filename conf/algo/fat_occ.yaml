# FAT whose v_k2 (Eq. 4) averages only over sheep not occluded (shepherd.theta).
name: fat_occ
alpha: 0.0
