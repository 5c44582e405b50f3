names: [top_right]
