names: [surrounding]
