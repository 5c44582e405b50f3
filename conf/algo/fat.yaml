# Farthest-agent targeting: Eq. (3) with alpha = 0 (FAT reads no alpha: any alpha given
# names the same trial, stored with alpha = 0).
name: fat
alpha: 0.0
