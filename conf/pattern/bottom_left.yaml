names: [bottom_left]
